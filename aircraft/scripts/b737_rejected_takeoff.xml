<?xml version="1.0"?>
<runscript name="Boeing 737: rejected takeoff at 120 KCAS: idle, full brakes and spoilers to a stop (20 s)">
  <description>
    Rejected takeoff for motion cueing: the takeoff roll on runway 09 from 100 KTAS at full
    thrust (surge); at 120 KCAS, below V1, the takeoff is abandoned: both throttles to idle in
    0.5 s, full braking on both mains (the RTO autobrake's maximum) and the spoilers out: the
    sustained deceleration of braking (the tilt cue, about 0.65 g), then the stop on the runway.
  </description>
  <use aircraft="737" initialize="takeoff_roll_init"/>
  <run start="0" end="20" dt="0.00833333333333333333">
    <event name="engines, takeoff thrust">
      <condition> simulation/sim-time-sec le 0.1 </condition>
      <set name="propulsion/engine[0]/set-running" value="1"/>
      <set name="propulsion/engine[1]/set-running" value="1"/>
      <set name="fcs/flap-cmd-norm" value="0.25"/>
      <set name="fcs/throttle-cmd-norm[0]" value="1.0"/>
      <set name="fcs/throttle-cmd-norm[1]" value="1.0"/>
    </event>
    <event name="reject">
      <condition> velocities/vc-kts ge 120 </condition>
      <set name="fcs/throttle-cmd-norm[0]" value="0.0" action="FG_RAMP" tc="0.5"/>
      <set name="fcs/throttle-cmd-norm[1]" value="0.0" action="FG_RAMP" tc="0.5"/>
      <set name="fcs/left-brake-cmd-norm" value="1.0" action="FG_RAMP" tc="0.5"/>
      <set name="fcs/right-brake-cmd-norm" value="1.0" action="FG_RAMP" tc="0.5"/>
      <set name="fcs/speedbrake-cmd-norm" value="1.0"/>
      <set name="fcs/spoiler-cmd-norm" value="1.0"/>
    </event>
  </run>
</runscript>
