# Classical washout (Reid & Nahon, UTIAS 296/307) tuned for the default platform and the
# light-aircraft scenarios. Frames: docs/conventions.md (platform frame x fwd, y left, z up).
# Parameter sources: shared/reference/motion-cueing.md ranges (unverified as a set) and the
# default platform's small workspace (docs/washout.md explains the choices).
algorithm: classical
g_mps2: 9.80665
# Translational channel: scale and limit the specific force (gravity removed), rotate it to
# the base frame, high-pass s^2/(s^2 + 2 zeta w s + w^2) * s/(s + w_b), integrate twice.
surge: {gain: 0.3, limit_mps2: 3.0, hp_omega_rad_s: 4.0, hp_zeta: 1.0, hp_break_rad_s: 0.5}
sway:  {gain: 0.3, limit_mps2: 3.0, hp_omega_rad_s: 4.0, hp_zeta: 1.0, hp_break_rad_s: 0.5}
heave: {gain: 0.3, limit_mps2: 5.0, hp_omega_rad_s: 4.0, hp_zeta: 1.0, hp_break_rad_s: 0.5}
# Tilt coordination: low-pass the scaled surge/sway specific force and tilt so that gravity
# supplies it; the tilt RATE stays below the rotation threshold.
tilt:
  enabled: true
  lp_omega_rad_s: 2.0
  lp_zeta: 1.0
  rate_limit_deg_s: 3.0
  limit_deg: 12.0
# Rotational channel: scale and limit body rates, convert to Euler rates, high-pass
# s^2/(s^2 + 2 zeta w s + w^2) (times s/(s + w_b) if hp_break_rad_s > 0), integrate.
roll:  {gain: 0.5, limit_deg_s: 30.0, hp_omega_rad_s: 1.0, hp_zeta: 1.0, hp_break_rad_s: 0.0}
pitch: {gain: 0.5, limit_deg_s: 30.0, hp_omega_rad_s: 1.0, hp_zeta: 1.0, hp_break_rad_s: 0.0}
yaw:   {gain: 0.3, limit_deg_s: 30.0, hp_omega_rad_s: 1.5, hp_zeta: 1.0, hp_break_rad_s: 0.0}
