# Physical description of the full-size motion base (docs/platforms.md: where each number comes
# from). The linear model the controller designs on is built from it (motioncue model
# --platform full-size) and the simulated plant is its nonlinear dynamics
# (motioncue/stewart/physics.py). SI units.
gravity_mps2: 9.80665
payload:
  # the data sheet's payload class ("/1000"): cockpit, seats, pilot and top frame
  mass_kg: 1000.0
  cg_m: [0.0, 0.0, 0.4]                 # above the platform joint plane, on the axis
  inertia_kg_m2: [600.0, 600.0, 800.0]  # about the CG: a 2.4 m x 2.4 m x 1.2 m cabin of 1000 kg, hollow
legs:
  moving_mass_kg: 15.0                  # rod, nut and the upper joint's half, per leg
actuator:
  # a 16x10 mm ball screw (10 mm lead: 0.5 m/s at 3000 rpm, the manufacturer's table),
  # driven directly; motor constants chosen so that the data sheet's velocities and
  # accelerations are what 320 V buys (docs/platforms.md)
  screw_lead_m: 0.010
  gear_ratio: 1.0
  efficiency: 0.9
  torque_constant_nm_per_a: 1.38
  back_emf_v_s_per_rad: 1.38            # SI: equal to the torque constant
  winding_resistance_ohm: 24.0          # stands in for the drive's current limit
  rotor_inertia_kg_m2: 4.0e-3           # rotor and screw, at the motor shaft
  viscous_friction_nm_s_per_rad: 1.0e-3
  voltage_limit_v: 320.0                # the DC bus of a 230 V AC servo drive
end_stops:
  stiffness_n_per_m: 2.0e+6
  damping_n_s_per_m: 2.0e+4
substeps: 2                             # RK4 steps per 1 ms control period
