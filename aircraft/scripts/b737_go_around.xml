<?xml version="1.0"?>
<runscript name="Boeing 737: go-around from 50 ft: TOGA thrust, pitch-up to 15 deg, flaps 15, gear up (30 s)">
  <description>
    Balked landing for motion cueing: trimmed on a 3 deg glide path at 150 ft and 145 KTAS, flaps
    30 and gear down, wings held level; at 50 ft the pilot goes around: both throttles to TOGA in
    2 s (the surge of the spool-up), rotation to a 15 deg climb attitude (a pitch hold on the
    elevator: pitch rate onset, the vertical load of the pull-up), flaps 15 after 2 s and the gear
    up 5 s after the go-around (gear transit kick) in the climb.
  </description>
  <use aircraft="737" initialize="approach_init"/>
  <run start="0" end="30" dt="0.00833333333333333333">
    <property value="0"> motioncue/go-around </property>
    <event name="landing configuration and trim">
      <condition> simulation/sim-time-sec ge 0.0 </condition>
      <set name="fcs/flap-cmd-norm" value="0.75"/>
      <set name="gear/gear-cmd-norm" value="1"/>
      <set name="simulation/do_simple_trim" value="1"/>
    </event>
    <event name="wing leveler" continuous="true">
      <condition> simulation/sim-time-sec ge 0.1 </condition>
      <set name="fcs/aileron-cmd-norm">
        <function>
          <product>
            <value>-1.0</value>
            <sum>
              <product><value>2.0</value><property>attitude/phi-rad</property></product>
              <property>velocities/p-rad_sec</property>
            </sum>
          </product>
        </function>
      </set>
    </event>
    <event name="go around: TOGA">
      <condition> position/h-agl-ft le 50.0 </condition>
      <set name="fcs/throttle-cmd-norm[0]" value="1.0" action="FG_RAMP" tc="2.0"/>
      <set name="fcs/throttle-cmd-norm[1]" value="1.0" action="FG_RAMP" tc="2.0"/>
      <set name="motioncue/go-around" value="1"/>
    </event>
    <event name="pilot: pitch up to the climb attitude" continuous="true">
      <condition> motioncue/go-around ge 1 </condition>
      <set name="fcs/elevator-cmd-norm">
        <function>
          <sum>
            <product><value>4.0</value><difference><property>attitude/theta-rad</property><value>0.26</value></difference></product>
            <product><value>2.0</value><property>velocities/q-rad_sec</property></product>
          </sum>
        </function>
      </set>
    </event>
    <event name="flaps 15">
      <condition> motioncue/go-around ge 1 </condition>
      <delay>2.0</delay>
      <set name="fcs/flap-cmd-norm" value="0.375"/>
    </event>
    <event name="gear up">
      <condition> motioncue/go-around ge 1 </condition>
      <delay>5.0</delay>
      <set name="gear/gear-cmd-norm" value="0"/>
    </event>
  </run>
</runscript>
