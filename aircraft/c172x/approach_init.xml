<?xml version="1.0"?>
<!-- motioncue overlay: c172x on short final, 100 ft above the runway of reset00,
     65 KTAS on a 3 deg glide path, engine running. -->
<initialize name="approach_init">
  <longitude unit="DEG"> -95.163839 </longitude>
  <latitude unit="DEG">   29.5880 </latitude>
  <elevation unit="FT">    0.0 </elevation>
  <altitude unit="FT">   100.0 </altitude>
  <vt unit="KTS">         65.0 </vt>
  <gamma unit="DEG">      -3.0 </gamma>
  <psi unit="DEG">         0.0 </psi>
  <running>                 0 </running>
</initialize>
