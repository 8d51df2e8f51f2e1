<?xml version="1.0"?>
<runscript name="Boeing 737: left engine failure at V1 (130 KCAS), rudder, rotation and climb on one engine (35 s)">
  <description>
    Engine failure after V1 for motion cueing: the takeoff roll on runway 09 from 100 KTAS at
    full thrust; at 130 KCAS the left engine fails (propulsion/engine[0]/set-running 0): the thrust
    asymmetry yaws the 737 left (yaw and lateral kick); after 1 s of pilot reaction the rudder
    and nose wheel steering hold the runway heading, rotation at 140 KCAS (a pitch hold toward 12 deg on
    the elevator: lift-off at 8 deg), the rudder keeps the heading, 5 deg left of the runway's,
    in the one-engine climb.
  </description>
  <use aircraft="737" initialize="takeoff_roll_init"/>
  <run start="0" end="35" dt="0.00833333333333333333">
    <property value="0"> motioncue/rudder-hold </property>
    <property value="0"> motioncue/pitch-hold </property>
    <event name="engines">
      <condition> simulation/sim-time-sec le 0.1 </condition>
      <set name="propulsion/engine[0]/set-running" value="1"/>
      <set name="propulsion/engine[1]/set-running" value="1"/>
      <set name="fcs/flap-cmd-norm" value="0.25"/>
      <set name="fcs/throttle-cmd-norm[0]" value="1.0"/>
      <set name="fcs/throttle-cmd-norm[1]" value="1.0"/>
    </event>
    <event name="V1: left engine fails">
      <condition> velocities/vc-kts ge 130 </condition>
      <set name="propulsion/engine[0]/set-running" value="0"/>
      <set name="fcs/throttle-cmd-norm[0]" value="0.0"/>
    </event>
    <event name="pilot: rudder and steering on the runway heading">
      <condition> velocities/vc-kts ge 130 </condition>
      <delay>1.0</delay>
      <set name="motioncue/rudder-hold" value="1"/>
    </event>
    <event name="rudder and nose wheel: heading hold on 090" continuous="true">
      <condition> motioncue/rudder-hold ge 1 </condition>
      <set name="fcs/rudder-cmd-norm">
        <function>
          <sum>
            <product><value>6.0</value><difference><property>attitude/psi-rad</property><value>1.5708</value></difference></product>
            <product><value>1.0</value><property>velocities/r-rad_sec</property></product>
          </sum>
        </function>
      </set>
    </event>
    <event name="VR: rotate">
      <condition> velocities/vc-kts ge 140 </condition>
      <set name="motioncue/pitch-hold" value="1"/>
    </event>
    <event name="pitch hold at the climb attitude" continuous="true">
      <condition> motioncue/pitch-hold ge 1 </condition>
      <set name="fcs/elevator-cmd-norm">
        <function>
          <sum>
            <product><value>8.0</value><difference><property>attitude/theta-rad</property><value>0.21</value></difference></product>
            <product><value>3.0</value><property>velocities/q-rad_sec</property></product>
          </sum>
        </function>
      </set>
    </event>
    <event name="gear up">
      <condition> position/h-agl-ft ge 50 </condition>
      <set name="gear/gear-cmd-norm" value="0"/>
    </event>
  </run>
</runscript>
