# Model-predictive washout for the full-size motion base (cueing/washout/mpc.py, docs/cueing.md):
# config/washout/mpc.yaml with the profile's vestibular models (head 1.1 m above the platform frame)
# and weights and limits chosen for this rig (docs/cueing.md, "Full-size": what each one changed,
# measured on every shipped scenario). Frames: docs/conventions.md (platform frame x fwd, y left, z up).
algorithm: mpc
g_mps2: 9.80665
perception: perception.yaml      # next to this file: config/platforms/full-size/perception.yaml
specific_force_scale: 1.0        # aircraft specific force (gravity removed) and rates, scaled
rate_scale: 1.0
horizon_s: 2.0                   # prediction horizon (s): the first step is the solve period,
step_s: 0.1                      # the rest of this length (s)
solve_rate_hz: 40.0              # one QP every 1/40 s (every 3 FDM periods at 120 Hz)
# The aircraft's future is unknown. Holding its current motion over 2 s made the plan commit to
# ground-roll oscillations that reverse within a second (the c172 rollout: sway nrmse 1.6 to 2.0,
# reversed); letting it decay over 1 s keeps the plan to what is happening now.
predictor: {kind: decay, decay_time_s: 1.0}
weights:
  # perceived error per channel, in units of that channel's perception threshold (squared).
  # A false rotation is what the canals notice first and what this rig's tilt produces: roll and
  # pitch count 10x, yaw 3x; sway 3x (in coordinated flight a lateral force is a false cue).
  perceived: {specific_force_x: 1.0, specific_force_y: 3.0, specific_force_z: 1.0,
              rate_roll: 10.0, rate_pitch: 10.0, rate_yaw: 3.0}
  # washout to neutral: pose (per m^2, rad^2) and rate (per (m/s)^2, (rad/s)^2)
  position: {x: 20.0, y: 20.0, z: 20.0, roll: 20.0, pitch: 20.0, yaw: 20.0}
  velocity: {x: 1.0, y: 1.0, z: 1.0, roll: 1.0, pitch: 1.0, yaw: 1.0}
  acceleration: {x: 0.01, y: 0.01, z: 0.01, roll: 0.01, pitch: 0.01, yaw: 0.01}
  # change of acceleration from one step to the next (smoothness, per (m/s^2)^2, (rad/s^2)^2)
  acceleration_change: {x: 1.0, y: 1.0, z: 1.0, roll: 1.0, pitch: 1.0, yaw: 1.0}
  slack: 10000.0                 # softened leg and tilt-rate rows: cost per unit violation
limits:
  # null: the platform's own (excursion: its static reach along the axis times excursion_fraction;
  # velocity and acceleration: the leg limits through the IK Jacobian at neutral)
  excursion: {x: null, y: null, z: null, roll: null, pitch: null, yaw: null}
  velocity: {x: null, y: null, z: null, roll: null, pitch: null, yaw: null}
  acceleration: {x: null, y: null, z: null, roll: null, pitch: null, yaw: null}
  excursion_fraction: 0.9
  # platform roll/pitch rate outside the band between rest and the aircraft's own rate: 2 deg/s,
  # below the 3.0 / 3.6 deg/s roll / pitch thresholds with margin
  tilt_rate_deg_s: 2.0
solver: {max_iter: 400, eps_abs: 1.0e-3, eps_rel: 1.0e-3, time_budget_s: null, relinearize_s: 0.25}
fallback_bandwidth_rad_s: 1.5    # a failed or late solve: brake the plan to neutral at this bandwidth
