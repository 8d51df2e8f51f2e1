"""Rounding tolerances of the reference shaper's limits, shared by its kernel and its numpy specification."""

#: relative tolerance of the acceleration caps (rounding of equal limits) and of the safe set
TOL = 1e-12
TOL_M = 1e-12      # m, stroke box
TOL_V = 1e-9       # V, hold voltage
