"""summary.json's ``effects``: what each motion effect achieved at the pilot in a flight.

Each effect's achieved motion is measured against counterfactual flights (same scenario,
washout and rig, in-process; the chain is deterministic): a reference without effects, and
one flight per effect that was active with that effect alone (its noise stream and events
are the same as in the full flight). The difference of the simulator's specific-force
deviation at the pilot's head (cabin axes, from forward kinematics of the plant's leg lengths
at the FDM rate, as summarize() computes the simulator's poses) between the single-effect flight and the
reference is that effect's achieved motion. Per effect, over the control periods of the FDM
periods where it was active (excited, or still ringing down):

- ``active_s``: how long (s);
- ``rms_accel_mps2``: RMS of the achieved motion's magnitude (m/s^2);
- ``peak_frequency_hz``: the frequency (>= 0.5 Hz) of the largest line of its power spectrum
  (Welch, 2 s windows) over those periods (the three axes' powers summed).

``effects_perception`` compares the six perceived channels' mean nrmse with all effects and
without (nrmse = RMS(perceived simulator - perceived aircraft) / RMS(perceived aircraft)).
"""

from __future__ import annotations

import numpy as np

#: the lowest frequency a peak is searched from (Hz): below it is the washout's motion
PEAK_SEARCH_FROM_HZ = 0.5


def mean_nrmse(perception: dict) -> float | None:
    """evaluate's mean NRMSE of a summary's ``perception`` (one definition: channels without a cue left out)."""
    from motioncue.flight.evaluate import channel_metrics
    from motioncue.flight.evaluate import mean_nrmse as of_channels

    return of_channels(channel_metrics(perception))


def peak_frequency(x: np.ndarray, dt_s: float, f_min_hz: float = PEAK_SEARCH_FROM_HZ,
                   segment_s: float = 2.0) -> float | None:
    """Frequency (Hz) of the largest line at or above ``f_min_hz`` of the power spectrum of (N, k) samples ``x``.

    Welch's estimate (Hann windows of ``segment_s``, half overlapping; the k columns' powers
    summed), so that one noise realisation's scatter does not move the peak.
    """
    from scipy import signal

    x = np.atleast_2d(np.asarray(x, float).T).T
    if len(x) < 4 or not np.any(x):
        return None
    nper = int(min(len(x), max(8, round(segment_s / dt_s))))
    f, Pk = signal.welch(x, fs=1.0 / dt_s, nperseg=nper, axis=0)
    P = np.sum(Pk, axis=1)
    ok = f >= f_min_hz
    if not np.any(ok) or not np.any(P[ok] > 0):
        return None
    return float(f[ok][np.argmax(P[ok])])


def simulator_df(res, pl, perception_cfg, g: float) -> np.ndarray:
    """The simulator's specific-force deviation at the pilot's head (cabin axes, m/s^2) per FDM period, (N, 3).

    Forward kinematics of the plant's leg lengths at the end of each FDM period
    (``res.leg_true``), twice differentiated at the FDM rate
    (:func:`motioncue.cueing.perception.simulator_motion`): the motion averaged over each
    period, without the ripple the 1 kHz loop adds at the FDM rate's harmonics (the targets
    change once per FDM period).
    """
    from motioncue.cueing.perception import simulator_motion

    poses, _ = pl.joints.forward_batch(res.leg_true, pl.neutral_abs + res.pose_cmd)
    df, _ = simulator_motion(poses, res.dt_fdm, np.asarray(perception_cfg.head_position_m), g)
    return df


def single_effect_configs(effects_cfg, active_names) -> dict:
    """effect name -> a copy of ``effects_cfg`` with only that effect (for the names in ``active_names``)."""
    from motioncue.cueing.effects import EFFECT_NAMES

    return {n: effects_cfg.model_copy(update={o: None for o in EFFECT_NAMES if o != n}) for n in active_names}


