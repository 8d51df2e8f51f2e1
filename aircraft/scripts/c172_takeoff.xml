<?xml version="1.0"?>
<runscript name="Cessna 172: takeoff roll, rotation, climb and a right turn (60 s)">
  <description>
    Light-aircraft takeoff for motion cueing: full-throttle roll from rest on the runway
    (surge onset and runway rumble), autopilot rotation at 51 KCAS (pitch-up), climb to
    1000 ft, and from 38 s a right bank into a sustained turn (roll onset, sustained bank).
    Heading hold keeps the c172x on the runway (shared/reference/jsbsim.md).
  </description>
  <use aircraft="c172x" initialize="reset00"/>
  <run start="0.0" end="60" dt="0.00833333333333333333">
    <property value="1"> fcs/left-brake-cmd-norm </property>
    <property value="1"> fcs/right-brake-cmd-norm </property>
    <property value="1"> fcs/center-brake-cmd-norm </property>
    <property value="0.0"> guidance/specified-heading-rad </property>
    <property value="1"> guidance/heading-selector-switch </property>
    <property value="2498"> simulation/randomseed </property>

    <event name="engine start">
      <condition> simulation/sim-time-sec >= 0.25 </condition>
      <set name="fcs/throttle-cmd-norm" value="1.0" action="FG_RAMP" tc="0.5"/>
      <set name="fcs/mixture-cmd-norm" value="1.0"/>
      <set name="propulsion/magneto_cmd" value="3"/>
      <set name="propulsion/starter_cmd" value="1"/>
      <set name="ap/roll-attitude-mode" value="1"/>
      <set name="ap/autopilot-roll-on" value="1"/>
    </event>

    <event name="brake release">
      <condition> simulation/sim-time-sec >= 3.0 </condition>
      <set name="fcs/left-brake-cmd-norm" value="0"/>
      <set name="fcs/right-brake-cmd-norm" value="0"/>
      <set name="fcs/center-brake-cmd-norm" value="0"/>
      <set name="fcs/flap-cmd-norm" value="0.33"/>
    </event>

    <event name="rotate">
      <condition> velocities/vc-kts >= 51 </condition>
      <set name="ap/altitude_setpoint" value="1000.0"/>
      <set name="ap/altitude_hold" value="1"/>
    </event>

    <event name="turn right">
      <condition> simulation/sim-time-sec >= 38.0 </condition>
      <set name="guidance/specified-heading-rad" value="1.22"/>
    </event>
  </run>
</runscript>
