<?xml version="1.0"?>
<runscript name="Cessna 172: engine failure in the climb after takeoff, nose down to the glide (35 s)">
  <description>
    Engine failure after takeoff for motion cueing: trimmed in the initial climb at 150 ft
    (65 KTAS, 5 deg climb, flaps 10 deg) full throttle, the pilot holding the climb attitude; at 300 ft the engine quits
    (ignition lost: magnetos off, the propeller windmills): thrust and the propeller's torque and
    slipstream go at once (surge drop, a yaw and roll kick); after 1 s the pilot lowers the nose
    to the glide attitude (a pitch hold at -4 deg on the elevator, wings held level) and glides
    straight ahead.
  </description>
  <use aircraft="c172x" initialize="climb_init"/>
  <run start="0.0" end="35" dt="0.00833333333333333333">
    <property value="0.0"> guidance/specified-heading-rad </property>
    <property value="1"> guidance/heading-selector-switch </property>
    <!-- the pilot's pitch attitude target (rad): the climb's 7.7 deg, then the glide's -4 deg -->
    <property value="0.135"> motioncue/pitch-target-rad </property>
    <event name="engine and trim in the climb">
      <condition> simulation/sim-time-sec ge 0.0 </condition>
      <set name="propulsion/engine[0]/set-running" value="1"/>
      <set name="fcs/mixture-cmd-norm" value="1.0"/>
      <set name="propulsion/magneto_cmd" value="3"/>
      <set name="fcs/flap-cmd-norm" value="0.33"/>
      <set name="simulation/do_simple_trim" value="1"/>
    </event>
    <event name="climb power, heading hold">
      <condition> simulation/sim-time-sec ge 0.1 </condition>
      <set name="fcs/throttle-cmd-norm" value="1.0" action="FG_RAMP" tc="2.0"/>
      <set name="ap/roll-attitude-mode" value="1"/>
      <set name="ap/autopilot-roll-on" value="1"/>
    </event>
    <event name="pilot: pitch attitude hold on the elevator (about the trim)" continuous="true">
      <condition> simulation/sim-time-sec ge 0.1 </condition>
      <set name="fcs/elevator-cmd-norm">
        <function>
          <sum>
            <product><value>4.0</value><difference><property>attitude/theta-rad</property><property>motioncue/pitch-target-rad</property></difference></product>
            <property>velocities/q-rad_sec</property>
          </sum>
        </function>
      </set>
    </event>
    <event name="engine failure">
      <condition> position/h-agl-ft ge 300 </condition>
      <set name="propulsion/magneto_cmd" value="0"/>
    </event>
    <event name="pilot: glide attitude, wings level">
      <condition> position/h-agl-ft ge 300 </condition>
      <delay>1.0</delay>
      <set name="motioncue/pitch-target-rad" value="-0.07" action="FG_RAMP" tc="1.5"/>
      <set name="ap/roll-attitude-mode" value="0"/>
    </event>
  </run>
</runscript>
