"""The offline optimum of a known flight: the MPC washout given the aircraft's true future.

A scripted or recorded flight is known in advance (motion seats in cinemas are authored that way).
:class:`OptimalWashout` is :class:`~motioncue.cueing.washout.mpc.MPCWashout` with the same cost,
weights, perception models and platform constraints, whose prediction of the aircraft over the
horizon is replaced by the flight itself (per horizon step, the mean input over that step, exactly
as the plan's zero-order hold sees it). Solves are never time-bounded (it runs offline). Its output
still goes through the normal chain (clamp, controller, plant): what evaluate scores is achieved,
not planned.

Before its first step it needs the flight: :meth:`OptimalWashout.set_future` with a recorded flight
(``states`` with ``f_pilot_body_mps2`` and ``omega_body_rad_s`` per FDM period, starting with the
sample its first step gets). A live source has no future: ``fly`` and ``evaluate`` refuse it.

Its cost: the MPC's own (``score_weights: false``, the default and config/platforms/full-size/optimal.yaml),
or (``score_weights: true``, config/washout/optimal.yaml: the paper rig's) evaluate's terms: evaluate scores each channel's perceived error
relative to the aircraft's own perceived RMS over the flight (the nrmse), the MPC relative to the
channel's perception threshold. On a flight where a channel carries little cue (the c172 takeoff
roll's heave and pitch), a small error there costs the MPC little and the score much: with the
MPC's weights the optimum of the cost scored worse than the classical washout on the paper rig
(docs/cueing.md). Knowing the flight, the optimum weighs each channel by the score's own
denominator instead: perceived weight ``w_c * mean(m) / m_c``, ``m_c = max(rms_c / thr_c,
score_floor)^2`` with ``rms_c`` the aircraft's perceived RMS over the whole flight (the MPC's
vestibular models), so the perceived part of the cost is, up to one factor, the sum over the
channels of ``w_c nrmse_c^2``. With ``score_channel_weights: equal`` every ``w_c`` is 1: the score
weighs the channels alike, and with the MPC's (30 on pitch, 10 on roll on the paper rig) the
optimum traded surge for pitch and scored worse than the causal MPC (docs/cueing.md).

What it bounds (docs/cueing.md): what knowing the future buys with these costs and constraints.
docs/cueing.md shows how close to optimal the receding horizon is (a longer horizon and a finer
step do not score better).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from motioncue.cueing.washout.mpc import MPCConfig, MPCWashout
from motioncue.errors import ConfigError


class OptimalConfig(MPCConfig):
    """An offline-optimal washout YAML (config/washout/optimal.yaml): the MPC's keys, ``algorithm: optimal``."""

    algorithm: Literal["optimal"] = "optimal"
    #: weigh each channel's perceived error by the aircraft's perceived mean square over the whole
    #: flight (evaluate's nrmse denominator) instead of its threshold alone (module docstring)
    score_weights: bool = False
    #: smallest aircraft perceived RMS counted by score_weights, in units of the channel's threshold
    #: (caps the weight of a channel without a cue: the score counts only its false cues)
    score_floor: float = Field(0.1, gt=0)
    #: with score_weights, the channels' relative weights: ``mpc`` the MPC's ``weights.perceived``, ``equal``
    #: all alike, as evaluate's mean nrmse weighs them (module docstring)
    score_channel_weights: Literal["mpc", "equal"] = "mpc"

    def lookahead_spec(self, dt_s: float) -> None:
        """None: the optimum reads the flight itself (:meth:`OptimalWashout.set_future`), no source's forecast."""
        return None


class OptimalWashout(MPCWashout):
    """See the module docstring."""

    needs_future = True

    def __init__(self, cfg: OptimalConfig, dt_s: float, platform=None, perception=None, realtime: bool = False):
        super().__init__(cfg, dt_s, platform, perception, realtime=False)   # offline: every solve kept
        self._U: np.ndarray | None = None

    def set_future(self, motion) -> None:
        """Take the whole flight (a RecordedFlight or anything with ``states``) the steps will follow."""
        states = getattr(motion, "states", None)
        if not states:
            raise ConfigError("washout.algorithm: optimal needs the whole flight in advance (a recorded or "
                              "scripted flight); a live source has no future")
        self.reset()
        self._U = np.array([self._inputs(s.f_pilot_body_mps2, s.omega_body_rad_s).copy() for s in states])
        if self.cfg.score_weights:
            self._score_weights(self._U)
        self.reset()

    def _score_weights(self, U: np.ndarray) -> None:
        """Perceived weights relative to the flight's own perceived cue per channel (module docstring);
        the QP is set up again with them."""
        model = self.model
        x = np.zeros(model.Aac_fdm.shape[0])
        ms = np.zeros(6)
        for u in U:                                   # the aircraft through the MPC's vestibular models
            x = model.Aac_fdm @ x + model.Bac_fdm @ u
            ms += (model.Cac @ x) ** 2
        rms = np.sqrt(ms / max(len(U), 1))
        m = np.maximum(rms / self.thr, self.cfg.score_floor) ** 2
        self.score_factors = m.mean() / m
        w = np.ones(6) if self.cfg.score_channel_weights == "equal" else self.cfg.weights.perceived.array()
        self.Wy0 = np.diag(w / self.thr ** 2 * self.score_factors)
        self.Wy = self.Wy0.copy()
        self.qp.P = self.qp.cost_matrix(self.Wy)
        self.solver.setup(self.qp)

    def _predict_aircraft(self, u_ac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The aircraft's perceived signals (N, 6) and rates (N, 3) over the horizon, from its true future."""
        return self._known_ahead(self._U, 0)

    def step(self, f_pilot_body_mps2: np.ndarray, omega_body_rad_s: np.ndarray) -> np.ndarray:
        """One FDM period of the known flight (its k-th sample); returns the pose offset (a view, reused)."""
        if self._U is None:
            raise ConfigError("washout.algorithm: optimal needs the whole flight in advance: call set_future "
                              "(fly and evaluate do) before the first step")
        return super().step(f_pilot_body_mps2, omega_body_rad_s)
