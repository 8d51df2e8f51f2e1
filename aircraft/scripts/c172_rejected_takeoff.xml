<?xml version="1.0"?>
<runscript name="Cessna 172: rejected takeoff at 45 KCAS, idle and full braking to a stop (30 s)">
  <description>
    Rejected takeoff for motion cueing: full-throttle roll from rest (surge onset), at 45 KCAS,
    just short of the 51 KCAS rotation, the takeoff is abandoned: throttle to idle in 0.3 s,
    flaps up and full braking on both mains (a sustained deceleration of about 0.3 g: the tilt
    cue of braking, then the jolt as the aircraft stops and rocks on its nose gear).
    Heading hold keeps the c172x on the runway (shared/reference/jsbsim.md).
  </description>
  <use aircraft="c172x" initialize="reset00"/>
  <run start="0.0" end="30" dt="0.00833333333333333333">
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

    <event name="reject">
      <condition> velocities/vc-kts >= 45 </condition>
      <set name="fcs/throttle-cmd-norm" value="0.0" action="FG_RAMP" tc="0.3"/>
      <set name="fcs/flap-cmd-norm" value="0.0"/>
      <set name="fcs/left-brake-cmd-norm" value="1.0" action="FG_RAMP" tc="0.5"/>
      <set name="fcs/right-brake-cmd-norm" value="1.0" action="FG_RAMP" tc="0.5"/>
    </event>
  </run>
</runscript>
