# Classical washout for a transport aircraft (b737 scenario): gentler onset, slower tilt,
# stronger yaw washout (sustained turns must not drift the platform), heave tuned for
# turbulence jolts. Frames and units: docs/conventions.md; choices: docs/washout.md.
algorithm: classical
g_mps2: 9.80665
surge: {gain: 0.2, limit_mps2: 2.0, hp_omega_rad_s: 3.0, hp_zeta: 1.0, hp_break_rad_s: 0.3}
sway:  {gain: 0.15, limit_mps2: 2.0, hp_omega_rad_s: 3.0, hp_zeta: 1.0, hp_break_rad_s: 0.3}
heave: {gain: 0.15, limit_mps2: 3.0, hp_omega_rad_s: 3.0, hp_zeta: 1.0, hp_break_rad_s: 0.5}
tilt:
  enabled: true
  lp_omega_rad_s: 1.5
  lp_zeta: 1.0
  rate_limit_deg_s: 2.5
  limit_deg: 10.0
roll:  {gain: 0.4, limit_deg_s: 20.0, hp_omega_rad_s: 0.8, hp_zeta: 1.0, hp_break_rad_s: 0.0}
pitch: {gain: 0.4, limit_deg_s: 20.0, hp_omega_rad_s: 0.8, hp_zeta: 1.0, hp_break_rad_s: 0.0}
yaw:   {gain: 0.25, limit_deg_s: 20.0, hp_omega_rad_s: 1.5, hp_zeta: 1.0, hp_break_rad_s: 0.2}
