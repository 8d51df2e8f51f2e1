<?xml version="1.0"?>
<runscript name="Cessna 172: crosswind landing, 9 kt from the right, decrab with rudder just before touchdown (35 s)">
  <description>
    Crosswind landing for motion cueing: a steady 9 kt wind from the right (east) of the
    north-facing runway; the c172x on the 3 deg glide path at 100 ft and 65 KTAS, flaps 20,
    crabbed 8.0 deg into the wind (heading 008, the track on the runway; the wind is in the
    initialisation file: a wind set here at t = 0 is cleared by the trim), wings held level and
    the crab held on the rudder; flare from 25 ft (idle, the nose raised as the height decreases);
    at 8 ft the pilot decrabs: left rudder (the rudder's heading hold to the runway heading, with
    rudder against the sideslip; positive rudder yaws the c172x left: the yaw onset) and the right
    wing lowered 3.4 deg into the wind; the upwind (right) main wheel touches first, then the left
    and the nose; the nose lowered, the rudder and differential braking on the runway heading, and
    braking. The nose wheel stays straight: JSBSim's c172x autopilot (systems/Autopilot.xml) writes
    fcs/steer-cmd-norm every frame (0 with its roll autopilot off), so a script cannot steer it.
  </description>
  <use aircraft="c172x" initialize="crosswind_approach_init"/>
  <run start="0.0" end="35" dt="0.00833333333333333333">
    <property value="0.1391"> guidance/specified-heading-rad </property>
    <property value="1"> guidance/heading-selector-switch </property>
    <property value="0"> motioncue/flare </property>
    <property value="0"> motioncue/decrab </property>
    <property value="0"> motioncue/rollout </property>
    <property value="0"> motioncue/brake </property>
    <property value="0"> motioncue/bank-target-rad </property>
    <property value="0"> motioncue/aileron-trim </property>
    <property value="0"> motioncue/rudder-trim </property>
    <property value="0"> motioncue/elevator-trim </property>
    <property value="0"> motioncue/theta-trim </property>
    <event name="engine, landing configuration and trim">
      <condition> simulation/sim-time-sec ge 0.0 </condition>
      <set name="propulsion/engine[0]/set-running" value="1"/>
      <set name="fcs/mixture-cmd-norm" value="1.0"/>
      <set name="propulsion/magneto_cmd" value="3"/>
      <set name="fcs/flap-cmd-norm" value="0.66"/>
      <set name="simulation/do_simple_trim" value="1"/>
    </event>
    <event name="the trimmed controls and attitude">
      <condition> simulation/sim-time-sec ge 0.05 </condition>
      <set name="motioncue/aileron-trim"><function><property>fcs/aileron-cmd-norm</property></function></set>
      <set name="motioncue/rudder-trim"><function><property>fcs/rudder-cmd-norm</property></function></set>
      <set name="motioncue/elevator-trim"><function><property>fcs/elevator-cmd-norm</property></function></set>
      <set name="motioncue/theta-trim"><function><property>attitude/theta-rad</property></function></set>
    </event>
    <event name="pilot: wings on the bank target" continuous="true">
      <condition> simulation/sim-time-sec ge 0.1 </condition>
      <set name="fcs/aileron-cmd-norm">
        <function>
          <difference>
            <property>motioncue/aileron-trim</property>
            <sum>
              <product><value>8.0</value><difference><property>attitude/phi-rad</property><property>motioncue/bank-target-rad</property></difference></product>
              <product><value>2.0</value><property>velocities/p-rad_sec</property></product>
            </sum>
          </difference>
        </function>
      </set>
    </event>
    <event name="pilot: rudder on the heading target, against the sideslip after the decrab" continuous="true">
      <condition> simulation/sim-time-sec ge 0.1 </condition>
      <set name="fcs/rudder-cmd-norm">
        <function>
          <max><value>-1.0</value><min><value>1.0</value>
            <sum>
              <property>motioncue/rudder-trim</property>
              <product><value>-15.0</value><property>guidance/angle-to-heading-rad</property></product>
              <product><value>6.0</value><property>velocities/r-rad_sec</property></product>
              <product><value>3.0</value><property>motioncue/decrab</property><property>aero/beta-rad</property></product>
            </sum>
          </min></max>
        </function>
      </set>
    </event>
    <event name="flare: idle">
      <condition> position/h-agl-ft le 25.0 </condition>
      <set name="fcs/throttle-cmd-norm" value="0.0" action="FG_RAMP" tc="1.0"/>
      <set name="motioncue/flare" value="1"/>
    </event>
    <event name="pilot: flare, the nose raised as the height decreases" continuous="true">
      <condition> motioncue/flare ge 1 </condition>
      <set name="fcs/elevator-cmd-norm">
        <function>
          <sum>
            <property>motioncue/elevator-trim</property>
            <product><value>8.0</value><difference><property>attitude/theta-rad</property>
              <sum><property>motioncue/theta-trim</property>
                <product><value>0.08</value><min><value>1</value><max><value>0</value>
                  <quotient><difference><value>25.0</value><property>position/h-agl-ft</property></difference><value>18.0</value></quotient>
                </max></min></product></sum></difference></product>
            <product><value>1.0</value><property>velocities/q-rad_sec</property></product>
          </sum>
        </function>
      </set>
    </event>
    <event name="decrab">
      <condition> position/h-agl-ft le 8.0 </condition>
      <set name="motioncue/decrab" value="1"/>
      <set name="guidance/specified-heading-rad" value="0.0" action="FG_RAMP" tc="1.0"/>
      <set name="motioncue/bank-target-rad" value="0.06" action="FG_RAMP" tc="1.0"/>
    </event>
    <event name="main-gear touchdown: the nose lowered">
      <condition> gear/wow ge 1 </condition>
      <set name="motioncue/flare" value="0"/>
      <set name="fcs/elevator-cmd-norm" value="0.0" action="FG_RAMP" tc="1.0"/>
    </event>
    <event name="nose-wheel touchdown">
      <condition> gear/unit[0]/WOW ge 1 </condition>
      <set name="motioncue/rollout" value="1"/>
    </event>
    <event name="pilot: differential braking on the runway heading" continuous="true">
      <condition> motioncue/rollout ge 1 </condition>
      <set name="fcs/left-brake-cmd-norm">
        <function>
          <max><value>0</value><min><value>1</value><sum><property>motioncue/brake</property>
            <product><value>-5.0</value><property>guidance/angle-to-heading-rad</property></product>
            <product><value>2.0</value><property>velocities/r-rad_sec</property></product>
          </sum></min></max>
        </function>
      </set>
      <set name="fcs/right-brake-cmd-norm">
        <function>
          <max><value>0</value><min><value>1</value><sum><property>motioncue/brake</property>
            <product><value>5.0</value><property>guidance/angle-to-heading-rad</property></product>
            <product><value>-2.0</value><property>velocities/r-rad_sec</property></product>
          </sum></min></max>
        </function>
      </set>
    </event>
    <event name="brakes, wings level">
      <condition> gear/wow ge 1 </condition>
      <delay>2.0</delay>
      <set name="motioncue/brake" value="0.5" action="FG_RAMP" tc="1.0"/>
      <set name="motioncue/bank-target-rad" value="0.0" action="FG_RAMP" tc="1.0"/>
    </event>
  </run>
</runscript>
