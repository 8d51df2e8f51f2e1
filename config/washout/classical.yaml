# Classical washout (Reid & Nahon, UTIAS 296/307) tuned for the default platform (the paper's
# rig) and the light-aircraft scenarios. Frames: docs/conventions.md (platform frame x fwd, y left, z up).
# Parameter sources: shared/reference/motion-cueing.md ranges (unverified as a set) and the
# default platform's small workspace and acceleration authority (docs/washout.md explains the
# choices; docs/cueing.md measures them). On this rig a cue whose onset is faster than the
# shaper's acceleration budget arrives late and reversed (docs/omct.md), so only what it can
# deliver in phase is commanded: a small, slow surge tilt, heave, and pitch with a low
# high-pass (the rig's pitch reach is large); sway, roll and yaw are off (gain 0: on every
# shipped scenario they scored worse than no motion).
algorithm: classical
g_mps2: 9.80665
# Translational channel: scale and limit the specific force (gravity removed), rotate it to
# the base frame, high-pass s^2/(s^2 + 2 zeta w s + w^2) * s/(s + w_b), integrate twice.
surge: {gain: 0.3, limit_mps2: 3.0, hp_omega_rad_s: 4.0, hp_zeta: 1.0, hp_break_rad_s: 0.5}
sway:  {gain: 0.0, limit_mps2: 3.0, hp_omega_rad_s: 4.0, hp_zeta: 1.0, hp_break_rad_s: 0.5}
heave: {gain: 0.3, limit_mps2: 5.0, hp_omega_rad_s: 4.0, hp_zeta: 1.0, hp_break_rad_s: 0.5}
# Tilt coordination: low-pass the scaled surge/sway specific force and tilt so that gravity
# supplies it; the tilt RATE stays well below the rotation threshold and the angle small (a
# larger tilt is a false pitch cue the canals perceive, and costs heave: g (1 - cos tilt)).
tilt:
  enabled: true
  lp_omega_rad_s: 1.0
  lp_zeta: 1.0
  rate_limit_deg_s: 1.0
  limit_deg: 2.5
# Rotational channel: scale and limit body rates, convert to Euler rates, high-pass
# s^2/(s^2 + 2 zeta w s + w^2) (times s/(s + w_b) if hp_break_rad_s > 0), integrate.
roll:  {gain: 0.0, limit_deg_s: 30.0, hp_omega_rad_s: 1.0, hp_zeta: 1.0, hp_break_rad_s: 0.0}
pitch: {gain: 0.5, limit_deg_s: 30.0, hp_omega_rad_s: 0.3, hp_zeta: 1.0, hp_break_rad_s: 0.0}
yaw:   {gain: 0.0, limit_deg_s: 30.0, hp_omega_rad_s: 1.5, hp_zeta: 1.0, hp_break_rad_s: 0.0}
