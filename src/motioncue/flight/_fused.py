"""The fused offline chain: washout -> clamp -> control periods in one compiled call per chunk."""

from __future__ import annotations


from collections import namedtuple

from numba import njit

from motioncue.control._kernels import run_periods
from motioncue.cueing._kernels import washout_step
from motioncue.stewart._kernels import clamp_step


#: the logs chain_chunk fills: FDM-rate rows (pose_req .. bits_out) and control-rate rows (r_log, u_log, l_log)
FusedLogs = namedtuple("FusedLogs", "pose_req pose_cmd leg_target leg_meas leg_true u_fdm bits_out r_log u_log l_log")


@njit(cache=True, nogil=True)
def chain_chunk(n, k0, j0, m_max, f_in, w_in, c_end, washout, clamp, loop, logs, eff_in, use_eff, req_in):
    """``n`` FDM periods of the whole in-process chain in one call (the offline pipeline's hot loop).

    Per FDM period i (log row k0 + i): washout_step on (f_in[i], w_in[i]) -> with ``use_eff``,
    the motion effects' offset ``eff_in[i]`` added (cueing.effects.add_effect's rule: an axis
    whose effect is exactly 0 keeps the washout's value bit for bit) -> clamp_step ->
    control periods up to the cumulative index c_end[i] (run_periods, capped at m_max) ->
    the period's logs. The same kernels in the same order as the per-stage Python path,
    so both give the same numbers (tests/flight/test_inprocess.py). Returns (j, bad inputs, saturated).

    Arguments: ``washout`` = (io, args) of ClassicalWashout.kernel_io, ``clamp`` = (state, args,
    work) of WorkspaceClamp.kernel_state, ``loop`` = ControlLoop.fused_args, ``logs`` =
    :class:`FusedLogs` (FDM-rate rows k0.., control-rate rows j0..), ``eff_in`` (n, 6) the
    effects' offsets (m, rad; platform frame), ``req_in`` a (6,) buffer for the clamp's request.
    pose_req logs the clamp's request (washout + effects).
    """
    wo_io, wo_args = washout
    cp_state, cp_args, cp_work = clamp
    (neutral, sh_state, sh_args, obs_state, obs_mats, ctrl_state, ctrl_args, ctrl_work, plant_state, plant_mats, u,
     r_out, E, _u0, _nl) = loop
    pose_req, pose_cmd, leg_target, leg_meas, leg_true, u_fdm, bits_out, r_log, u_log, l_log = logs
    last_f, last_w, pose, tilt = wo_io
    prev, prev_L = cp_state
    box, neutral_abs, vstep, grid, chk = cp_args
    out_pose, out_L, P, L_row, req, res, zeros6, Pabs, top, target_dev = cp_work
    px, pxn, py = plant_state
    j = j0
    bad = 0
    sat = False
    nl = neutral.shape[0]
    for i in range(n):
        k = k0 + i
        bad += washout_step(f_in[i], w_in[i], last_f, last_w, pose, tilt, *wo_args)
        if use_eff:
            for q in range(6):
                ev = eff_in[i, q]
                req_in[q] = pose[q] + ev if ev != 0.0 else pose[q]
        else:
            for q in range(6):
                req_in[q] = pose[q]
        bits, _ = clamp_step(req_in, prev, prev_L, box, neutral_abs, vstep, grid, chk, out_pose, out_L, P, L_row, req,
                             res, zeros6, Pabs, top)
        bits_out[k] = bits
        for q in range(6):
            pose_req[k, q] = req_in[q]
            prev[q] = out_pose[q]
            pose_cmd[k, q] = out_pose[q]
        for q in range(nl):
            prev_L[q] = out_L[q]
            leg_target[k, q] = out_L[q]
            target_dev[q] = out_L[q] - neutral[q]
        nc = c_end[i] - j
        if nc > m_max - j:
            nc = m_max - j
        if nc > 0:
            sat = run_periods(nc, target_dev, loop, r_log, u_log, l_log, j)
            j += nc
        for q in range(nl):
            leg_meas[k, q] = neutral[q] + py[q]
            s = 0.0
            for jj in range(px.shape[0]):
                s += E[q, jj] * px[jj]
            leg_true[k, q] = neutral[q] + s
        for q in range(u.shape[0]):
            u_fdm[k, q] = u[q]
    return j, bad, sat
