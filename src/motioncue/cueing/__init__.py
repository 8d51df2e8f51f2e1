"""Motion cueing: the flight's cues (FDM, sources), the washouts and the perception yardstick.

This package's own namespace stays light (no numpy, no JSBSim): the command line reads the
FDM's step from here without loading the flight dynamics.
"""

#: the FDM's step (s): JSBSim runs the scenarios at 120 Hz; every stage that needs the rate uses this
FDM_DT_S = 1.0 / 120.0
