<?xml version="1.0"?>
<runscript name="Cessna 172: power-off stall from cruise with buffet, nose drop and recovery (40 s)">
  <description>
    Stall for motion cueing: trimmed level at 4000 ft and 100 KTAS, throttle to idle at 2 s
    and from 3 s a slow pull (a pitch attitude hold whose target rises 1.6 deg/s): speed falls,
    the elevator reaches its aft stop and the angle of attack the c172x's lift peak (16 deg,
    aero/alpha-max-rad: the buffet of the motion effects comes in); at 15.5 deg the pilot
    recovers: elevator forward, full throttle, and 2 s later a pitch hold back to level flight;
    wings held level by the autopilot throughout.
  </description>
  <use aircraft="c172x" initialize="reset01"/>
  <run start="0" end="40" dt="0.00833333333333333333">
    <property value="0"> motioncue/recovered </property>
    <property value="0"> motioncue/pulling </property>
    <property value="0.02"> motioncue/pitch-target-rad </property>
    <event name="engine and trim">
      <condition> simulation/sim-time-sec ge 0.0 </condition>
      <set name="propulsion/engine[0]/set-running" value="1"/>
      <set name="fcs/mixture-cmd-norm" value="1.0"/>
      <set name="propulsion/magneto_cmd" value="3"/>
      <set name="simulation/do_simple_trim" value="1"/>
    </event>
    <event name="wings level">
      <condition> simulation/sim-time-sec ge 0.1 </condition>
      <set name="ap/roll-attitude-mode" value="0"/>
      <set name="ap/autopilot-roll-on" value="1"/>
    </event>
    <event name="idle">
      <condition> simulation/sim-time-sec ge 2.0 </condition>
      <set name="fcs/throttle-cmd-norm" value="0.0" action="FG_RAMP" tc="1.0"/>
    </event>
    <event name="slow pull: pitch attitude up 1 deg/s">
      <condition> simulation/sim-time-sec ge 3.0 </condition>
      <set name="motioncue/pulling" value="1"/>
      <set name="motioncue/pitch-target-rad" value="0.45" action="FG_RAMP" tc="16.0"/>
    </event>
    <event name="pilot: pitch attitude on the elevator (about the trim)" continuous="true">
      <condition>
        motioncue/pulling ge 1
        motioncue/recovered lt 0.5
      </condition>
      <set name="fcs/elevator-cmd-norm">
        <function>
          <sum>
            <product><value>10.0</value><difference><property>attitude/theta-rad</property><property>motioncue/pitch-target-rad</property></difference></product>
            <property>velocities/q-rad_sec</property>
          </sum>
        </function>
      </set>
    </event>
    <event name="stall recovery">
      <condition> aero/alpha-deg ge 15.5 </condition>
      <set name="motioncue/recovered" value="0.5"/>
      <set name="fcs/elevator-cmd-norm" value="0.2" action="FG_RAMP" tc="0.5"/>
      <set name="fcs/throttle-cmd-norm" value="1.0" action="FG_RAMP" tc="1.0"/>
    </event>
    <event name="back to level flight">
      <condition> aero/alpha-deg ge 15.5 </condition>
      <delay>2.0</delay>
      <set name="motioncue/recovered" value="1"/>
    </event>
    <event name="pilot: pitch hold to level" continuous="true">
      <condition> motioncue/recovered ge 1 </condition>
      <set name="fcs/elevator-cmd-norm">
        <function>
          <sum>
            <product><value>3.0</value><difference><property>attitude/theta-rad</property><value>0.03</value></difference></product>
            <property>velocities/q-rad_sec</property>
          </sum>
        </function>
      </set>
    </event>
  </run>
</runscript>
