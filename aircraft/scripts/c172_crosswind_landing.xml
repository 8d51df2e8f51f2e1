<?xml version="1.0"?>
<runscript name="Cessna 172: crosswind landing, 9 kt from the right, decrab with rudder at touchdown (30 s)">
  <description>
    Crosswind landing for motion cueing: a steady 9 kt wind from the right (east) of the
    north-facing runway; the c172x is trimmed on the 3 deg glide path at 100 ft crabbed 8 deg
    into the wind (heading hold on 8 deg); flare at 25 ft; at 10 ft the pilot decrabs: left
    rudder (a heading hold on the rudder to the runway heading, positive rudder yaws the c172x
    left: the yaw onset) and a little right aileron into the wind; main-gear touchdown, then nose
    wheel steering on the runway heading and braking.
  </description>
  <use aircraft="c172x" initialize="crosswind_approach_init"/>
  <run start="0.0" end="30" dt="0.00833333333333333333">
    <property value="0.1396"> guidance/specified-heading-rad </property>
    <property value="1"> guidance/heading-selector-switch </property>
    <property value="0"> motioncue/decrab </property>
    <event name="wind, engine and trim">
      <condition> simulation/sim-time-sec ge 0.0 </condition>
      <set name="atmosphere/wind-east-fps" value="-15.2"/>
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
    <event name="decrab">
      <condition> position/h-agl-ft le 10.0 </condition>
      <set name="ap/autopilot-roll-on" value="0"/>
      <set name="motioncue/decrab" value="1"/>
      <set name="guidance/specified-heading-rad" value="0.0"/>
      <set name="fcs/aileron-cmd-norm" value="0.04" action="FG_RAMP" tc="1.0"/>
    </event>
    <event name="pilot: rudder to the runway heading" continuous="true">
      <condition> motioncue/decrab ge 1 </condition>
      <set name="fcs/rudder-cmd-norm">
        <function>
          <sum>
            <product><value>-3.0</value><property>guidance/angle-to-heading-rad</property></product>
            <product><value>1.0</value><property>velocities/r-rad_sec</property></product>
          </sum>
        </function>
      </set>
    </event>
    <event name="rollout: steering on the runway heading, brakes">
      <condition> gear/unit[1]/WOW ge 1 </condition>
      <delay>2.0</delay>
      <set name="ap/autopilot-roll-on" value="1"/>
      <set name="fcs/aileron-cmd-norm" value="0.0" action="FG_RAMP" tc="2.0"/>
      <set name="fcs/elevator-cmd-norm" value="0.0" action="FG_RAMP" tc="2.0"/>
      <set name="fcs/left-brake-cmd-norm" value="0.5" action="FG_RAMP" tc="1.0"/>
      <set name="fcs/right-brake-cmd-norm" value="0.5" action="FG_RAMP" tc="1.0"/>
    </event>
  </run>
</runscript>
