<?xml version="1.0"?>
<runscript name="Boeing 737: gear and flap changes, speedbrake, idle thrust and a slow pull to the stall with recovery (50 s)">
  <description>
    Configuration changes and an approach to stall at 10000 ft (motion effects: gear kicks,
    flap and spoiler buffet, stall buffet): trimmed level at 190 KCAS with the gear down; gear
    up at 2 s (5 s transit), flaps 0.25 from 8 s, idle thrust at 10 s, speedbrake out 12-20 s,
    gear down at 22 s, a slow nose-up elevator ramp from 14 s (speed falls about 2 kt/s,
    angle of attack rises through the 737's 13.2 deg lift peak); recovery when alpha
    reaches 15 deg (about 39 s): less back pressure and full thrust.
  </description>
  <use aircraft="737" initialize="approach_stall_init"/>
  <run start="0" end="50" dt="0.00833333333333333333">
    <event name="trim">
      <condition> simulation/sim-time-sec ge 0.0 </condition>
      <set name="simulation/do_simple_trim" value="1"/>
    </event>
    <event name="gear up">
      <condition> simulation/sim-time-sec ge 2.0 </condition>
      <set name="gear/gear-cmd-norm" value="0"/>
    </event>
    <event name="flaps">
      <condition> simulation/sim-time-sec ge 8.0 </condition>
      <set name="fcs/flap-cmd-norm" value="0.25"/>
    </event>
    <event name="idle">
      <condition> simulation/sim-time-sec ge 10.0 </condition>
      <set name="fcs/throttle-cmd-norm[0]" value="0.0" action="FG_RAMP" tc="2.0"/>
      <set name="fcs/throttle-cmd-norm[1]" value="0.0" action="FG_RAMP" tc="2.0"/>
    </event>
    <event name="speedbrake out">
      <condition> simulation/sim-time-sec ge 12.0 </condition>
      <set name="fcs/speedbrake-cmd-norm" value="1.0"/>
    </event>
    <event name="slow pull">
      <condition> simulation/sim-time-sec ge 14.0 </condition>
      <set name="fcs/elevator-cmd-norm" value="-0.5" action="FG_RAMP" tc="22.0"/>
    </event>
    <event name="speedbrake in">
      <condition> simulation/sim-time-sec ge 20.0 </condition>
      <set name="fcs/speedbrake-cmd-norm" value="0.0"/>
    </event>
    <event name="gear down">
      <condition> simulation/sim-time-sec ge 22.0 </condition>
      <set name="gear/gear-cmd-norm" value="1"/>
    </event>
    <event name="stall recovery">
      <condition> aero/alpha-deg ge 15.0 </condition>
      <set name="fcs/elevator-cmd-norm" value="-0.25" action="FG_RAMP" tc="1.5"/>
      <set name="fcs/throttle-cmd-norm[0]" value="1.0" action="FG_RAMP" tc="2.0"/>
      <set name="fcs/throttle-cmd-norm[1]" value="1.0" action="FG_RAMP" tc="2.0"/>
    </event>
  </run>
</runscript>
