<?xml version="1.0"?>
<runscript name="Boeing 737: hard landing: idle at 60 ft and no flare from the 3 deg glide path (20 s)">
  <description>
    Hard landing for motion cueing: trimmed on a 3 deg glide path at 150 ft and 145 KTAS, flaps
    30 and gear down, wings held level; the pilot does not flare: thrust to idle at 60 ft, the
    speed and lift decay and the 737 meets the runway sinking at about 3.8 m/s (past the 3 m/s
    of a hard-landing inspection): the main gear's vertical jolt of about 3 g, the nose gear's
    slap, then spoilers and braking.
  </description>
  <use aircraft="737" initialize="approach_init"/>
  <run start="0" end="20" dt="0.00833333333333333333">
    <event name="landing configuration and trim">
      <condition> simulation/sim-time-sec ge 0.0 </condition>
      <set name="fcs/flap-cmd-norm" value="0.75"/>
      <set name="gear/gear-cmd-norm" value="1"/>
      <set name="simulation/do_simple_trim" value="1"/>
    </event>
    <event name="wing leveler" continuous="true">
      <condition> simulation/sim-time-sec ge 0.1 </condition>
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
    <event name="idle at 60 ft, no flare">
      <condition> position/h-agl-ft le 60.0 </condition>
      <set name="fcs/throttle-cmd-norm[0]" value="0.0" action="FG_RAMP" tc="1.0"/>
      <set name="fcs/throttle-cmd-norm[1]" value="0.0" action="FG_RAMP" tc="1.0"/>
    </event>
    <event name="after touchdown: spoilers, brakes">
      <condition> gear/unit[1]/WOW ge 1 </condition>
      <delay>1.0</delay>
      <set name="fcs/spoiler-cmd-norm" value="1.0"/>
      <set name="fcs/left-brake-cmd-norm" value="0.6" action="FG_RAMP" tc="1.0"/>
      <set name="fcs/right-brake-cmd-norm" value="0.6" action="FG_RAMP" tc="1.0"/>
    </event>
  </run>
</runscript>
