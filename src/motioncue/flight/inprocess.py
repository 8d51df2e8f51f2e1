"""The in-process flight: FDM -> washout -> IK + clamp -> 1 kHz controller/observer -> plant.

:func:`fly` runs every stage's transport-free core in one process as fast as possible
(the ``--fast`` path, also the oracle the zenoh lockstep run must reproduce) and returns
a :class:`FlightResult` with the logs; :func:`write_outputs` writes log.csv,
summary.json and the plots into an output folder atomically.
"""

from __future__ import annotations

import csv
import io
import math
import sys
import time
from pathlib import Path

import numpy as np

from motioncue.control.controller import Design
from motioncue.cueing.fdm import FlightDynamics, Scenario
from motioncue.cueing.lookahead import for_washout
from motioncue.stewart.geometry import Platform
from motioncue.cueing.perception import PerceptionConfig, cue_quality
from motioncue.flight.chain import CHUNK, CueChain
from motioncue.io import json_clean
from motioncue.flight.result import EffectsLog, FlightResult  # noqa: F401 - the result types' old home

# the chain's compiled kernels (numba) load where a chain is built: a flight over zenoh only
# summarises here, and starts no compiler before it flies

#: log.csv's columns (a run with effects appends EFFECT_COLUMNS)
LOG_COLUMNS = (
    ["t_s", "pose_x_m", "pose_y_m", "pose_z_m", "pose_roll_rad", "pose_pitch_rad", "pose_yaw_rad"]
    + [f"leg{i}_target_m" for i in range(1, 7)]
    + [f"leg{i}_m" for i in range(1, 7)]
    + [f"u{i}_v" for i in range(1, 7)]
    + ["req_x_m", "req_y_m", "req_z_m", "req_roll_rad", "req_pitch_rad", "req_yaw_rad"]
    + ["f_x_mps2", "f_y_mps2", "f_z_mps2", "p_rad_s", "q_rad_s", "r_rad_s", "on_ground", "clamp_limits"]
)
#: the smallest chunk when the chain runs beside the source (_chunk_size: the first, and the last ones)
FIRST_CHUNK = 32
#: the interpreter's thread switch interval while the chain runs beside the source (s; Python's default 5 ms)
SWITCH_INTERVAL_S = 5e-4
#: the motion effects' contribution to the clamp's request (m, rad; platform frame), when a run has effects
EFFECT_COLUMNS = ["effect_x_m", "effect_y_m", "effect_z_m", "effect_roll_rad", "effect_pitch_rad", "effect_yaw_rad"]