def counterfactual_flights(scenario, washout_factory, d, pl, effects_cfg, res, *, max_duration_s=None,
                           physical=None) -> tuple:
    """The reference flight without effects and one flight per effect active in ``res`` with that effect alone.

    Parameters
    ----------
    scenario : Scenario or str
    washout_factory : callable
        Returns a fresh washout object per call.
    d, pl : the rig (design and platform)
    effects_cfg : EffectsConfig
        The configuration ``res`` was flown with.
    res : FlightResult
        The flight with effects.
    max_duration_s : float, optional
        As for ``res``.
    physical : PhysicalPlatform, optional
        The nonlinear plant ``res`` was flown with (``plant: nonlinear`` profiles).

    Returns
    -------
    reference, singles : FlightResult, dict of effect name -> FlightResult
    """
    from motioncue.cueing.effects import EffectsGenerator
    from motioncue.flight.inprocess import fly

    dt = res.dt_fdm
    ref = fly(scenario, washout_factory(), d, pl, max_duration_s=max_duration_s, physical=physical)
    fx = res.effects
    active = [n for e, n in enumerate(fx.names) if fx.active is not None and np.any(fx.active[:, e])]
    singles = {n: fly(scenario, washout_factory(), d, pl, max_duration_s=max_duration_s, physical=physical,
                      effects=EffectsGenerator(c, dt)) for n, c in single_effect_configs(effects_cfg, active).items()}
    return ref, singles


def effects_summary(res, reference, singles: dict, pl, perception_cfg, g: float) -> dict:
    """``{effect: {active_s, rms_accel_mps2, peak_frequency_hz}}`` of a flight with effects.

    Parameters
    ----------
    res : FlightResult
        The flight with effects (``res.effects`` set).
    reference : FlightResult
        The same flight without effects.
    singles : dict
        effect name -> the flight with only that effect (:func:`counterfactual_flights`); an
        effect without one counts as never active.
    pl : Platform
    perception_cfg : PerceptionConfig
        For the pilot's head position.
    g : float
        Gravity (m/s^2).
    """
    fx = res.effects
    ref_df = simulator_df(reference, pl, perception_cfg, g)
    out = {}
    for e, name in enumerate(fx.names):
        act_fdm = fx.active[:, e] if fx.active is not None else np.zeros(len(res.t), bool)
        n_fdm = int(np.count_nonzero(act_fdm))
        one = singles.get(name)
        if n_fdm == 0 or one is None:
            out[name] = {"active_s": n_fdm * res.dt_fdm, "rms_accel_mps2": 0.0, "peak_frequency_hz": None}
            continue
        df1 = simulator_df(one, pl, perception_cfg, g)
        if len(df1) != len(ref_df):
            raise ValueError(f"the {name}-only flight has {len(df1)} FDM periods, the reference {len(ref_df)}")
        seg = np.where(act_fdm[:, None], df1 - ref_df, 0.0)
        out[name] = {"active_s": n_fdm * res.dt_fdm, "rms_accel_mps2": float(np.sqrt(np.sum(seg ** 2) / n_fdm)),
                     "peak_frequency_hz": peak_frequency(seg, res.dt_fdm)}
    return out
def add_effects_summary(summary: dict, res, reference, singles: dict, pl, d, perception_cfg, g: float) -> dict:
    """Add ``effects``, ``effects_perception`` and ``effect_events`` to summarize()'s ``summary`` of ``res``.

    Parameters
    ----------
    summary : dict
        summarize(res, ...)'s summary (updated in place and returned).
    res, reference : FlightResult
        The flight with effects and the same flight without them.
    singles : dict
        effect name -> the flight with that effect alone (:func:`counterfactual_flights`).
    pl, d : Platform, Design
    perception_cfg : PerceptionConfig
    g : float
        Gravity (m/s^2).
    """
    from motioncue.flight.inprocess import summarize

    ref_summary, _ = summarize(reference, pl, d, perception_cfg, g)
    summary["effects"] = effects_summary(res, reference, singles, pl, perception_cfg, g)
    summary["effects_perception"] = effects_perception(summary["perception"], ref_summary["perception"])
    summary["effect_events"] = [{"t_s": float(res.t[k]) if k < len(res.t) else None, "effect": e, "detail": w,
                                 "intensity": float(i)} for k, e, w, i in res.effects.events]
    return summary


def effects_perception(perception: dict, ref_perception: dict) -> dict:
    """Mean nrmse of the six perceived channels with and without effects, and the relative change."""
    a, b = mean_nrmse(perception), mean_nrmse(ref_perception)
    return {"mean_nrmse": a, "mean_nrmse_without_effects": b,
            "change_fraction": (a - b) / b if a is not None and b else None}
