<?xml version="1.0"?>
<runscript name="Cessna 172: short final, flare, touchdown and braking rollout (45 s)">
  <description>
    Approach with a ground event: trimmed on a 3 deg glide path at 100 ft, flare at 25 ft
    (pitch-up, sink-rate arrest), main-gear touchdown bump, nose-down derotation and braking
    on the runway (sustained deceleration: tilt cue).
  </description>
  <use aircraft="c172x" initialize="approach_init"/>
  <run start="0.0" end="45" dt="0.00833333333333333333">
    <property value="0.0"> guidance/specified-heading-rad </property>
    <property value="1"> guidance/heading-selector-switch </property>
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
    <event name="flare">
      <condition> position/h-agl-ft le 25.0 </condition>
      <set name="fcs/throttle-cmd-norm" value="0.0" action="FG_RAMP" tc="1.0"/>
      <set name="fcs/elevator-cmd-norm" value="-0.1" action="FG_RAMP" tc="2.0"/>
    </event>
    <event name="touchdown">
      <condition> gear/unit[1]/WOW ge 1 </condition>
      <delay>1.5</delay>
      <set name="fcs/elevator-cmd-norm" value="0.0" action="FG_RAMP" tc="2.0"/>
    </event>
    <event name="brakes">
      <condition> gear/unit[1]/WOW ge 1 </condition>
      <delay>4.0</delay>
      <set name="fcs/left-brake-cmd-norm" value="0.8" action="FG_RAMP" tc="1.0"/>
      <set name="fcs/right-brake-cmd-norm" value="0.8" action="FG_RAMP" tc="1.0"/>
    </event>
  </run>
</runscript>
