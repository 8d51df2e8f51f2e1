<?xml version="1.0"?>
<!-- motioncue overlay: c172x on short final 100 ft above the runway of reset00, 65 KTAS on a 3 deg
     glide path, crabbed 8 deg right into a 9 kt crosswind from the east (the runway heads north:
     the track stays on it), engine running. -->
<initialize name="crosswind_approach_init">
  <longitude unit="DEG"> -95.163839 </longitude>
  <latitude unit="DEG">   29.5880 </latitude>
  <elevation unit="FT">    0.0 </elevation>
  <altitude unit="FT">   100.0 </altitude>
  <vt unit="KTS">         65.0 </vt>
  <gamma unit="DEG">      -3.0 </gamma>
  <psi unit="DEG">         8.0 </psi>
  <running>                 0 </running>
</initialize>
