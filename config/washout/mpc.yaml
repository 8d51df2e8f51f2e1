# Model-predictive washout (cueing/washout/mpc/, docs/cueing.md): minimises the perceived-cue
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
# The aircraft's future is unknown, but where the source is JSBSim its flight model can fly ahead:
# lookahead (cueing/lookahead.py) flies a second JSBSim of the aircraft from its state at every
# solve with its controls held and the plan trusts that forecast with weight exp(-t / 2 s) at t into
# the plan, the split extrapolation with the rest. Chosen on all 23 shipped flights
# (docs/figures/sweeps/paper_lookahead.md): mean nrmse 0.948 (split) -> 0.916 (trust 1 s: 0.919), on
# the four tuned flights 0.881 -> 0.867. Without a forecast (a live simulator, a recording) every
# solve predicts as split: hold its current motion over the horizon (hold), let it decay to zero
# with decay_time_s (decay), or hold its slow part (a low-pass of the past input, lowpass_time_s)
# and let the rest decay (split). hold committed the plan to a ground-roll oscillation that
# reverses within a second; decay made it expect every sustained force to end.
# lead_s: the plan's step k is compared with the aircraft lead_s after it (the platform's latency).
predictor: {kind: lookahead, lookahead_trust_s: 2.0, lowpass_time_s: 1.5, decay_time_s: 0.3, lead_s: 0.06}
weights:
  # perceived error per channel, in units of that channel's perception threshold (squared); a false
  # rotation (what tilt produces) counts 10x on roll, 30x on pitch, a false lateral force 3x (issue 15)
  perceived: {specific_force_x: 1.0, specific_force_y: 3.0, specific_force_z: 1.0,
              rate_roll: 10.0, rate_pitch: 30.0, rate_yaw: 1.0}
  # washout to neutral: pose (per m^2, rad^2) and rate (per (m/s)^2, (rad/s)^2); 100 on the
  # translations keeps the plan off its excursion bounds
  position: {x: 100.0, y: 100.0, z: 100.0, roll: 20.0, pitch: 20.0, yaw: 20.0}
  velocity: {x: 1.0, y: 1.0, z: 1.0, roll: 1.0, pitch: 1.0, yaw: 1.0}
  acceleration: {x: 0.01, y: 0.01, z: 0.01, roll: 0.01, pitch: 0.01, yaw: 0.01}
  # change of acceleration from one step to the next (smoothness, per (m/s^2)^2, (rad/s^2)^2)
  acceleration_change: {x: 1.0, y: 1.0, z: 1.0, roll: 1.0, pitch: 1.0, yaw: 1.0}
  slack: 10000.0                 # softened leg and tilt-rate rows: cost per unit violation
limits:
  # null: the platform's own (excursion: its static reach along the axis times excursion_fraction;
  # velocity and acceleration: the leg limits through the IK Jacobian at neutral)
  # Sway, roll and yaw held at neutral on this rig (1e-4 m / rad), as the classical washout's gains 0:
  # on the c172 rollout their cues arrived 90 ms and more late and reversed (roll 1.11 to 1.27, yaw
  # 1.05 to 1.10, sway 1.03 to 1.08, each anti-correlated: docs/cueing.md); null elsewhere.
  excursion: {x: null, y: 1.0e-4, z: null, roll: 1.0e-4, pitch: null, yaw: 1.0e-4}
  velocity: {x: null, y: null, z: null, roll: null, pitch: null, yaw: null}
  acceleration: {x: null, y: null, z: null, roll: null, pitch: null, yaw: null}
  excursion_fraction: 0.9
  tilt_rate_deg_s: 1.0           # platform roll/pitch rate outside [rest, aircraft's rate] (tilt): well below the threshold
  # the platform's static hold-voltage budget (its linear model) the plan's poses may need, as QP rows
  # linearised with the legs; the rest absorbs the linearisation
  hold_voltage_fraction: 0.95
# OSQP: 200 iterations; a solve stopped at 200, or in real time at its time budget (null: a
# quarter of the 25 ms period), with its constraints met is applied (suboptimal, counted in
# `unfinished`) instead of braking (400 iterations, unfinished ones braking: p99 21.5 ms;
# docs/cueing.md, docs/performance.md)
solver: {max_iter: 200, eps_abs: 1.0e-3, eps_rel: 1.0e-3, time_budget_s: null, relinearize_s: 0.25,
         polish: true, accept_feasible: true}
fallback_bandwidth_rad_s: 1.5    # a failed or unusable solve: brake the plan to neutral at this bandwidth
