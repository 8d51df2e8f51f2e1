# Classical washout for a transport aircraft (b737 scenario): gentler onset, slower tilt,
# heave tuned for turbulence jolts. Frames and units: docs/conventions.md; choices: docs/washout.md.
# Retuned for the paper's rig like config/washout/classical.yaml (issue 15, docs/cueing.md): sway,
# roll and yaw off (on this rig their onsets arrive late and reversed: worse than no motion), a
# small slow tilt (2.5 deg, 1 deg/s) and pitch with a low high-pass (0.3 rad/s).
algorithm: classical
g_mps2: 9.80665
surge: {gain: 0.2, limit_mps2: 2.0, hp_omega_rad_s: 3.0, hp_zeta: 1.0, hp_break_rad_s: 0.3}
sway:  {gain: 0.0, limit_mps2: 2.0, hp_omega_rad_s: 3.0, hp_zeta: 1.0, hp_break_rad_s: 0.3}
heave: {gain: 0.15, limit_mps2: 3.0, hp_omega_rad_s: 3.0, hp_zeta: 1.0, hp_break_rad_s: 0.5}
tilt:
  enabled: true
  lp_omega_rad_s: 1.5
  lp_zeta: 1.0
  rate_limit_deg_s: 1.0
  limit_deg: 2.5
roll:  {gain: 0.0, limit_deg_s: 20.0, hp_omega_rad_s: 0.8, hp_zeta: 1.0, hp_break_rad_s: 0.0}
pitch: {gain: 0.4, limit_deg_s: 20.0, hp_omega_rad_s: 0.3, hp_zeta: 1.0, hp_break_rad_s: 0.0}
yaw:   {gain: 0.0, limit_deg_s: 20.0, hp_omega_rad_s: 1.5, hp_zeta: 1.0, hp_break_rad_s: 0.2}
