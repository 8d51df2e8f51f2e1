"""Workspace clamping: any requested pose -> a reachable pose, never outside a limit.

Static limits (stroke with margin, joint cones, leg-leg clearance, static hold
voltage) are met by shrinking the pose's offset from neutral along the segment
from neutral to the request (the cue keeps its direction); the leg-speed limit
by shrinking the step from the previous output pose. Both searches evaluate a
vectorised grid of candidates and refine it, and the candidate returned is
always one that was checked feasible, so safety does not depend on the
workspace being star-shaped. Non-finite requests hold the previous pose.

Leg acceleration is enforced at the control rate by the controller's reference
shaper (:mod:`motioncue.control.shaping`), which is what the legs are commanded with.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motioncue.stewart import _kernels as K
from motioncue.stewart.geometry import Platform
from motioncue.stewart.limits import CHECK_BITS, CLAMP_LIMITS

_GRID = np.linspace(0.0, 1.0, 17)


@dataclass
class ClampResult:
    """One clamp step's result: the clamped pose offset, its leg lengths, the limits that acted, the static scale."""
    pose_offset: np.ndarray      # clamped pose, offset from neutral (6,)
    lengths_m: np.ndarray        # leg targets (6,)
    limits: tuple[str, ...]      # which limits acted (empty: request passed unchanged)
    scale: float                 # fraction of the requested offset kept (static part)


class WorkspaceClamp:
    """Transport-free clamp stage: ``result = step(pose_offset_request)``.

    Parameters
    ----------
    platform : geometry and limits.
    dt_s : period of the requests (the FDM/washout rate), for the leg-speed limit.
    box_m, box_rad : requests are first clipped into this box (offsets from neutral).
    """

    def __init__(self, platform: Platform, dt_s: float, box_m: float = 0.5, box_rad: float = 1.0):
        self.pl = platform
        self.dt = float(dt_s)
        self.box = np.array([box_m] * 3 + [box_rad] * 3)
        self.prev = np.zeros(6)
        self.prev_L = platform.neutral_lengths_m.copy()
        self.counts = {k: 0 for k in CLAMP_LIMITS}
        self._kbuf = None
        self._names: dict[int, tuple[str, ...]] = {}

    def reset(self, pose_offset: np.ndarray | None = None) -> None:
        """Restart from ``pose_offset`` (default neutral) as the previous output.

        The clamp searches from its previous output towards each request, so it must start
        inside the limits: a non-finite ``pose_offset``, or one outside a static limit (with
        the margins), is refused with a ValueError naming the limits, and the clamp keeps its
        state (the clamp started at an infeasible pose would hold it for ever).
        """
        pose = np.zeros(6) if pose_offset is None else np.array(pose_offset, float).reshape(6)
        if not np.all(np.isfinite(pose)):
            raise ValueError(f"clamp reset: pose offset {pose.tolist()} is not finite")
        mask = int(self.pl.limit_mask((self.pl.neutral_abs + pose)[None])[0])
        if mask:
            names = ", ".join(name for bit, name in CHECK_BITS if mask & bit)
            raise ValueError(f"clamp reset: pose offset {np.round(pose, 6).tolist()} is outside the platform's "
                             f"limits ({names}); the clamp must start inside them")
        self.prev = pose
        self.prev_L = self.pl.joints.lengths((self.pl.neutral_abs + self.prev)[None])[0]

    def _largest_reachable(self, start: np.ndarray, end: np.ndarray, speed: bool) -> tuple[float, np.ndarray]:
        pl = self.pl
        chk = pl.kernel_args(True)
        res = np.empty(6)
        t = K._largest(np.ascontiguousarray(start, float), np.ascontiguousarray(end, float), pl.neutral_abs, _GRID,
                       chk, self.prev_L, pl.leg_max_speed_mps * self.dt, speed, res, np.empty((1, 6)),
                       np.empty((1, 6)), np.empty((6, 3)))
        return float(t), res

    def clamp_static(self, request: np.ndarray) -> tuple[np.ndarray, list[str], float]:
        """Static part only: (reachable offset, limits that acted, kept fraction of the offset)."""
        pl = self.pl
        req = np.asarray(request, float).reshape(6)
        acted: list[str] = []
        if not np.all(np.isfinite(req)):
            acted.append("nonfinite")
            req = self.prev.copy()
        clipped = np.clip(req, -self.box, self.box)
        if np.any(clipped != req):
            acted.append("box")
        req = clipped
        neutral = pl.neutral_abs
        mask = int(pl.limit_mask((neutral + req)[None])[0])
        scale = 1.0
        if mask:
            acted += [name for bit, name in CHECK_BITS if mask & bit]
            scale, req = self._largest_reachable(np.zeros(6), req, False)
        return req, acted, float(scale)

    def _step_compiled(self, request: np.ndarray) -> ClampResult:
        pl = self.pl
        pose, L = np.empty(6), np.empty(6)
        req = np.ascontiguousarray(request, dtype=float).reshape(6)
        bits, scale = K.clamp_step(req, self.prev, self.prev_L, self.box, pl.neutral_abs, pl.leg_max_speed_mps * self.dt,
                                   _GRID, pl.kernel_args(True), pose, L, *self._buffers())
        names = self.limit_names(bits)
        for k in names:
            self.counts[k] += 1
        self.prev = pose
        self.prev_L = L
        return ClampResult(pose_offset=pose.copy(), lengths_m=L.copy(), limits=names, scale=float(scale))

    def _buffers(self) -> tuple:
        """Scratch arrays of stewart._kernels.clamp_step (P, L_row, req, res, zeros6, Pabs, top), allocated once."""
        if self._kbuf is None:
            self._kbuf = (np.empty((1, 6)), np.empty((1, 6)), np.empty(6), np.empty(6), np.zeros(6), np.empty(6),
                          np.empty((6, 3)))
        return self._kbuf

    def kernel_state(self) -> tuple:
        """(state, args, work) in the order flight._fused.cue_chunk takes them; the state is updated in place."""
        pl = self.pl
        self.prev = np.array(self.prev, float)
        self.prev_L = np.array(self.prev_L, float)
        work = (np.empty(6), np.empty(6)) + self._buffers()
        return ((self.prev, self.prev_L), (self.box, pl.neutral_abs, pl.leg_max_speed_mps * self.dt, _GRID,
                                           pl.kernel_args(True)), work)

    def count_bits(self, bits: np.ndarray) -> None:
        """Add limit-bit words (wire.CLAMP_LIMITS order) from a compiled run to :attr:`counts`."""
        for i, name in enumerate(CLAMP_LIMITS):
            self.counts[name] += int(np.count_nonzero(bits >> i & 1))

    def limit_names(self, bits: int) -> tuple[str, ...]:
        """Names of the limits in a clamp word (stewart.limits.CLAMP_LIMITS), cached."""
        names = self._names.get(bits)
        if names is None:
                names = self._names[bits] = tuple(n for i, n in enumerate(CLAMP_LIMITS) if bits >> i & 1)
        return names

    def step(self, request: np.ndarray) -> ClampResult:
        """Clamp a requested pose offset (m, rad; platform frame) into every limit; see the module docstring."""
        return self._step_compiled(request)
