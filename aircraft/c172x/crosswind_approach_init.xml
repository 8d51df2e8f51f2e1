<?xml version="1.0"?>
<!-- motioncue overlay: c172x on short final 100 ft above the runway of reset00 (it heads north),
     65 KTAS on a 3 deg glide path, in a steady 9 kt crosswind from the east (from the right),
     crabbed 8.0 deg right into it (heading 008: the track on the runway heading), engine running.
     JSBSim's winddir is the direction the air moves TOWARD (270: west; measured
     atmosphere/wind-east-fps -15.2). The initial conditions apply the wind last and keep the ground
     velocity, so the velocity is given over the ground (108.5 ft/s north, 5.74 ft/s down: 65 KTAS on
     3 deg with the 9 kt crosswind component) with the heading asin(9 / (65 cos 3 deg)) = 7.97 deg,
     and no beta (with beta, JSBSim set the 737's heading from the ground velocity and the crab became
     a sideslip: docs/scenarios.md). A wind set in the script's t = 0 event instead is cleared by the trim (measured:
     wind-east-fps 0 at 2 s). -->
<initialize name="crosswind_approach_init">
  <longitude unit="DEG"> -95.163839 </longitude>
  <latitude unit="DEG">   29.5880 </latitude>
  <elevation unit="FT">    0.0 </elevation>
  <altitude unit="FT">   100.0 </altitude>
  <winddir unit="DEG">    270.0 </winddir>
  <vwind unit="KTS">        9.0 </vwind>
  <vnorth unit="FT/SEC">  108.50 </vnorth>
  <veast unit="FT/SEC">     0.0 </veast>
  <vdown unit="FT/SEC">     5.74 </vdown>
  <psi unit="DEG">          7.97 </psi>
  <running>                 0 </running>
</initialize>
