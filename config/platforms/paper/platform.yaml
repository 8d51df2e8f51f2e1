# Geometry and limits of the 6-6 Stewart platform (frames: docs/conventions.md).
# The seed paper gives no dimensions; these describe a compact laboratory platform
# consistent with its statements (actuators of 600 mm maximum length, the operating
# point at dz = 300 mm, experiments up to 30 deg of pitch). Where each number comes
# from: docs/platform.md.
base_radius_m: 0.30            # rf, eq. (1)
platform_radius_m: 0.20        # rm, eq. (2)
lambda_f_deg: 10.0             # eqs. (3)-(4): joint pairs 20 deg apart on the base
lambda_m_deg: 10.0             # ... and on the platform
neutral_pose: [0.0, 0.0, 0.30, 0.0, 0.0, 0.0]   # absolute pose of M in F (m, rad): dz = 300 mm
leg_min_length_m: 0.25         # joint-to-joint, fully retracted
leg_max_length_m: 0.60         # joint-to-joint, fully extended ("600 mm maximum")
stroke_margin_m: 0.005         # the clamp keeps legs this far inside the stroke
park_margin_m: 0.010           # parked legs sit this far above the minimum length
base_joint_max_angle_deg: 40.0      # cone half-angle about the neutral leg direction
platform_joint_max_angle_deg: 50.0  # ditto, fixed in the platform frame
joint_angle_margin_deg: 1.0
leg_diameter_m: 0.04           # legs are cylinders of this diameter (clearance check)
leg_clearance_margin_m: 0.002
# Leg speed and acceleration limits. null derives the acceleration cap from the linear
# model and the voltage limit (docs/platform.md): the heave acceleration that the
# acceleration budget buys (the cheapest direction); other directions get less.
leg_max_speed_mps: 0.05
leg_max_accel_mps2: null
# Voltage budget split (fractions of the voltage limit): holding a static pose against
# the model's negative stiffness, accelerating the legs, and (the rest) feedback headroom.
hold_voltage_fraction: 0.5
accel_voltage_fraction: 0.3
