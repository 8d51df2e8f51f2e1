# Geometry and limits of a full-size electric 6-DOF motion base of the 1000 kg class (Moog
# MB-E-6DOF/12/1000), from the motion-base controller's own geometry.xml / motionbase.xml as
# quoted by the open repository simph-dev/MOCU (shared/reference/platforms.md). Frames:
# docs/conventions.md. Where every number comes from: docs/platforms.md.
base_pair_radius_m: 0.7874            # base joint pairs 0.7874 m from the centre ...
base_joint_half_spacing_m: 0.1016     # ... each joint 0.1016 m to either side
platform_pair_radius_m: 0.5715        # platform pairs, turned 60 deg from the base pairs
platform_joint_half_spacing_m: 0.1016
# joint planes 0.47752 m apart settled; neutral is 0.22 m above settled (mid-stroke)
neutral_pose: [0.0, 0.0, 0.69752, 0.0, 0.0, 0.0]
leg_min_length_m: 0.7186              # retracted, joint to joint
leg_max_length_m: 1.05896             # 0.7186 + the 0.34036 m full stroke (the end stops)
stroke_margin_m: 0.02036              # commands are limited to 0.020-0.320 m of the stroke
park_margin_m: 0.02036                # park at the lowest commanded length
# universal joints: not in the data sheet; chosen so that they do not bind inside the
# data-sheet envelope (docs/platforms.md lists the angles the envelope needs)
base_joint_max_angle_deg: 40.0
platform_joint_max_angle_deg: 40.0
joint_angle_margin_deg: 1.0
leg_diameter_m: 0.10                  # actuator body (clearance check)
leg_clearance_margin_m: 0.005
# leg speed and acceleration limits of the shaped references; null derives the acceleration
# from the linear model and the acceleration budget (docs/platform.md)
leg_max_speed_mps: 0.15
leg_max_accel_mps2: null
# voltage budget (fractions of the 320 V limit): holding poses (the payload's weight included),
# accelerating the legs; the leg speed limit's back-EMF and the feedback share the rest
hold_voltage_fraction: 0.35
accel_voltage_fraction: 0.55
