"""The result of a flight, whoever flew it: :class:`FlightResult` (the logs) and :class:`EffectsLog`.

The in-process chain (:mod:`motioncue.flight.inprocess`) and the zenoh runner's recording
(:mod:`motioncue.flight.zenoh_runner`) fill the same record; the metrics and writers of
:mod:`motioncue.flight.inprocess` read it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class EffectsLog:
    """What the motion effects did in a flight, per FDM period (rows of FlightResult.t).

    Attributes
    ----------
    names : tuple of str
        The effects (cueing.effects.EFFECT_NAMES).
    offset : (N, 6) array
        Their summed pose offset added to the washout's target before the clamp (m, rad).
    parts : (N, n_effects, 6) array, optional
        Each effect's share of it.
    active : (N, n_effects) bool array, optional
        Whether each effect was active (excited or ringing down).
    intensity : (N, n_effects) array, optional
        Each effect's intensity (events: the pulse).
    events : list
        (FDM step, effect, detail, intensity) of each touchdown and gear kick.
    """
    names: tuple
    offset: np.ndarray
    parts: np.ndarray | None = None
    active: np.ndarray | None = None
    intensity: np.ndarray | None = None
    events: list = field(default_factory=list)


@dataclass
class FlightResult:
    """Everything one flight logged: FDM-rate poses, legs, voltages and aircraft motion, and the 1 kHz logs."""
    scenario: Scenario
    dt_fdm: float
    T_ctrl: float
    t: np.ndarray                  # (N,) FDM sample times
    pose_cmd: np.ndarray           # (N, 6) clamped pose offsets
    pose_req: np.ndarray           # (N, 6) washout output
    leg_target: np.ndarray         # (N, 6)
    leg_meas: np.ndarray           # (N, 6) measured leg lengths (sensor)
    leg_true: np.ndarray           # (N, 6) true plant leg lengths
    u_fdm: np.ndarray              # (N, 6) voltages applied in the last control period
    f_body: np.ndarray             # (N, 3)
    w_body: np.ndarray             # (N, 3)
    on_ground: np.ndarray          # (N,)
    clamp_limits: list[str]
    r_ctrl: np.ndarray             # (M, 6) shaped leg references at the control rate (lengths)
    leg_true_ctrl: np.ndarray      # (M, 6) true plant leg lengths after each control period
    u_ctrl: np.ndarray             # (M, 6) voltages at the control rate
    clamp_counts: dict
    wall_time_s: float
    stage_time_s: dict = field(default_factory=dict)
    t_ctrl: np.ndarray | None = None   # sim time of each control period (None: t[0] + (j + 1) T)
    loop_time_s: float | None = None   # wall time of the stepping loop alone (no setup)
    interrupted: bool = False          # the flight ended before the scenario did (stop request, dead stage)
    stop_reason: str | None = None     # why, in words (None: it ran to the scenario's end)
    scenario_duration_s: float | None = None   # simulated seconds the flight was to last
    source_status: dict | None = None  # a live source's last counters (source/status), when it had one
    stage_time_basis: str = "wall"     # stage_time_s: "wall" time in each stage's step, or "cpu" of each process
    leg_meas_ctrl: np.ndarray | None = None   # (M, 6) measured lengths at the control rate (None: = leg_true_ctrl)
    effects: EffectsLog | None = None  # the motion effects of a run that had them (pose_req includes them)
    # (M,) bool: the command of that period was the measurement-lost 0 V (None: never)
    lost_ctrl: np.ndarray | None = None
    # (M,) bool: that period does not continue the one before (the loop restarted from the measured
    # legs after a measurement loss, or the recording misses a command); None: one run throughout
    restart_ctrl: np.ndarray | None = None
    # sim time (s) from which the response lag is judged: after a real-time run's blend onto the
    # first cue targets (None: the whole flight; in-process and lockstep start engaged)
    lag_from_s: float | None = None
