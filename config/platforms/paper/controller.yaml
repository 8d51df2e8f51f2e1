# Eigenstructure tracking controller (seed paper, section 2.2) and its run-time companions.
model: platform_model.yaml          # relative to this file's folder, or absolute
sample_rate_hz: 1000.0
# discrete: design on the ZOH-discretised augmented plant with z = exp(lambda T)
# continuous: design in continuous time and reuse K at the sample rate
design: discrete
eigenvector_strategy: decoupled     # decoupled | desired | robust
# The same three closed-loop poles for every tracked leg (rad/s): decoupled and unique (it has
# a closed form); why -4, -6, -8 (voltage budget, noise, robustness): docs/controller.md.
poles_per_output_rad_s: [-4.0, -6.0, -8.0]
voltage_limit_v: 12.0
anti_windup:
  # none | clamp | backcalc | direction_backcalc (direction-preserving desaturation
  # u * min(1, Vmax / max|u_i|) plus back-calculation of the integrators)
  method: direction_backcalc
  tracking_time_s: 0.05
reference_shaping:
  enabled: true
  # leg speed / acceleration limits of the shaped references; null takes the platform's
  # limits (config/platform.yaml)
  max_speed_mps: null
  max_accel_mps2: null
  # moving-average length of the jerk filter (s): acceleration ramps take this long, the
  # acceleration voltage changes by at most 2 x budget / (jerk_time_s x rate) per period, and a
  # 50 ms window has exact nulls at every multiple of 20 Hz (the FDM's 120 Hz among them)
  jerk_time_s: 0.05
  # join targets that arrive every few periods (the FDM rate) by ramps instead of steps
  interpolate_targets: true
  max_target_interval_s: 0.03     # longer gaps between target samples are pauses, not the sample rate
  # references: the references never leave the hold-voltage set (50 % of the limit), also while
  # chasing moving targets; targets: only the targets are kept in it, which follows targets that
  # slide along its edge more closely (docs/controller.md: the cost of each)
  hold_guard: references
observer:
  enabled: true
  measurement_noise_m: 1.0e-4      # 1-sigma of the leg-length sensors
  process_noise_accel_mps2: 0.01   # 1-sigma of unmodelled leg acceleration
plant:
  sensor_noise_m: 0.0              # 1-sigma noise added to measured leg lengths
  seed: 0
# The controller stage's safety policy (control/safety.py, docs/service.md): watchdogs, fades, park.
safety:
  stale_timeout_s: 0.1             # cue targets older than this are stale: fade to neutral
  fade_time_s: 2.0                 # fade to neutral over this time
  reengage_time_s: 1.0             # fresh targets again: blend back in over this time
  settle_tolerance_m: 0.0005       # "arrived" at neutral / parked: every leg within this ...
  settle_speed_mps: 0.002          # ... and slower than this
  measurement_timeout_s: 0.25      # no leg measurement for this long: 0 V (mode ESTOP, flag 2)
  measurement_tolerance_m: 0.005   # a measured length further outside the stroke (or NaN) is a sensor fault: ignored
  park_timeout_s: 30.0             # after a stop request: end when parked, or after this long
  upstream: [fdm, washout, kinematics]   # stages whose liveliness makes cue targets count
# The 1 kHz loop's thread in the controller node (and in 'motioncue bench'): SCHED_FIFO when
# the process may (root, CAP_SYS_NICE or systemd CPUSchedulingPolicy=fifo), else the normal
# policy with a log line; wake spin_us before each deadline and spin to it; freeze the GC.
realtime:
  scheduler: fifo                  # fifo | other
  priority: 50                     # 1-99
  cpu: null                        # pin the loop's thread to this CPU (null: not pinned, or with
                                   # idle_poll the highest-numbered CPU)
  # Keep the loop's CPU from halting between periods with a lowest-priority (SCHED_IDLE) busy
  # loop on it (motioncue/idlepoll.py). On a VM a halted vCPU is resumed late, milliseconds at
  # times, and the loop misses periods; with the poller the loop alone almost never does. That CPU
  # then shows 100 % busy. Off by default: on the 2-vCPU VM of docs/performance.md, with the
  # whole service on two vCPUs, it lengthened the chain's latency tail (p99 6 -> 12-66 ms).
  # Turn it on where the loop has a CPU to itself.
  idle_poll: false
  # Spin this long before each deadline (after sleeping). 50 us keeps the period lateness p99
  # under ~0.1 ms; 200 us brought it to ~0.02 ms but spent a fifth of a core spinning, which
  # on two vCPUs lengthened the chain's latency (p99 6-9.5 -> 3.8 ms with 50 us).
  spin_us: 50.0
  freeze_gc: true
