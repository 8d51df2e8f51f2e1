# Model-predictive washout for the full-size motion base (cueing/washout/mpc/, docs/cueing.md):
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
# The aircraft's future is unknown, but where the source is JSBSim its flight model can fly ahead:
# lookahead (cueing/lookahead.py) flies a second JSBSim of the aircraft from its state at every solve
# with its controls held, 2.1 s ahead, and the plan trusts that forecast with weight exp(-t / 2 s) at
# t into the plan, the split extrapolation below with the rest (the pilot does not hold the controls).
# Chosen on all 23 shipped flights, not on the four (docs/figures/sweeps/full-size_lookahead.md):
# the MPC's mean nrmse 0.943 (split) -> 0.893 there (trust 0.5 s: 0.918, 1 s: 0.900, the forecast
# alone: 0.903), on the four 0.769 -> 0.702. Without a forecast (a live simulator, a recording, the
# OMCT's sinusoids) every solve predicts as split: holding the aircraft's current motion over 2 s made
# the plan commit to ground-roll oscillations that reverse within a second (the c172 rollout: sway
# nrmse 1.6 to 2.0, reversed); letting all of it decay over 1 s made it expect a sustained force to
# end, so it parked at its surge bound (+0.2 m for the whole takeoff) instead of tilting. split: the
# motion's slow part (a 1.5 s low-pass of the past input) is held, the rest decays within 0.3 s;
# lead_s: the plan's step k is compared with the aircraft 0.06 s after it (the platform's
# command-to-motion latency, 3 to 5 FDM frames measured on the c172 approach), by the same predictor.
predictor: {kind: lookahead, lookahead_trust_s: 2.0, lowpass_time_s: 1.5, decay_time_s: 0.3, lead_s: 0.06}
weights:
  # perceived error per channel, in units of that channel's perception threshold (squared).
  # A false rotation is what the canals notice first and what this rig's tilt produces: roll 10x,
  # pitch 30x (the tilt's own rotation: 10x let it cost the 737 approach-to-stall pitch 1.14 to 1.21),
  # yaw 30x (the c172 rollout's yaw: 3x left it at 0.78, 30x 0.41); sway 3x (in coordinated flight
  # a lateral force is a false cue).
  perceived: {specific_force_x: 1.0, specific_force_y: 3.0, specific_force_z: 1.0,
              rate_roll: 10.0, rate_pitch: 30.0, rate_yaw: 30.0}
  # washout to neutral: pose (per m^2, rad^2) and rate (per (m/s)^2, (rad/s)^2); 100 on the
  # translations: 20 let the plan sit at its excursion bound with no room for the next onset
  position: {x: 100.0, y: 100.0, z: 100.0, roll: 20.0, pitch: 20.0, yaw: 20.0}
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
