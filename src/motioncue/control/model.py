"""The platform's linear state-space model (eqs. 8-9 of the seed paper).

The file holds A, B, C, D exactly as printed, in the units it declares; the
:class:`LinearModel` returned by :func:`load_model` is in SI (metres, volts,
seconds). For a model whose lengths are in mm, states scale by 1e-3, so A and C
are unchanged, B (length/s^2 per volt) is divided by 1000 and a gain K in V/mm
becomes 1000 K in V/m (see docs/model-units.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field

from motioncue.config import Strict, config_dir, load
from motioncue.errors import ConfigError
from motioncue.stewart.geometry import LegCapability

LENGTH_TO_M = {"mm": 1e-3, "m": 1.0}

#: the state layout of a platform model: x = [q1', q1, q2', q2, ...], rates at even indices,
#: generalised coordinates (the legs' coordinates, lengths up to E) at odd indices
RATE_STATES = slice(0, None, 2)
COORD_STATES = slice(1, None, 2)


class Units(Strict):
    """The ``units:`` of a linear-model file.

    Parameters
    ----------
    length : str
        mm or m: the unit of the leg coordinates q (and of v per second).
    input : str
        V: the inputs are motor voltages.
    time : str
        s.
    """
    length: Literal["mm", "m"]
    input: Literal["V"] = "V"
    time: Literal["s"] = "s"


class ModelFile(Strict):
    """``config/platform_model.yaml``: the platform's linear model x' = A x + B u, y = C x + D u.

    Parameters
    ----------
    state_order : list of str or None
        Names of the states, e.g. [v1, q1, v2, q2, ...] (documentation).
    A : list of lists
        State matrix, in the file's units.
    B : list of lists
        Input matrix (per volt).
    C : list of lists
        Output matrix.
    D : list of lists or None
        Feedthrough (null: zero).
    tracked_outputs : list of int
        Rows of C that are tracked (the leg lengths).
    measured_outputs : list of int
        Rows of C that are measured (the observer's outputs).
    operating_point_voltage_v : list of float or None
        The input at the operating point (V): x' = A x + B (u - u0). Null for the paper's model
        (its operating point needs no voltage); a physics-built model holds the payload's weight
        with it.
    """
    units: Units
    state_order: list[str] | None = None
    A: list[list[float]]
    B: list[list[float]]
    C: list[list[float]]
    D: list[list[float]] | None = None
    tracked_outputs: list[int] = Field(default_factory=lambda: [0, 1, 2, 3, 4, 5])
    measured_outputs: list[int] = Field(default_factory=lambda: [0, 1, 2, 3, 4, 5])
    # the input at the operating point (V): x' = A x + B (u - u0). Absent for the paper's model
    # (its operating point needs no voltage); a physics-built model holds the payload's weight with it
    operating_point_voltage_v: list[float] | None = None


@dataclass(frozen=True)
class LinearModel:
    """Continuous-time linear model in SI units.

    Attributes
    ----------
    A : (n, n) state matrix, 1/s or 1/s^2 entries.
    B : (n, m) input matrix, m/s^2 per volt in the acceleration rows.
    C : (p, n) output matrix (dimensionless: metres of output per metre of state).
    D : (p, m) feedthrough (zero for the paper's platform).
    tracked : indices of C rows that are tracked (E = C[tracked]).
    measured : indices of C rows that are measured (observer output matrix).
    length_scale_to_m : factor applied to file lengths (1e-3 for mm).
    state_order : names of the states.
    source : where the model came from.
    u0_v : (m,) input at the operating point (V), or None for zero: x' = A x + B (u - u0).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    tracked: tuple[int, ...]
    measured: tuple[int, ...]
    length_scale_to_m: float
    state_order: tuple[str, ...]
    source: str
    u0_v: np.ndarray | None = None

    @property
    def n(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    @property
    def m(self) -> int:
        """Number of inputs (motor voltages)."""
        return self.B.shape[1]

    @property
    def E(self) -> np.ndarray:
        """Tracked-output matrix w = E x (eq. 9)."""
        return self.C[list(self.tracked)]

    @property
    def H(self) -> np.ndarray:
        """Measured-output matrix used by the observer."""
        return self.C[list(self.measured)]

    # --------------------------------------------------------------- state layout
    @property
    def P(self) -> np.ndarray:
        """Tracked outputs (leg lengths, m) per generalised coordinate: ``E[:, COORD_STATES]``."""
        return self.E[:, COORD_STATES]

    @property
    def B_accel(self) -> np.ndarray:
        """Acceleration rows of B (coordinate acceleration per volt): ``B[RATE_STATES]``."""
        return self.B[RATE_STATES]

    @property
    def A_stiffness(self) -> np.ndarray:
        """Acceleration per coordinate (1/s^2): ``A[RATE_STATES, COORD_STATES]``."""
        return self.A[RATE_STATES, COORD_STATES]

    @property
    def A_damping(self) -> np.ndarray:
        """Acceleration per coordinate rate (1/s): ``A[RATE_STATES, RATE_STATES]``."""
        return self.A[RATE_STATES, RATE_STATES]

    def gain_to_file_units(self, K_si: np.ndarray) -> np.ndarray:
        """Convert a gain u = K x from V per SI state unit to V per file unit."""
        return K_si * self.length_scale_to_m


def _matrix(name: str, rows: list[list[float]], shape: tuple[int | None, int | None], src: str) -> np.ndarray:
    lens = {len(r) for r in rows}
    if not rows or len(lens) != 1:
        raise ConfigError(f"model.{name}: rows must be non-empty and all the same length, got row lengths {sorted(lens)} ({src})")
    M = np.asarray(rows, dtype=float)
    exp_r, exp_c = shape
    if (exp_r is not None and M.shape[0] != exp_r) or (exp_c is not None and M.shape[1] != exp_c):
        want = f"({exp_r if exp_r is not None else 'any'}, {exp_c if exp_c is not None else 'any'})"
        raise ConfigError(f"model.{name}: wrong shape {M.shape}, expected {want} ({src})")
    if not np.all(np.isfinite(M)):
        bad = np.argwhere(~np.isfinite(M))[0]
        raise ConfigError(f"model.{name}: non-finite entry at row {bad[0]}, column {bad[1]} ({src})")
    return M


def model_from_file_data(data: ModelFile, src: str) -> LinearModel:
    """The SI :class:`LinearModel` of validated file data (``src`` names the file in errors)."""
    A = _matrix("A", data.A, (None, None), src)
    n = A.shape[0]
    if A.shape != (n, n):
        raise ConfigError(f"model.A: wrong shape {A.shape}, expected a square matrix ({src})")
    B = _matrix("B", data.B, (n, None), src)
    m = B.shape[1]
    C = _matrix("C", data.C, (None, n), src)
    p = C.shape[0]
    D = _matrix("D", data.D, (p, m), src) if data.D is not None else np.zeros((p, m))
    if np.any(D != 0):
        raise ConfigError(f"model.D: must be zero (the tracking design assumes no feedthrough) ({src})")
    for key, idx in (("tracked_outputs", data.tracked_outputs), ("measured_outputs", data.measured_outputs)):
        if not idx or len(set(idx)) != len(idx) or any(i < 0 or i >= p for i in idx):
            raise ConfigError(f"model.{key}: must be distinct row indices of C in [0, {p - 1}], got {idx} ({src})")
    s = LENGTH_TO_M[data.units.length]
    order = tuple(data.state_order) if data.state_order else tuple(f"x{i + 1}" for i in range(n))
    if len(order) != n:
        raise ConfigError(f"model.state_order: has {len(order)} names, expected {n} ({src})")
    u0 = None
    if data.operating_point_voltage_v is not None:
        u0 = np.asarray(data.operating_point_voltage_v, float)
        if u0.shape != (m,) or not np.all(np.isfinite(u0)):
            raise ConfigError(f"model.operating_point_voltage_v: must be {m} finite voltages, got "
                              f"{data.operating_point_voltage_v} ({src})")
        if not np.any(u0):
            u0 = None
    return LinearModel(A=A, B=B * s, C=C, D=D, tracked=tuple(data.tracked_outputs),
                       measured=tuple(data.measured_outputs), length_scale_to_m=s,
                       state_order=order, source=src, u0_v=u0)


def default_model_path() -> Path:
    """The shipped config/platform_model.yaml."""
    return config_dir() / "platform_model.yaml"


def load_model(path: str | Path | None = None) -> LinearModel:
    """Load and validate a model file; returns the model in SI units."""
    p = Path(path) if path is not None else default_model_path()
    data = load(ModelFile, p, prefix="model")
    return model_from_file_data(data, str(p))


def leg_capability(model: LinearModel, voltage_limit_v: float) -> LegCapability:
    """(hold gain G, box acceleration, acceleration-voltage map (P B6)^-1) from the linear model, in SI.

    In leg coordinates l = P q the model reads l'' = P M P^-1 l + P B6 u. Holding a
    deviation l at rest takes u = G l with G = -(P B6)^-1 P M P^-1. Any leg
    acceleration vector with |a_i| <= a_box can be produced with |u_i| <= Vmax when
    a_box = Vmax / ||(P B6)^-1||_inf. A model with velocity terms (back-EMF) costs
    -(P B6)^-1 P D P^-1 l' at steady leg rates l' (``speed_voltage_map``); a model with an
    operating-point input u0 spends max|u0| before anything moves (``operating_voltage_v``).
    """
    if model.n != 12 or model.m != 6 or model.E.shape[0] != 6:
        raise ConfigError("leg capability needs a 12-state, 6-input model tracking six legs")
    P, B6, M = model.P, model.B_accel, model.A_stiffness
    PB = P @ B6
    iPB = np.linalg.inv(PB)
    G = -iPB @ (P @ M @ np.linalg.inv(P))
    a_box = voltage_limit_v / np.abs(iPB).sum(axis=1).max()
    D = model.A_damping
    S = -iPB @ (P @ D @ np.linalg.inv(P)) if np.any(D) else None
    u0 = float(np.abs(model.u0_v).max()) if model.u0_v is not None else 0.0
    return LegCapability(hold_gain=G, box_accel_mps2=float(a_box), accel_voltage_map=iPB,
                         voltage_limit_v=float(voltage_limit_v), operating_voltage_v=u0, speed_voltage_map=S)