def fly(scenario: Scenario | str | None, washout, d: Design, pl: Platform, *, progress: bool = False,
        max_duration_s: float | None = None, step_times: dict | None = None, fused: bool = True,
        stop=None, effects=None, physical=None) -> FlightResult:
    """Fly ``scenario`` through the cueing chain (:class:`motioncue.flight.chain.CueChain`) in one
    process, as fast as possible.

    JSBSim is stepped for a chunk of :data:`CHUNK` FDM periods (the aircraft does not depend on
    the platform), then the chunk goes through the chain: washout, effects, clamp, the
    controller's safety policy and the 1 kHz loop on its simulated plant, compiled into one
    call where the chain allows it (:meth:`CueChain.run`). ``fused=False``, or ``step_times``
    (a dict that receives per-period times of each stage), runs every period through each
    part's ``step``: the same numbers (tests/flight/test_inprocess.py).

    ``effects`` (a :class:`motioncue.cueing.effects.EffectsGenerator`, or any object with
    ``reset()`` and ``step(effect_inputs) -> (6,) offset``, optionally ``run(rows)``) adds the
    motion effects to the washout's target before the clamp; the FDM then also reads its
    effect inputs.

    ``scenario`` may also be a ready motion source with FlightDynamics' interface
    (``reset``, ``step``, ``close``, ``dt_s``, ``end_time_s``, ``scenario``), e.g. the
    synthetic sinusoids of :mod:`motioncue.flight.omct` and
    :mod:`motioncue.flight.effect_response`.
    ``stop`` (a callable returning True to stop, e.g. a SIGINT flag) is polled before every
    chunk (per-stage runs: every FDM period): the flight then ends there and the result,
    ``interrupted`` True, holds what was flown.
    """
    needs = effects is not None and getattr(effects, "needs_inputs", True)
    fdm = scenario if hasattr(scenario, "step") and hasattr(scenario, "reset") else FlightDynamics(
        scenario, effect_inputs=needs, lookahead=for_washout(washout))
    t0 = time.perf_counter()
    fdm.reset()
    dt = fdm.dt_s
    if abs(dt - washout.dt_s) > 1e-12:
        raise ValueError(f"washout built for dt {washout.dt_s} s but the scenario runs at {dt} s")
    duration = min(fdm.end_time_s, max_duration_s or math.inf)
    stop = stop or (lambda: False)
    n_est = int(duration / dt) + 2
    per_stage = not fused or step_times is not None
    chain = CueChain(washout, d, pl, n_est, int(duration / d.T) + 10, effects=effects, physical=physical,
                     fused=not per_stage)
    if step_times is not None:
        for key in ("fdm", "washout", "kinematics", "control_period"):
            step_times[key] = np.empty(n_est)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=round(duration, 1), unit="sim s", disable=not sys.stderr.isatty(), leave=False)
    t_loop0 = time.perf_counter()
    try:
        t_fdm, stopped = _run_source(fdm, chain, duration, 1 if per_stage else CHUNK, stop, step_times, bar)
    finally:
        if bar is not None:
            bar.close()
        fdm.close()
    chain.finish()
    if step_times is not None:
        for key in list(step_times):
            step_times[key] = step_times[key][:chain.k]
    res = chain.result(fdm.scenario, {"fdm": t_fdm, **chain.stage_times()})
    res.wall_time_s, res.loop_time_s = time.perf_counter() - t0, time.perf_counter() - t_loop0
    res.interrupted, res.scenario_duration_s = stopped, float(duration)
    if stopped:
        res.stop_reason = f"stopped at t = {res.t[-1] if len(res.t) else 0.0:.1f} s"
    return res


def _run_source(fdm, chain, duration: float, chunk: int, stop, step_times: dict | None, bar) -> tuple[float, bool]:
    """Step ``fdm`` in chunks of ``chunk`` samples through ``chain`` until the source ends,
    ``duration`` passes, the log is full or ``stop()``; returns (seconds in the FDM, stopped).

    Where the chain takes a chunk as compiled calls (:attr:`CueChain.compiled`), the chunk's
    control periods (:meth:`CueChain.control`, which releases the GIL) run in a second thread
    while this one steps the source for the next chunk and computes that chunk's cue
    (:meth:`CueChain.cue`: washout, effects, clamp; the aircraft and the cue do not depend on the
    platform): the same calls in the same order on the same rows, so the same numbers, in about
    the time of the slower of the two on two cores. Meanwhile the interpreter's thread switch
    interval is :data:`SWITCH_INTERVAL_S` (restored after):
    the chain's thread needs the GIL around each compiled call, and at Python's default 5 ms it
    waited that long behind this thread's JSBSim loop (19 % slower flights, measured).
    """
    from concurrent.futures import ThreadPoolExecutor

    t_fdm = 0.0
    cap = chain.log.n
    row = row0 = chain.k            # the next row to keep: the chain's own ``k`` moves in its thread
    t_last = 0.0
    pool = ThreadPoolExecutor(1, thread_name_prefix="motioncue-chain") if (
        step_times is None and chunk > 1 and chain.compiled) else None
    pending = None
    stopped = done = False
    switch = sys.getswitchinterval()
    if pool is not None:
        sys.setswitchinterval(min(switch, SWITCH_INTERVAL_S))
    try:
        while not done and row < cap:
            if stop():
                stopped = True
                break
            c0 = time.perf_counter()
            m = 0
            size = _chunk_size(chunk, row - row0, (duration - t_last) / fdm.dt_s) if pool is not None else chunk
            while m < min(size, cap - row):
                s = fdm.step()
                if s is None or s.t_s > duration + 1e-9:
                    done = True
                    break
                chain.keep_at(row + m, s)
                t_last = s.t_s
                m += 1
            c1 = time.perf_counter()
            t_fdm += c1 - c0
            if not m:
                break
            if pool is not None:
                chain.cue(m)                # the cue of these rows beside the control periods of the chunk before
            if pending is not None:
                pending.result()            # the chunk before through the chain first (its error raised here)
                pending = None
            if step_times is not None:
                step_times["fdm"][row] = c1 - c0
                chain.step_kept(step_times)
            elif pool is not None:
                pending = pool.submit(chain.control, m)
            else:
                chain.run(m)
            row += m
            if bar is not None:
                bar.n = round(min(row * fdm.dt_s, bar.total), 1)
                bar.refresh()
        if pending is not None:
            pending.result()
            pending = None
    finally:
        if pool is not None:
            pool.shutdown(wait=True)        # an error of this thread's: the chain's chunk still ends first
            sys.setswitchinterval(switch)
    return t_fdm, stopped


