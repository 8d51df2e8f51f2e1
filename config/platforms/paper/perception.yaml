# Vestibular models used to score the cues (shared/reference/motion-cueing.md).
# Otolith (per axis): K (tau_a s + 1) / ((tau_L s + 1)(tau_S s + 1))
otolith: {K: 0.4, tau_a_s: 13.2, tau_L_s: 5.33, tau_S_s: 0.66}
# Semicircular canals: tau_a tau_L s^2 / ((tau_a s + 1)(tau_L s + 1)(tau_S s + 1))
canal:
  tau_a_s: 30.0
  tau_S_s: 0.1
  tau_L_s: {roll: 6.1, pitch: 5.3, yaw: 10.2}
# Perception thresholds (unverified figures from the literature, see the reference note)
threshold_specific_force_mps2: {x: 0.17, y: 0.17, z: 0.28}
threshold_rate_deg_s: {roll: 3.0, pitch: 3.6, yaw: 2.6}
# Pilot's head in the platform frame M (m): lever arm for the simulator's specific force
head_position_m: [0.0, 0.0, 0.8]
