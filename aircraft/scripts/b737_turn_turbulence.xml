<?xml version="1.0"?>
<runscript name="Boeing 737: trimmed 30 deg banked turn at FL250, moderate turbulence and a rudder doublet (60 s)">
  <description>
    Transport aircraft in turning flight: trimmed steady turn (sustained bank and yaw rate,
    which a good washout must not cue as sway), moderate MIL-F-8785C turbulence from 10 s
    (vertical and lateral jolts) and a rudder doublet at 35 s (yaw onset, sideslip, Dutch roll).
  </description>
  <use aircraft="737" initialize="cruise_steady_turn_init"/>
  <run start="0" end="60" dt="0.00833333333333333333">
    <event name="engines">
      <condition> simulation/sim-time-sec le 0.1 </condition>
      <set name="propulsion/engine[0]/set-running" value="1"/>
      <set name="propulsion/engine[1]/set-running" value="1"/>
    </event>
    <event name="trim in the turn">
      <condition> simulation/sim-time-sec gt 0.1 </condition>
      <set name="simulation/do_simple_trim" value="5"/>
    </event>
    <event name="turbulence on">
      <condition> simulation/sim-time-sec ge 10.0 </condition>
      <set name="atmosphere/turb-type" value="3"/>
      <set name="atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps" value="50"/>
      <set name="atmosphere/turbulence/milspec/severity" value="4"/>
    </event>
    <event name="rudder right">
      <condition> simulation/sim-time-sec ge 35.0 </condition>
      <set name="fcs/rudder-cmd-norm" value="0.3" action="FG_RAMP" tc="0.3"/>
    </event>
    <event name="rudder left">
      <condition> simulation/sim-time-sec ge 37.0 </condition>
      <set name="fcs/rudder-cmd-norm" value="-0.3" action="FG_RAMP" tc="0.3"/>
    </event>
    <event name="rudder centre">
      <condition> simulation/sim-time-sec ge 39.0 </condition>
      <set name="fcs/rudder-cmd-norm" value="0.0" action="FG_RAMP" tc="0.3"/>
    </event>
  </run>
</runscript>
