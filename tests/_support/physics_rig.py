"""A test rig for the physics tests: full-size geometry with the candidate physics."""

import numpy as np
from motioncue.stewart.kinematics import joints

# Moog MB-E-6DOF/12/1000 class joints (shared/reference/platforms.md): base pairs 0.7874 m out,
# joints 0.1016 m to either side; platform 0.5715 m and 0.1016 m; neutral 0.69752 m above the base plane.
RF = float(np.hypot(0.7874, 0.1016))
LF = float(np.arctan2(0.1016, 0.7874))
RM = float(np.hypot(0.5715, 0.1016))
LM = float(np.arctan2(0.1016, 0.5715))
NEUTRAL = np.array([0.0, 0.0, 0.47752 + 0.22, 0.0, 0.0, 0.0])
STROKE = (0.7186, 0.7186 + 0.34036)


def physics_dict(**over):
    d = {
        "gravity_mps2": 9.80665,
        "payload": {"mass_kg": 1000.0, "cg_m": [0.0, 0.0, 0.4], "inertia_kg_m2": [600.0, 600.0, 800.0]},
        "legs": {"moving_mass_kg": 15.0},
        "actuator": {"torque_constant_nm_per_a": 1.38, "back_emf_v_s_per_rad": 1.38, "winding_resistance_ohm": 24.0,
                     "rotor_inertia_kg_m2": 4.0e-3, "gear_ratio": 1.0, "screw_lead_m": 0.01, "efficiency": 0.9,
                     "viscous_friction_nm_s_per_rad": 1.0e-3, "voltage_limit_v": 320.0},
        "end_stops": {"stiffness_n_per_m": 2.0e6, "damping_n_s_per_m": 2.0e4},
        "substeps": 2,
    }
    for k, v in over.items():
        d[k] = v
    return d


def build(phys=None, neutral=NEUTRAL, stroke=STROKE, rf=RF, rm=RM, lf=LF, lm=LM):
    from motioncue.stewart import physics as ph

    cfg = ph.PhysicsConfig.model_validate(phys or physics_dict())
    F, M = joints(rf, rm, lf, lm)
    return ph.describe(cfg, F, M, neutral, *stroke, physics_src="test-physics", geometry_src="test-geometry")


