<?xml version="1.0"?>
<!-- motioncue overlay: c172x in the initial climb after takeoff, 150 ft above the runway of reset00,
     65 KTAS climbing at 5 deg, flaps 10 deg, engine running
     (aircraft/scripts/c172_engine_failure.xml trims it at the start). -->
<initialize name="climb_init">
  <longitude unit="DEG"> -95.163839 </longitude>
  <latitude unit="DEG">   29.5880 </latitude>
  <elevation unit="FT">    0.0 </elevation>
  <altitude unit="FT">   150.0 </altitude>
  <vt unit="KTS">         65.0 </vt>
  <gamma unit="DEG">       5.0 </gamma>
  <psi unit="DEG">         0.0 </psi>
  <running>                0 </running>
</initialize>