def _chunk_size(chunk: int, rows_done: int, rows_left: float) -> int:
    """Rows of the next chunk when the chain runs beside the source: at most ``chunk``, from
    :data:`FIRST_CHUNK` up (doubling with the rows done), and down to about half the rows left near
    the end (``rows_left``: the scenario's rest, inf for none), so that the stretches with only one
    thread at work (the first chunk's source steps, the last chunk's control periods) stay short."""
    size = min(chunk, max(FIRST_CHUNK, rows_done))
    if rows_left < 2 * size:
        size = max(FIRST_CHUNK, int(rows_left) // 2)
    return min(size, chunk)


def _restarts(res: FlightResult) -> int:
    """Restarts of the loop after a measurement loss: a period that follows a measurement-lost one and is not."""
    if res.lost_ctrl is None or len(res.lost_ctrl) < 2:
        return 0
    lost = np.asarray(res.lost_ctrl, bool)
    return int(np.sum(lost[:-1] & ~lost[1:]))


def _returning_from_outside(r: np.ndarray, lo: float, hi: float, restart: np.ndarray) -> np.ndarray:
    """(M,) bool: periods of a restart's return into the stroke, not commands to be outside it.

    A loop restarted after a measurement loss starts its reference at the measured legs; legs
    that sank onto an end stop at 0 V rest just beyond the stroke (the stop's compliance), and
    the reference then runs from there into the stroke. Those periods, from the restart while
    the reference is outside and no further outside than the period before, ask the legs to
    come back in; any period that moves further out, or outside after being inside, still counts.
    """
    excess = np.maximum(np.max(lo - r, axis=1), np.max(r - hi, axis=1))
    ok = np.zeros(len(r), bool)
    for k in np.flatnonzero(restart):
        j, prev = int(k), excess[k]
        while j < len(r) and excess[j] > 0.0 and excess[j] <= prev:
            ok[j] = True
            prev = excess[j]
            j += 1
    return ok


def count_limit_violations(res: FlightResult, pl: Platform, vmax_v: float) -> dict:
    """Every commanded quantity checked against the platform's TRUE limits (no margins).

    Counts, per kind, the control periods (r_ctrl, u_ctrl) or FDM samples (clamped poses, leg
    targets) outside a limit: stroke (commanded and measured), leg speed and acceleration of the
    shaped references, voltage, non-finite values, and every static limit the clamp enforces on
    its output pose (stroke, joint angle, leg clearance, hold voltage) plus its leg-speed limit on
    the leg targets, judged by the numpy reference :meth:`Platform.check`.

    Parameters
    ----------
    res : FlightResult
        The run (in-process or recorded over zenoh).
    pl : Platform
        Geometry and limits.
    vmax_v : float
        Motor voltage limit (V).
    """
    lo, hi = pl.stroke_bounds(with_margin=False)
    T = res.T_ctrl
    r = res.r_ctrl
    v = np.diff(r, axis=0) / T
    a = np.diff(v, axis=0) / T
    # a restart (the loop starting again from the measured legs after a measurement loss, or a
    # command missing from the recording) is not a move: no speed across it, no acceleration
    # from a speed across it; the same for the step into a measurement-lost period
    v_ok = np.ones(len(v), bool)
    restart = getattr(res, "restart_ctrl", None)
    if restart is not None and len(v):
        v_ok = ~np.asarray(restart, bool)[1:]
    lost = getattr(res, "lost_ctrl", None)
    if lost is not None and len(v):
        # nor into a measurement-lost period: the loop is open (0 V), its reference stands still
        v_ok = v_ok & ~np.asarray(lost, bool)[1:]
    a_ok = v_ok[1:] & v_ok[:-1]
    tol = 1e-6
    outside = np.any((r < lo) | (r > hi), axis=1)
    if restart is not None and np.any(outside):
        outside = outside & ~_returning_from_outside(r, lo, hi, np.asarray(restart, bool))
    out = {
        "stroke_commanded": int(np.sum(outside)),
        "stroke_measured": int(np.sum(np.any((res.leg_true < lo) | (res.leg_true > hi), axis=1))),
        "leg_speed": int(np.sum(np.any(np.abs(v) > pl.leg_max_speed_mps * (1 + tol), axis=1) & v_ok)),
        "leg_accel": int(np.sum(np.any(np.abs(a) > pl.leg_max_accel_mps2 * (1 + tol), axis=1) & a_ok)),
        "voltage": int(np.sum(np.any(np.abs(res.u_ctrl) > vmax_v, axis=1))),
        "nonfinite": int(np.sum(~np.isfinite(r).all(axis=1)) + np.sum(~np.isfinite(res.u_ctrl).all(axis=1))),
    }
    # every limit the clamp enforces, from the numpy reference (Platform.check), not the clamp's kernel
    P = pl.neutral_abs + res.pose_cmd
    static = pl.check(P, with_margin=False)
    for key in ("joint_angle", "leg_clearance", "stroke", "hold_voltage"):
        out[f"pose_{key}"] = int(np.sum(static[key]))
    out["pose_nonfinite"] = int(np.sum(static["nonfinite"]))
    # the clamp's leg-speed limit on the leg targets (IK of the clamped poses) between FDM samples
    if len(P) > 1:
        L = pl.joints.lengths_reference(np.where(np.isfinite(P), P, pl.neutral_abs))
        dt = np.diff(np.asarray(res.t, float))
        v = np.abs(np.diff(L, axis=0)) / np.where(dt > 0, dt, np.inf)[:, None]
        out["target_leg_speed"] = int(np.sum(np.any(v > pl.leg_max_speed_mps * (1 + tol), axis=1)))
    else:
        out["target_leg_speed"] = 0
    out["total"] = int(sum(out.values()))
    return out


def stroke_usage(L: np.ndarray, pl: Platform) -> float:
    """Largest fraction of the usable stroke the leg lengths ``L`` (m) reach, from mid-stroke."""
    lo, hi = pl.stroke_bounds(with_margin=True)
    Ln = pl.neutral_lengths_m
    up = (L - Ln) / (hi - Ln)
    down = (Ln - L) / (Ln - lo)
    return float(np.max(np.maximum(up, down))) if L.size else 0.0


def workspace_reach(pl: Platform) -> np.ndarray:
    """Largest static offset along each pose axis alone: (6, 2) [positive, negative] magnitudes."""
    from motioncue.stewart.workspace import WorkspaceClamp

    clamp = WorkspaceClamp(pl, 1.0)
    reach = np.empty((6, 2))
    for i in range(6):
        for k, sgn in enumerate((1.0, -1.0)):
            req = np.zeros(6)
            req[i] = sgn * (0.5 if i < 3 else 1.0)
            off, _, _ = clamp.clamp_static(req)
            reach[i, k] = abs(off[i])
    return reach


def workspace_utilisation(pose_cmd: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """Per axis: max over time of the offset as a fraction of the single-axis reach on its side."""
    if not len(pose_cmd):
        return np.zeros(6)
    pos = np.max(np.maximum(pose_cmd, 0.0), axis=0) / reach[:, 0]
    neg = np.max(np.maximum(-pose_cmd, 0.0), axis=0) / reach[:, 1]
    return np.maximum(pos, neg)


#: fewest FDM samples and control periods a summary needs for the perceived cues (finite differences)
MIN_SAMPLES = 4
#: the keys of summary["stage_time_s"], whatever the transport (None where a run cannot tell the parts apart)
STAGE_TIME_KEYS = ("fdm", "washout", "kinematics", "controller+plant", "chain")


def _stage_time_summary(st: dict) -> dict:
    """``stage_time_s`` under :data:`STAGE_TIME_KEYS`; ``chain`` is everything after the FDM."""
    out = {k: (float(st[k]) if k in st and st[k] is not None else None) for k in STAGE_TIME_KEYS[:-1]}
    rest = [float(v) for k, v in st.items() if k != "fdm" and v is not None]
    out["chain"] = sum(rest) if rest else None
    return out


def _forward_batch_safe(pl: Platform, lengths: np.ndarray, guess: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward kinematics of many samples; a sample whose Newton iteration fails (singular
    Jacobian: lengths no pose has, e.g. a recording without measurements) gives NaN, not an error."""
    lengths = np.atleast_2d(np.asarray(lengths, float))
    guess = np.broadcast_to(np.asarray(guess, float), lengths.shape)
    if not len(lengths):
        return np.empty((0, 6)), np.empty(0)
    try:
        with np.errstate(all="ignore"):
            return pl.joints.forward_batch(lengths, guess)
    except np.linalg.LinAlgError:
        pass
    poses = np.full(lengths.shape, np.nan)
    res = np.full(len(lengths), np.nan)
    for i in range(len(lengths)):
        try:
            with np.errstate(all="ignore"):
                p, r = pl.joints.forward_batch(lengths[i:i + 1], guess[i:i + 1])
            poses[i], res[i] = p[0], r[0]
        except np.linalg.LinAlgError:
            continue
    return poses, res


def _empty_perception(cfg: PerceptionConfig) -> dict:
    """The perception section's keys with every metric None (too short to compute)."""
    from motioncue.cueing.perception import F_AXES, W_AXES, axis_metrics

    keys = axis_metrics(np.zeros(2), np.zeros(2), 1.0)
    out = {}
    for ax in F_AXES:
        out[f"specific_force_{ax}"] = {**{k: None for k in keys}, "unit": "m/s^2",
                                       "threshold": float(getattr(cfg.threshold_specific_force_mps2, ax))}
    for ax in W_AXES:
        out[f"rate_{ax}"] = {**{k: None for k in keys}, "unit": "rad/s",
                             "threshold": float(np.deg2rad(getattr(cfg.threshold_rate_deg_s, ax)))}
    return out


def summarize(res: FlightResult, pl: Platform, d: Design, perception_cfg: PerceptionConfig, g: float) -> tuple[dict, dict]:
    """summary.json's content and the series the plots need, from a flight's result.

    The keys are the same for every transport and every length of flight. A flight too
    short for the perceived cues (fewer than :data:`MIN_SAMPLES` FDM samples or control
    periods) gets them as None and no series (``summary["notes"]`` says so, and no cue
    plots are drawn); samples whose forward kinematics fails count as NaN (``notes``).

    A flight with effects gets its ``effects`` figures from
    :func:`motioncue.flight.effect_summary.add_effects_summary`.
    """
    notes: list[str] = []
    viol = count_limit_violations(res, pl, d.config.voltage_limit_v)
    perc, series, fk_res, lag = _perceived(res, pl, perception_cfg, g, notes)
    bad_fk = int(np.sum(~np.isfinite(fk_res)))
    if bad_fk:
        notes.append(f"forward kinematics failed for {bad_fk} samples (counted as NaN)")
    reach = workspace_reach(pl)
    util = workspace_utilisation(res.pose_cmd, reach)
    duration = float(res.t[-1] - res.t[0] + res.dt_fdm) if len(res.t) else 0.0
    clamp_events = int(sum(1 for x in res.clamp_limits if x))
    fk_fin = fk_res[np.isfinite(fk_res)]
    summary = {
        "scenario": res.scenario.name,
        "scenario_script": str(res.scenario.script),
        "duration_s": duration,
        "scenario_duration_s": res.scenario_duration_s,
        "interrupted": bool(res.interrupted),
        "stop_reason": res.stop_reason,
        "wall_time_s": res.wall_time_s,
        "realtime_factor": duration / res.wall_time_s if res.wall_time_s > 0 else None,
        "fdm_rate_hz": 1.0 / res.dt_fdm,
        "control_rate_hz": 1.0 / res.T_ctrl,
        "max_stroke_usage": stroke_usage(np.vstack([res.leg_true, res.r_ctrl[_in_flight(res)]]), pl),
        "max_abs_voltage_v": float(np.max(np.abs(res.u_ctrl))) if len(res.u_ctrl) else 0.0,
        **command_smoothness(res),
        "clamp_events": clamp_events,
        "clamp_events_by_limit": res.clamp_counts,
        "limit_violations": viol["total"],
        "limit_violations_by_kind": viol,
        # faults, not limits: control periods spent at the measurement-lost 0 V, and restarts of the
        # loop from the measured legs after one (in-process only when the simulated sensor fails)
        "measurement_lost_periods": int(np.sum(res.lost_ctrl)) if res.lost_ctrl is not None else 0,
        "loop_restarts": _restarts(res),
        "tracking_rms_m": _rms(res.leg_true - res.leg_target),
        "reference_tracking_rms_m": _rms(res.leg_true - _at_fdm(res)),
        "workspace_utilisation": dict(zip(["x", "y", "z", "roll", "pitch", "yaw"], map(float, util))),
        "workspace_reach": dict(zip(["x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad"], reach.tolist())),
        "fk_max_residual_m": float(np.max(fk_fin)) if len(fk_fin) else (None if bad_fk else 0.0),
        "stage_time_s": _stage_time_summary(res.stage_time_s),
        "stage_time_basis": res.stage_time_basis,
        "perception": perc,
        "notes": notes,
        "response_lag_s": lag,
    }
    return summary, series


def _perceived(res: FlightResult, pl: Platform, perception_cfg: PerceptionConfig, g: float,
               notes: list) -> tuple[dict, dict, np.ndarray, dict]:
    """The perceived cues, the plots' series, the forward kinematics' residuals and the response
    lag of a flight (:func:`summarize`); what cannot be computed is None and said in ``notes``."""
    from motioncue.stewart.frames import body_to_platform

    ac_f = body_to_platform(res.f_body) - np.array([0.0, 0.0, g])
    ac_w = body_to_platform(res.w_body)
    sim_poses, fk_res = _forward_batch_safe(pl, res.leg_true, pl.neutral_abs + res.pose_cmd)
    # the simulator's motion from the plant at the control rate (exact sample times), then
    # resampled at the FDM times: sampling the 1 kHz plant at 120 Hz boundaries would add
    # timing jitter that double differentiation turns into spurious specific force
    if res.t_ctrl is not None:
        tc = res.t_ctrl
    elif len(res.t):
        tc = res.t[0] + np.arange(1, len(res.leg_true_ctrl) + 1) * res.T_ctrl
    else:
        tc = np.empty(0)
    lag = dict.fromkeys(("x", "y", "z", "roll", "pitch", "yaw"))
    if len(res.t) < MIN_SAMPLES or len(res.leg_true_ctrl) < MIN_SAMPLES:
        notes.append(f"too short for the perceived cues ({len(res.t)} FDM samples, {len(res.leg_true_ctrl)} control "
                     f"periods; {MIN_SAMPLES} of each needed): no cue metrics, no cue plots")
        return _empty_perception(perception_cfg), {}, fk_res, lag
    idx = np.clip(np.searchsorted(res.t, tc), 0, len(res.t) - 1)
    poses_c, fk_res_c = _forward_batch_safe(pl, res.leg_true_ctrl, pl.neutral_abs + res.pose_cmd[idx])
    fk_res = np.concatenate([fk_res, fk_res_c])
    if not np.all(np.isfinite(poses_c)):
        notes.append(f"forward kinematics failed for {int(np.sum(~np.isfinite(poses_c).all(axis=1)))} of "
                     f"{len(poses_c)} control periods (leg lengths no pose has): no perceived cues")
        return _empty_perception(perception_cfg), {}, fk_res, lag
    perc, series = cue_quality(perception_cfg, res.t, ac_f, ac_w, poses_c, g, sim_t=tc)
    if series:
        series["sim_poses_abs"] = sim_poses
    return perc, series, fk_res, response_lag(res, poses_c - pl.neutral_abs, tc)


def _rms(x: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(x ** 2))) if x.size else None


def command_smoothness(res: FlightResult) -> dict:
    """``voltage_step_p99_v`` and ``fdm_rate_line_v`` of the flight's 1 kHz voltages (control.smoothness).

    Over the control periods inside the flight (a real-time run's soft start and park excluded).
    """
    from motioncue.control.smoothness import line_amplitude_v, voltage_step_p99_v

    from motioncue.flight.controllog import control_times

    m = _in_flight(res)
    u, t = res.u_ctrl[m], control_times(res)[m]
    return {"voltage_step_p99_v": voltage_step_p99_v(u, t, res.T_ctrl),
            "fdm_rate_line_v": line_amplitude_v(u, t, 1.0 / res.dt_fdm)}


#: an axis "moves" when its commanded offset spans at least this much (m, rad: 2 mm, 0.1 deg)
LAG_MIN_SPAN = (0.002, 0.002, 0.002, np.deg2rad(0.1), np.deg2rad(0.1), np.deg2rad(0.1))
LAG_MAX_S = 3.0


def response_lag(res: FlightResult, achieved: np.ndarray, tc: np.ndarray, max_lag_s: float = LAG_MAX_S) -> dict:
    """Lag (s) of the achieved pose behind the commanded, clamped pose, per axis: the cross-correlation peak.

    Parameters
    ----------
    res : FlightResult
        Supplies the commanded pose offsets ``pose_cmd`` at the FDM times ``t`` (each held until
        the next FDM sample, as the controller sees it).
    achieved : (M, 6) array
        Achieved pose offsets from neutral (forward kinematics of the plant's legs) at the
        control-period ends ``tc`` (s).
    max_lag_s : float
        Search window: lags in [-max_lag_s, max_lag_s].

    Returns
    -------
    dict
        {x, y, z, roll, pitch, yaw}: the lag in seconds (positive: the platform follows late) at
        the peak of the lagged Pearson correlation (each lag over its own overlap), refined
        between samples by a parabola through the peak; None for an axis whose
        command spans less than LAG_MIN_SPAN (it does not move).
    """
    keys = ("x", "y", "z", "roll", "pitch", "yaw")
    out = {k: None for k in keys}
    if not len(res.t) or len(tc) < 4:
        return out
    m = _in_flight(res)
    lag_from = getattr(res, "lag_from_s", None)
    if lag_from is not None:
        # the engagement blend (a deliberate 1 s fade onto the targets) is not a response delay
        m = m & (tc >= lag_from)
    tcm, ach = tc[m], achieved[m]
    if len(tcm) < 4:
        return out
    idx = np.clip(np.searchsorted(res.t, tcm, side="left") - 1, 0, len(res.t) - 1)
    cmd = res.pose_cmd[idx]
    T = res.T_ctrl
    L = int(round(max_lag_s / T))
    n = len(tcm)
    for k, key in enumerate(keys):
        c = cmd[:, k]
        if not np.all(np.isfinite(c)) or float(np.ptp(c)) < LAG_MIN_SPAN[k]:
            continue
        rho = _lagged_correlation(c, ach[:, k], min(L, n // 2))
        m_ = len(rho) // 2
        i = int(np.argmax(rho))
        frac = 0.0
        if 0 < i < len(rho) - 1:
            y0, y1, y2 = rho[i - 1], rho[i], rho[i + 1]
            den = y0 - 2 * y1 + y2
            frac = 0.5 * (y0 - y2) / den if den < 0 else 0.0
        out[key] = float((i - m_ + frac) * T)
    return out


def _lagged_correlation(c: np.ndarray, a: np.ndarray, L: int) -> np.ndarray:
    """Pearson correlation of c(t) with a(t + tau) over their overlap, for tau = -L..L samples (2L + 1,).

    Normalising each lag by its own overlap (rather than summing over a zero-padded record) keeps
    the peak where a is c delayed even when slow, large motions (a held tilt) dominate both.
    """
    n = len(c)
    c = c - c.mean()
    a = a - a.mean()
    nfft = 1 << int(np.ceil(np.log2(2 * n)))
    r = np.fft.irfft(np.conj(np.fft.rfft(c, nfft)) * np.fft.rfft(a, nfft), nfft)   # sum_t c(t) a(t + tau)
    cs, cs2 = np.concatenate([[0.0], np.cumsum(c)]), np.concatenate([[0.0], np.cumsum(c * c)])
    as_, as2 = np.concatenate([[0.0], np.cumsum(a)]), np.concatenate([[0.0], np.cumsum(a * a)])
    out = np.full(2 * L + 1, -np.inf)
    for j, tau in enumerate(range(-L, L + 1)):
        if tau >= 0:   # c[0:n-tau] with a[tau:n]
            m = n - tau
            sxy = r[tau]
            sx, sx2 = cs[m], cs2[m]
            sy, sy2 = as_[n] - as_[tau], as2[n] - as2[tau]
        else:          # c[-tau:n] with a[0:n+tau]
            m = n + tau
            sxy = r[nfft + tau]
            sx, sx2 = cs[n] - cs[-tau], cs2[n] - cs2[-tau]
            sy, sy2 = as_[m], as2[m]
        vx = sx2 - sx * sx / m
        vy = sy2 - sy * sy / m
        if m > 1 and vx > 0 and vy > 0:
            out[j] = (sxy - sx * sy / m) / np.sqrt(vx * vy)
    return out


def _in_flight(res: FlightResult) -> np.ndarray:
    """Control periods inside the flight (excludes a real-time run's soft start and park)."""
    if res.t_ctrl is None or not len(res.t):
        return np.ones(len(res.r_ctrl), bool)
    return (res.t_ctrl >= res.t[0]) & (res.t_ctrl <= res.t[-1] + res.dt_fdm)


def _at_fdm(res: FlightResult) -> np.ndarray:
    idx = np.clip(np.round((res.t + res.dt_fdm) / res.T_ctrl).astype(int) - 1, 0, len(res.r_ctrl) - 1)
    return res.r_ctrl[idx] if len(res.r_ctrl) else res.leg_target


def log_csv_text(res: FlightResult) -> str:
    """log.csv of a flight (one row per FDM period; the columns of LOG_COLUMNS, then EFFECT_COLUMNS if it had effects)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    fx = res.effects
    w.writerow(LOG_COLUMNS + (EFFECT_COLUMNS if fx is not None else []))
    num = np.column_stack([res.t, res.pose_cmd, res.leg_target, res.leg_meas, res.u_fdm, res.pose_req, res.f_body,
                           res.w_body, res.on_ground.astype(float)])
    # the aircraft's motion at full precision (repr): a replay of this file (replay:log.csv) flies the same numbers
    j0, j1 = LOG_COLUMNS.index("f_x_mps2"), LOG_COLUMNS.index("r_rad_s") + 1
    for i, (row, lim) in enumerate(zip(num, res.clamp_limits)):
        cells = ([f"{x:.9g}" for x in row[:j0]] + [repr(float(x)) for x in row[j0:j1]]
                 + [f"{x:.9g}" for x in row[j1:-1]] + [int(row[-1]), lim])
        if fx is not None:
            cells += [f"{x:.9g}" for x in fx.offset[i]]
        w.writerow(cells)
    return buf.getvalue()


def write_outputs(out_dir: Path, res: FlightResult, summary: dict, series: dict, pl: Platform, plots: bool = True,
                  control_log: str | Path | None = None) -> list[str]:
    """Write log.csv, summary.json and the plots atomically into ``out_dir``.

    ``control_log``: also write the control-rate log there (flight.controllog, CSV or
    Parquet); the voltage plot is then drawn from that file.
    """
    from motioncue.flight import controllog
    from motioncue.io import atomic_write_json, atomic_write_text, staged_dir

    files = []
    control = None
    if control_log is not None:
        controllog.write(control_log, controllog.data_of(res))
        control = controllog.read(control_log)
    with staged_dir(out_dir) as stage:
        atomic_write_text(stage / "log.csv", log_csv_text(res))
        if plots and series:             # a flight too short for the cue series has no plots (summary notes)
            from motioncue.flight.plots import flight_plots

            files = flight_plots(stage, res, series, pl, summary, control)
        summary = dict(summary)
        summary["plots"] = [str(Path(out_dir) / Path(f).name) for f in files]
        atomic_write_json(stage / "summary.json", json_clean(summary))
    return [str(Path(out_dir) / n) for n in ("log.csv", "summary.json")] + summary["plots"]
