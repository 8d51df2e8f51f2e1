# Model-predictive washout (cueing/washout/mpc.py, docs/cueing.md): minimises the perceived-cue
# error (otolith and canal models of config/perception.yaml) within the platform's limits, solved
# with OSQP. Frames: docs/conventions.md (platform frame x fwd, y left, z up).
algorithm: mpc
g_mps2: 9.80665
perception: null                 # vestibular models: null = config/perception.yaml
specific_force_scale: 1.0        # aircraft specific force (gravity removed) and rates, scaled
rate_scale: 1.0
horizon_s: 2.0                   # prediction horizon (s): the first step is the solve period,
step_s: 0.1                      # the rest of this length (s)
solve_rate_hz: 40.0              # one QP every 1/40 s (every 3 FDM periods at 120 Hz)
# The aircraft's future is unknown: hold its current motion over the horizon (hold), or let it
# decay to zero with decay_time_s (decay).
# (decay: holding a ground-roll oscillation over 2 s made the plan commit to it; it reverses within a second)
predictor: {kind: decay, decay_time_s: 1.0}
weights:
  # perceived error per channel, in units of that channel's perception threshold (squared); a false
  # rotation (what tilt produces) counts 10x on roll and pitch, a false lateral force 3x (issue 15)
  perceived: {specific_force_x: 1.0, specific_force_y: 3.0, specific_force_z: 1.0,
              rate_roll: 10.0, rate_pitch: 10.0, rate_yaw: 1.0}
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
  tilt_rate_deg_s: 1.0           # platform roll/pitch rate outside [rest, aircraft's rate] (tilt): well below the threshold
  # the platform's static hold-voltage budget (its linear model) the plan's poses may need, as QP rows
  # linearised with the legs; the rest absorbs the linearisation
  hold_voltage_fraction: 0.95
solver: {max_iter: 400, eps_abs: 1.0e-3, eps_rel: 1.0e-3, time_budget_s: null, relinearize_s: 0.25}
fallback_bandwidth_rad_s: 1.5    # a failed or late solve: brake the plan to neutral at this bandwidth
