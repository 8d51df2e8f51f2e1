# Motion effects (docs/effects.md): added to the washout's pose target before the workspace
# clamp, which still guarantees every limit. Used only when a run names this file
# (`motioncue fly --effects config/effects.yaml`, `up --effects ...`); without --effects no
# effect runs and the outputs are exactly those of a run without effects.
#
# Every effect: enabled, gain (0..2), frequency_hz (centre of its band, <= 30 Hz and <= a
# quarter of the FDM rate), bandwidth_hz (-3 dB width of each of its filter's three sections,
# <= 2 x frequency_hz), amplitude per axis at intensity 1 and gain 1: m/s^2 for x, y, z and
# rad/s^2 for roll, pitch, yaw; RMS for the noise effects, PEAK for the event effects
# (touchdown_bump, gear_kick). Platform axes: x fwd, y left, z up. A section left out is no
# such effect. Amplitudes are starting points, not measured aircraft data (docs/effects.md).
seed: 0                      # noise seed: the same seed and inputs give the same motion
runway:
  roughness: 0.5             # 0 smooth .. 1 maximum (FAA Part 60 checks rumble at 0.5 and 1)

runway_rumble:               # on the ground: roughness * sqrt(ground speed / reference) * gears on ground / 3
  enabled: true
  gain: 1.0
  frequency_hz: 6.0
  bandwidth_hz: 4.0
  amplitude: {z: 0.6, roll: 0.5, pitch: 0.3}
  reference_speed_mps: 40.0

touchdown_bump:              # per gear at contact: compression velocity / reference_sink_rate_mps
  enabled: true
  gain: 1.0
  frequency_hz: 4.0
  bandwidth_hz: 4.0
  amplitude: {z: 3.0, roll: 2.0, pitch: 2.0}
  reference_sink_rate_mps: 3.0     # about 600 ft/min at the gear: a hard landing
  min_airborne_s: 0.5              # a gear must have been off the ground this long (wheel chatter is rumble)

stall_buffet:                # (alpha - (alpha_stall - onset_margin)) / onset_margin, above min_airspeed
  enabled: true
  gain: 1.0
  frequency_hz: 8.0
  bandwidth_hz: 3.0
  amplitude: {z: 0.8, pitch: 0.5}     # symmetric: roll would be a false cue in wings-level flight
  alpha_stall_deg: null            # null: the aircraft's own (JSBSim aero/alpha-max-rad: c172x 16.0 deg)
  alpha_stall_default_deg: 13.2    # aircraft that define none (737: its CL(alpha) table peaks at 0.23 rad)
  onset_margin_deg: 4.0
  min_airspeed_mps: 15.0

flap_buffet:                 # flap position * qbar / reference_qbar_pa
  enabled: true
  gain: 1.0
  frequency_hz: 12.0
  bandwidth_hz: 4.0
  amplitude: {z: 0.15}
  reference_qbar_pa: 4000.0        # ~ 737 flap-limit speed (175 kt: 0.5 * 1.225 * 90^2 Pa)

spoiler_buffet:              # (ground spoiler + speedbrake position) * qbar / reference_qbar_pa
  enabled: true
  gain: 1.0
  frequency_hz: 10.0
  bandwidth_hz: 4.0
  amplitude: {z: 0.4, pitch: 0.2}
  reference_qbar_pa: 4000.0

gear_kick:                   # pulses: unlock (unlock_fraction) and the down- or up-lock (1)
  enabled: true
  gain: 1.0
  frequency_hz: 5.0
  bandwidth_hz: 5.0
  amplitude: {z: 0.6, pitch: 0.5}
  unlock_fraction: 0.5

engine_vibration:            # max(rpm / reference_rpm, n2 / reference_n2_pct); off by default
  enabled: false
  gain: 1.0
  frequency_hz: 15.0               # the shipped chain passes nothing at 20 Hz (the shaper's 50 ms average)
  bandwidth_hz: 4.0
  amplitude: {z: 0.05}
  reference_rpm: 2700.0
  reference_n2_pct: 100.0
