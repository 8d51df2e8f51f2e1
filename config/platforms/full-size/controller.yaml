# Eigenstructure tracking controller of the full-size motion base (seed paper, section 2.2),
# designed on the linear model built from physics.yaml (motioncue model --platform full-size)
# and run against the nonlinear plant. Why these poles: docs/platforms.md.
model: null                         # the profile builds the model from its physical description
sample_rate_hz: 1000.0
design: discrete
eigenvector_strategy: decoupled
# The same three closed-loop poles for every leg (rad/s): see docs/platforms.md
poles_per_output_rad_s: [-20.0, -30.0, -40.0]
voltage_limit_v: 320.0
anti_windup:
  method: direction_backcalc
  tracking_time_s: 0.05
reference_shaping:
  enabled: true
  max_speed_mps: null
  max_accel_mps2: null
  # the 120 Hz targets are joined by ramps (interpolate_targets) and the shaped reference is a
  # moving average over jerk_time_s: 25 ms (12.5 ms of delay) instead of the default 50 ms keeps
  # this platform's response lag well under 50 ms; its nulls at multiples of 40 Hz include 120 Hz
  jerk_time_s: 0.025
  interpolate_targets: true
observer:
  enabled: true
  measurement_noise_m: 1.0e-5      # 1-sigma of the legs' position sensors (motor encoders through the screw)
  process_noise_accel_mps2: 0.5    # 1-sigma of unmodelled leg acceleration (the nonlinear plant's mismatch)
plant:
  sensor_noise_m: 0.0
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
