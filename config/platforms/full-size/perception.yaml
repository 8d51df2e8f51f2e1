# Perception on the full-size rig: config/perception.yaml (the vestibular models and thresholds,
# shared/reference/motion-cueing.md), with only what differs here.
# Pilot's head in the platform frame M (m): lever arm for the simulator's specific force; the
# seat on the full-size base's floor is higher above M than on the laboratory rig.
head_position_m: [0.0, 0.0, 1.1]
