<?xml version="1.0"?>
<runscript name="Cessna 172: taxi over rough ground with a left and a right turn (40 s)">
  <description>
    Ground handling for motion cueing: engine at 40 % throttle from rest, the autopilot's heading
    hold steering the nose wheel: straight, then a 60 deg turn left and a 90 deg turn right
    (yaw rate of both signs, the lateral force of the turns), over rough ground: the terrain
    elevation under the aircraft is set every step from the distance rolled (three sine
    waves, 0.7 to 3.1 m long, 0.8 to 1.5 cm high: all wheels ride the same profile, so the gear
    struts' heave and the pitch it excites, no roll from the bumps).
  </description>
  <use aircraft="c172x" initialize="reset00"/>
  <run start="0.0" end="40" dt="0.00833333333333333333">
    <property value="1"> fcs/left-brake-cmd-norm </property>
    <property value="1"> fcs/right-brake-cmd-norm </property>
    <property value="1"> fcs/center-brake-cmd-norm </property>
    <property value="0.0"> guidance/specified-heading-rad </property>
    <property value="1"> guidance/heading-selector-switch </property>
    <event name="engine start">
      <condition> simulation/sim-time-sec >= 0.25 </condition>
      <set name="fcs/throttle-cmd-norm" value="0.4" action="FG_RAMP" tc="1.0"/>
      <set name="fcs/mixture-cmd-norm" value="1.0"/>
      <set name="propulsion/magneto_cmd" value="3"/>
      <set name="propulsion/starter_cmd" value="1"/>
      <set name="ap/roll-attitude-mode" value="1"/>
      <set name="ap/autopilot-roll-on" value="1"/>
    </event>
    <event name="brake release">
      <condition> simulation/sim-time-sec >= 2.0 </condition>
      <set name="fcs/left-brake-cmd-norm" value="0"/>
      <set name="fcs/right-brake-cmd-norm" value="0"/>
      <set name="fcs/center-brake-cmd-norm" value="0"/>
    </event>
    <event name="rough ground" continuous="true">
      <condition> simulation/sim-time-sec >= 2.0 </condition>
      <set name="position/terrain-elevation-asl-ft">
        <function>
          <sum>
            <product><value>0.05</value><sin><product><value>2.03</value><property>position/distance-from-start-mag-mt</property></product></sin></product>
            <product><value>0.035</value><sin><product><value>4.83</value><property>position/distance-from-start-mag-mt</property></product></sin></product>
            <product><value>0.025</value><sin><product><value>8.98</value><property>position/distance-from-start-mag-mt</property></product></sin></product>
          </sum>
        </function>
      </set>
    </event>
    <event name="turn left">
      <condition> simulation/sim-time-sec >= 12.0 </condition>
      <set name="guidance/specified-heading-rad" value="-1.047"/>
    </event>
    <event name="turn right">
      <condition> simulation/sim-time-sec >= 24.0 </condition>
      <set name="guidance/specified-heading-rad" value="0.524"/>
    </event>
  </run>
</runscript>
