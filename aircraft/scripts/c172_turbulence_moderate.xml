<?xml version="1.0"?>
<runscript name="Cessna 172: moderate turbulence in cruise at 4000 ft, heading held (30 s)">
  <description>
    Turbulence for motion cueing: trimmed level cruise at 4000 ft and 100 KTAS (elevator and throttle
    left at the trim), the autopilot's heading hold on (banks to hold 200 deg through the gusts), and from 2 s moderate (10^-3, 30 kt at 20 ft)
    Dryden turbulence of JSBSim's MIL-F-8785C model (atmosphere/turb-type 3), a fixed random seed:
    the same jolts every flight (heave and sway, roll and yaw).
  </description>
  <use aircraft="c172x" initialize="reset01"/>
  <run start="0" end="30" dt="0.00833333333333333333">
    <property value="1234"> simulation/randomseed </property>
    <event name="engine and trim">
      <condition> simulation/sim-time-sec ge 0.0 </condition>
      <set name="propulsion/engine[0]/set-running" value="1"/>
      <set name="fcs/mixture-cmd-norm" value="1.0"/>
      <set name="propulsion/magneto_cmd" value="3"/>
      <set name="simulation/do_simple_trim" value="1"/>
    </event>
    <event name="autopilot">
      <condition> simulation/sim-time-sec ge 0.1 </condition>
      <set name="guidance/specified-heading-rad" value="3.4907"/>
      <set name="guidance/heading-selector-switch" value="1"/>
      <set name="ap/roll-attitude-mode" value="1"/>
      <set name="ap/autopilot-roll-on" value="1"/>
    </event>
    <event name="turbulence on">
      <condition> simulation/sim-time-sec ge 2.0 </condition>
      <set name="atmosphere/turb-type" value="3"/>
      <set name="atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps" value="50"/>
      <set name="atmosphere/turbulence/milspec/severity" value="4"/>
    </event>
  </run>
</runscript>
