<?xml version="1.0"?>
<runscript name="Boeing 737: light turbulence in cruise at FL300, wings held level (30 s)">
  <description>
    Turbulence for motion cueing: trimmed level cruise at 30000 ft and 750 ft/s TAS, a wing
    leveler on the ailerons (the 737 has no autopilot in JSBSim: aileron = -(2 phi + 1 p), rad and
    rad/s), elevator and thrust left at the trim, and from 2 s light (MIL-F-8785C 10^-2 exceedance, 15 kt at 20 ft)
    Dryden turbulence of JSBSim's MIL-F-8785C model (atmosphere/turb-type 3), a fixed random seed:
    the same jolts every flight (heave and sway, roll and yaw).
  </description>
  <use aircraft="737" initialize="cruise_init"/>
  <run start="0" end="30" dt="0.00833333333333333333">
    <property value="1234"> simulation/randomseed </property>
    <event name="engines">
      <condition> simulation/sim-time-sec le 0.1 </condition>
      <set name="propulsion/engine[0]/set-running" value="1"/>
      <set name="propulsion/engine[1]/set-running" value="1"/>
    </event>
    <event name="trim">
      <condition> simulation/sim-time-sec gt 0.1 </condition>
      <set name="simulation/do_simple_trim" value="1"/>
    </event>
    <event name="wing leveler" continuous="true">
      <condition> simulation/sim-time-sec ge 0.5 </condition>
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
    <event name="turbulence on">
      <condition> simulation/sim-time-sec ge 2.0 </condition>
      <set name="atmosphere/turb-type" value="3"/>
      <set name="atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps" value="25"/>
      <set name="atmosphere/turbulence/milspec/severity" value="3"/>
    </event>
  </run>
</runscript>
