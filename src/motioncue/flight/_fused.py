"""The fused offline chain in two compiled calls per chunk: the cue (washout -> effects -> clamp)
and the control periods on its leg targets.

The cue of an FDM period does not depend on the platform, so a chunk's cue can run while the
chunk before it is still in its control periods (flight.inprocess._run_source runs the two in
two threads); each kernel keeps the per-period order of the per-stage Python path, so both give
the same numbers (tests/flight/test_inprocess.py).
"""

from __future__ import annotations


from collections import namedtuple

from motioncue._jit import kernel
from motioncue.control._kernels import plant_lengths, run_periods
from motioncue.cueing._kernels import washout_step
from motioncue.stewart._kernels import clamp_step


#: the FDM-rate logs cue_chunk fills
CueLogs = namedtuple("CueLogs", "pose_req pose_cmd leg_target bits_out")
#: the logs control_chunk fills: FDM-rate rows (leg_meas .. u_fdm) and control-rate rows (r_log, u_log, l_log)
ControlLogs = namedtuple("ControlLogs", "leg_meas leg_true u_fdm r_log u_log l_log")


@kernel(nogil=True)
def cue_chunk(n, k0, f_in, w_in, washout, clamp, logs, eff_in, use_eff, req_in):
    """The cue of ``n`` FDM periods (log rows k0 ..): washout_step on (f_in[i], w_in[i]) -> with
    ``use_eff``, the motion effects' offset ``eff_in[i]`` added (cueing.effects.add_effect's rule:
    an axis whose effect is exactly 0 keeps the washout's value bit for bit) -> clamp_step.

    Arguments: ``washout`` = (io, args) of ClassicalWashout.kernel_io, ``clamp`` = (state, args,
    work) of WorkspaceClamp.kernel_state, ``logs`` = :class:`CueLogs` (pose_req logs the clamp's
    request: washout + effects), ``eff_in`` (n, 6) the effects' offsets (m, rad; platform frame),
    ``req_in`` a (6,) buffer for the clamp's request. Returns the non-finite washout inputs.
    """
    wo_io, wo_args = washout
    cp_state, cp_args, cp_work = clamp
    pose_req, pose_cmd, leg_target, bits_out = logs
    last_f, last_w, pose, tilt = wo_io
    prev, prev_L = cp_state
    box, neutral_abs, vstep, grid, chk = cp_args
    out_pose, out_L, P, L_row, req, res, zeros6, Pabs, top = cp_work
    bad = 0
    nl = out_L.shape[0]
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
    return bad


@kernel(nogil=True)
def control_chunk(n, k0, j0, m_max, c_end, leg_target, loop, logs, target_dev):
    """The control periods of ``n`` FDM periods (log rows k0 ..) on their leg targets ``leg_target``
    (m; the cue's rows): per row, the periods up to the cumulative index c_end[i] (run_periods,
    capped at ``m_max``), then the row's measured and true legs and its voltages.

    ``loop`` = ControlLoop.fused_args, ``logs`` = :class:`ControlLogs` (FDM-rate rows k0..,
    control-rate rows j0..), ``target_dev`` a (legs,) buffer. Returns (j, saturated).
    """
    (neutral, sh_state, sh_args, obs_state, obs_mats, ctrl_state, ctrl_args, ctrl_work, plant_state, plant_mats, u,
     r_out, E, _u0, _nl) = loop
    leg_meas, leg_true, u_fdm, r_log, u_log, l_log = logs
    px, pxn, py = plant_state
    j = j0
    sat = False
    nl = neutral.shape[0]
    for i in range(n):
        k = k0 + i
        for q in range(nl):
            target_dev[q] = leg_target[k, q] - neutral[q]
        nc = c_end[i] - j
        if nc > m_max - j:
            nc = m_max - j
        if nc > 0:
            sat = run_periods(nc, target_dev, loop, r_log, u_log, l_log, j)
            j += nc
        for q in range(nl):
            leg_meas[k, q] = neutral[q] + py[q]
        plant_lengths(neutral, E, px, leg_true[k])
        for q in range(u.shape[0]):
            u_fdm[k, q] = u[q]
    return j, sat
