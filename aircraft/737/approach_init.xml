<?xml version="1.0"?>
<!-- motioncue overlay: 737 on short final 150 ft above a runway heading 090 (east: the heading never
     wraps through north), 145 KTAS on a 3 deg glide path, engines running; the scripts set flaps 30
     and the gear and trim it. -->
<initialize name="approach_init">
  <latitude unit="DEG">   47.0 </latitude>
  <longitude unit="DEG"> 122.0 </longitude>
  <elevation unit="FT">     0.0 </elevation>
  <altitude unit="FT">    150.0 </altitude>
  <vt unit="KTS">         145.0 </vt>
  <gamma unit="DEG">       -3.0 </gamma>
  <phi unit="DEG">          0.0 </phi>
  <psi unit="DEG">         90.0 </psi>
  <beta unit="DEG">         0.0 </beta>
  <running>                  -1 </running>
</initialize>
