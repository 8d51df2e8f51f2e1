<?xml version="1.0"?>
<runscript name="Boeing 737: taxi over rough ground with a left and a right turn (40 s)">
  <description>
    Ground handling for motion cueing: from rest on runway 09, both engines at 35 % throttle to
    taxi speed (back to 15 % at 15 kt), nose wheel steering to the left
    from 12 s and to the right from 24 s (yaw rate of both signs, the lateral force of the turns),
    over rough ground: the terrain elevation under the aircraft is set every step from the distance
    rolled (three sine waves, 1.5 to 6 m long, 1 to 2 cm high: all wheels ride the same profile, so
    the gear struts' heave and the pitch it excites, no roll from the bumps).
  </description>
  <use aircraft="737" initialize="runway_init"/>
  <run start="0" end="40" dt="0.00833333333333333333">
    <event name="engines, taxi thrust">
      <condition> simulation/sim-time-sec le 0.1 </condition>
      <set name="propulsion/engine[0]/set-running" value="1"/>
      <set name="propulsion/engine[1]/set-running" value="1"/>
      <set name="fcs/throttle-cmd-norm[0]" value="0.35" action="FG_RAMP" tc="2.0"/>
      <set name="fcs/throttle-cmd-norm[1]" value="0.35" action="FG_RAMP" tc="2.0"/>
    </event>
    <event name="taxi speed held">
      <condition> velocities/vg-fps ge 25 </condition>
      <set name="fcs/throttle-cmd-norm[0]" value="0.15" action="FG_RAMP" tc="2.0"/>
      <set name="fcs/throttle-cmd-norm[1]" value="0.15" action="FG_RAMP" tc="2.0"/>
    </event>
    <event name="rough ground" continuous="true">
      <condition> simulation/sim-time-sec ge 1.0 </condition>
      <set name="position/terrain-elevation-asl-ft">
        <function>
          <sum>
            <product><value>0.065</value><sin><product><value>1.05</value><property>position/distance-from-start-mag-mt</property></product></sin></product>
            <product><value>0.045</value><sin><product><value>2.41</value><property>position/distance-from-start-mag-mt</property></product></sin></product>
            <product><value>0.035</value><sin><product><value>4.19</value><property>position/distance-from-start-mag-mt</property></product></sin></product>
          </sum>
        </function>
      </set>
    </event>
    <event name="steer left">
      <condition> simulation/sim-time-sec ge 12.0 </condition>
      <set name="fcs/steer-cmd-norm" value="-0.3" action="FG_RAMP" tc="2.0"/>
    </event>
    <event name="steer right">
      <condition> simulation/sim-time-sec ge 24.0 </condition>
      <set name="fcs/steer-cmd-norm" value="0.3" action="FG_RAMP" tc="3.0"/>
    </event>
    <event name="straight">
      <condition> simulation/sim-time-sec ge 34.0 </condition>
      <set name="fcs/steer-cmd-norm" value="0.0" action="FG_RAMP" tc="2.0"/>
    </event>
  </run>
</runscript>
