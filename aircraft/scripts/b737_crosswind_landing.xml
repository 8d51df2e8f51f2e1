<?xml version="1.0"?>
<runscript name="Boeing 737: crosswind landing, 18 kt from the right, decrab with rudder just before touchdown (35 s)">
  <description>
    Crosswind landing for motion cueing: a steady 18 kt wind from the right (south) of runway 09;
    the 737 on the 3 deg glide path at 150 ft and 145 KTAS, flaps 30 and gear down, crabbed 7.1 deg
    into the wind (heading 097, the track on the runway; the wind is in the initialisation file: a
    wind set here at t = 0 is cleared by the trim), wings held level; flare at 35 ft
    (thrust to idle, a sink-rate hold on the elevator); at 15 ft the pilot decrabs: left rudder (a
    heading hold on the rudder to the runway heading, positive rudder yaws the 737 left: the yaw
    onset) and right aileron into the wind; main-gear touchdown, ground spoilers, the nose lowered,
    then the nose wheel and the rudder on the runway heading and braking.
  </description>
  <use aircraft="737" initialize="crosswind_approach_init"/>
  <run start="0" end="35" dt="0.00833333333333333333">
    <property value="0"> motioncue/flare </property>
    <property value="0"> motioncue/decrab </property>
    <property value="1.6947"> motioncue/heading-target-rad </property>
    <property value="0"> motioncue/bank-target-rad </property>
    <event name="wind, landing configuration and trim">
      <condition> simulation/sim-time-sec ge 0.0 </condition>
      <set name="fcs/flap-cmd-norm" value="0.75"/>
      <set name="gear/gear-cmd-norm" value="1"/>
      <set name="simulation/do_simple_trim" value="0"/>
    </event>
    <event name="wing leveler" continuous="true">
      <condition> simulation/sim-time-sec ge 0.1 </condition>
      <set name="fcs/aileron-cmd-norm">
        <function>
          <product>
            <value>-1.0</value>
            <sum>
              <product><value>8.0</value><difference><property>attitude/phi-rad</property><property>motioncue/bank-target-rad</property></difference></product>
              <product><value>2.0</value><property>velocities/p-rad_sec</property></product>
            </sum>
          </product>
        </function>
      </set>
    </event>
    <event name="flare: idle">
      <condition> position/h-agl-ft le 35.0 </condition>
      <set name="fcs/throttle-cmd-norm[0]" value="0.0" action="FG_RAMP" tc="2.0"/>
      <set name="fcs/throttle-cmd-norm[1]" value="0.0" action="FG_RAMP" tc="2.0"/>
      <set name="motioncue/flare" value="1"/>
    </event>
    <event name="pilot: flare, the sink rate down with the height" continuous="true">
      <condition> motioncue/flare ge 1 </condition>
      <set name="fcs/elevator-cmd-norm">
        <function>
          <sum>
            <product><value>0.06</value><sum><property>velocities/h-dot-fps</property><max><value>2.0</value><product><value>0.4</value><difference><property>position/h-agl-ft</property><value>4.0</value></difference></product></max></sum></product>
            <product><value>1.5</value><property>velocities/q-rad_sec</property></product>
          </sum>
        </function>
      </set>
    </event>
    <event name="decrab">
      <condition> position/h-agl-ft le 15.0 </condition>
      <set name="motioncue/decrab" value="1"/>
      <set name="motioncue/heading-target-rad" value="1.5708"/>
      <set name="motioncue/bank-target-rad" value="0.035" action="FG_RAMP" tc="1.0"/>
    </event>
    <event name="pilot: rudder to the runway heading" continuous="true">
      <condition> motioncue/decrab ge 1 </condition>
      <set name="fcs/rudder-cmd-norm">
        <function>
          <sum>
            <product><value>10.0</value><difference><property>attitude/psi-rad</property><property>motioncue/heading-target-rad</property></difference></product>
            <product><value>3.0</value><property>velocities/r-rad_sec</property></product>
          </sum>
        </function>
      </set>
    </event>
    <event name="main-gear touchdown: ground spoilers, the nose lowered">
      <condition> gear/unit[1]/WOW ge 1 </condition>
      <set name="motioncue/flare" value="0"/>
      <set name="fcs/spoiler-cmd-norm" value="1.0"/>
      <set name="fcs/elevator-cmd-norm" value="0.0" action="FG_RAMP" tc="1.5"/>
    </event>
    <event name="nose wheel on the runway heading" continuous="true">
      <condition> gear/unit[0]/WOW ge 1 </condition>
      <set name="fcs/steer-cmd-norm">
        <function>
          <product>
            <value>-1.0</value>
            <sum>
              <product><value>10.0</value><difference><property>attitude/psi-rad</property><property>motioncue/heading-target-rad</property></difference></product>
              <product><value>3.0</value><property>velocities/r-rad_sec</property></product>
            </sum>
          </product>
        </function>
      </set>
    </event>
    <event name="brakes">
      <condition> gear/unit[1]/WOW ge 1 </condition>
      <delay>1.0</delay>
      <set name="motioncue/bank-target-rad" value="0.0" action="FG_RAMP" tc="1.0"/>
      <set name="fcs/left-brake-cmd-norm" value="0.5" action="FG_RAMP" tc="1.0"/>
      <set name="fcs/right-brake-cmd-norm" value="0.5" action="FG_RAMP" tc="1.0"/>
    </event>
  </run>
</runscript>
