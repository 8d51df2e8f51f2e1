<?xml version="1.0"?>
<!-- motioncue overlay: 737 on short final 150 ft above a runway heading 090 (east: the heading never
     wraps through north), 145 KTAS on a 3 deg glide path, in a steady 18 kt crosswind from the south
     (from the right), crabbed 7.1 deg into it (heading 097: the track on the runway heading).
     JSBSim's winddir is the direction the air moves TOWARD (0: north, measured: wind-north-fps
     +30.4). The initial conditions apply the wind last and keep the ground velocity, so the velocity
     is given over the ground (243 ft/s east, 3 deg down) with the heading, and no beta: with beta 0
     given too, JSBSim set the heading from the ground velocity (090) and the wind then made a 7.9 deg
     sideslip (measured), which the full trim flew wing-low (7.2 deg) instead of crabbed. -->
<initialize name="crosswind_approach_init">
  <latitude unit="DEG">   47.0 </latitude>
  <longitude unit="DEG"> 122.0 </longitude>
  <elevation unit="FT">     0.0 </elevation>
  <altitude unit="FT">    150.0 </altitude>
  <winddir unit="DEG">      0.0 </winddir>
  <vwind unit="KTS">       18.0 </vwind>
  <vnorth unit="FT/SEC">     0.0 </vnorth>
  <veast unit="FT/SEC">    242.85 </veast>
  <vdown unit="FT/SEC">     12.73 </vdown>
  <phi unit="DEG">          0.0 </phi>
  <psi unit="DEG">         97.1 </psi>
  <running>                  -1 </running>
</initialize>
