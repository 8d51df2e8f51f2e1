<?xml version="1.0"?>
<runscript name="Cessna 172: go-around from 50 ft on short final: full power, pitch-up and climb (30 s)">
  <description>
    Balked landing for motion cueing: trimmed on a 3 deg glide path at 100 ft with full flaps;
    at 50 ft the pilot goes around: full throttle in 1 s (surge onset), pitch-up to a 9 deg climb
    attitude (a pitch hold on the elevator about the trim: the pitch rate onset and the vertical
    load of the pull-up), flaps to 10 deg 3 s later, wings held level on the heading hold.
  </description>
  <use aircraft="c172x" initialize="approach_init"/>
  <run start="0.0" end="30" dt="0.00833333333333333333">
    <property value="0.0"> guidance/specified-heading-rad </property>
    <property value="1"> guidance/heading-selector-switch </property>
    <property value="0"> motioncue/go-around </property>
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
    <event name="go around">
      <condition> position/h-agl-ft le 50.0 </condition>
      <set name="fcs/throttle-cmd-norm" value="1.0" action="FG_RAMP" tc="1.0"/>
      <set name="motioncue/go-around" value="1"/>
    </event>
    <event name="pilot: pitch up to the climb attitude (pitch hold about the trim)" continuous="true">
      <condition> motioncue/go-around ge 1 </condition>
      <set name="fcs/elevator-cmd-norm">
        <function>
          <sum>
            <product><value>4.0</value><difference><property>attitude/theta-rad</property><value>0.157</value></difference></product>
            <property>velocities/q-rad_sec</property>
          </sum>
        </function>
      </set>
    </event>
    <event name="flaps 10 deg">
      <condition> motioncue/go-around ge 1 </condition>
      <delay>3.0</delay>
      <set name="fcs/flap-cmd-norm" value="0.33"/>
    </event>
  </run>
</runscript>
