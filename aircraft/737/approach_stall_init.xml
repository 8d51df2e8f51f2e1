<?xml version="1.0"?>
<!-- motioncue overlay: 737 level at 10000 ft, 220 KTAS (190 KCAS), wings level, engines running
     (aircraft/scripts/b737_approach_stall_config.xml trims it at the start). -->
<initialize name="approach_stall_init">
  <latitude unit="DEG">   47.0 </latitude>
  <longitude unit="DEG"> 122.0 </longitude>
  <altitude unit="FT">  10000.0 </altitude>
  <vt unit="KTS">         220.0 </vt>
  <gamma unit="DEG">        0.0 </gamma>
  <phi unit="DEG">          0.0 </phi>
  <psi unit="DEG">          0.0 </psi>
  <beta unit="DEG">         0.0 </beta>
  <running>                  -1 </running>
</initialize>
