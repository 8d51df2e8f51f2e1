<?xml version="1.0"?>
<runscript name="Cessna 172: hard landing: idle and nose down at 60 ft, a late flare (18 s)">
  <description>
    Hard landing for motion cueing: trimmed on a 3 deg glide path at 100 ft with full flaps; at
    60 ft the throttle goes to idle and the pilot holds a nose-down attitude (-3 deg, a pitch hold
    on the elevator about the trim), the sink rate grows to 3.5 m/s, and the flare comes late
    (at 9 ft) and too small: the c172x strikes the runway main gear first (a vertical jolt of
    about 3.5 g), bounces once and settles on the runway.
  </description>
  <use aircraft="c172x" initialize="approach_init"/>
  <run start="0.0" end="18" dt="0.00833333333333333333">
    <property value="0.0"> guidance/specified-heading-rad </property>
    <property value="1"> guidance/heading-selector-switch </property>
    <property value="0"> motioncue/no-flare </property>
    <property value="-0.05"> motioncue/pitch-target-rad </property>
    <event name="engine and trim">
      <condition> simulation/sim-time-sec ge 0.0 </condition>
      <set name="propulsion/engine[0]/set-running" value="1"/>
      <set name="fcs/mixture-cmd-norm" value="1.0"/>
      <set name="propulsion/magneto_cmd" value="3"/>
      <set name="fcs/flap-cmd-norm" value="0.66"/>
      <set name="ap/roll-attitude-mode" value="1"/>
      <set name="ap/autopilot-roll-on" value="1"/>
      <set name="simulation/do_simple_trim" value="1"/>
    </event>
    <event name="idle, nose down">
      <condition> position/h-agl-ft le 60.0 </condition>
      <set name="fcs/throttle-cmd-norm" value="0.0" action="FG_RAMP" tc="1.0"/>
      <set name="motioncue/no-flare" value="1"/>
    </event>
    <event name="pilot: nose-down attitude, no flare" continuous="true">
      <condition> motioncue/no-flare ge 1 </condition>
      <set name="fcs/elevator-cmd-norm">
        <function>
          <sum>
            <product><value>4.0</value><difference><property>attitude/theta-rad</property><property>motioncue/pitch-target-rad</property></difference></product>
            <property>velocities/q-rad_sec</property>
          </sum>
        </function>
      </set>
    </event>
    <event name="late, too small flare">
      <condition> position/h-agl-ft le 9.0 </condition>
      <set name="motioncue/pitch-target-rad" value="0.05" action="FG_RAMP" tc="0.5"/>
    </event>
  </run>
</runscript>
