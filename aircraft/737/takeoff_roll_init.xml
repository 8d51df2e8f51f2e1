<?xml version="1.0"?>
<!-- motioncue overlay: 737 in its takeoff roll at 100 KTAS on a runway heading 090 (east: the heading
     never wraps through north, so the script's heading holds work on attitude/psi-rad directly), at
     JSBSim's reset00 position; the scripts start the engines. -->
<initialize name="takeoff_roll_init">
  <ubody unit="FT/SEC">  168.8  </ubody>
  <vbody unit="FT/SEC">    0.0  </vbody>
  <wbody unit="FT/SEC">    0.0  </wbody>
  <latitude unit="DEG">   47.0  </latitude>
  <longitude unit="DEG"> 122.0  </longitude>
  <phi unit="DEG">         0.0  </phi>
  <theta unit="DEG">       0.0  </theta>
  <psi unit="DEG">        90.0  </psi>
  <altitude unit="IN">    49.0  </altitude>
</initialize>
