"""The console's transport-free core: decoded messages in, the page's JSON frames out.

The zenoh shell (:mod:`.bridge`) hands every decoded sample of the selected rig to
:meth:`ConsoleModel.on_sample` (the 1 kHz keys only their newest sample per frame), the JSON
keys to :meth:`ConsoleModel.on_json` and the liveliness tokens to :meth:`ConsoleModel.on_health`;
:meth:`ConsoleModel.frame` then gives one frame for the browser (30-40 per second, never the
raw 1 kHz stream):

- the platform from the **measured** leg lengths (forward kinematics, warm-started at the last
  pose) and the **commanded** one (the shaped references of ``legs/command``) as a ghost, each
  leg's stroke use (0 at the shortest length, 1 at the longest);
- the controller's mode, each stage's liveliness and rate (from the publishers' sequence
  numbers), the measurement's age, the clamp's events and per-limit counters, the source's
  and the washout's last status;
- one trace point: the aircraft's specific force (minus 1 g) and angular rate in platform axes
  (x fwd, y left, z up), averaged over the frame, against the platform's, differentiated from
  the clamped pose target of ``legs/target`` (120 Hz; at the pilot's head, as
  :func:`motioncue.cueing.perception.simulator_motion` does for summary.json), and the six
  leg voltages of the newest command.

Times: ``now_s`` is the wall clock (s since the epoch), injected; rates and ages use it.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from motioncue.cueing.fdm import FDM_DT_S
from motioncue.cueing.perception import simulator_motion
from motioncue.service import wire
from motioncue.stewart.frames import body_to_platform
from motioncue.stewart.kinematics import KinematicsError, R_platform2base

STAGES = ("fdm", "washout", "kinematics", "controller", "plant")
#: the key each stage publishes (its rate is that key's)
STAGE_KEYS = {"fdm": "aircraft/state", "washout": "platform/pose_target", "kinematics": "legs/target",
              "controller": "legs/command", "plant": "legs/measured"}
#: a leg command older than this (s) leaves the mode unknown (no controller talking)
COMMAND_STALE_S = 0.5
G_MPS2 = 9.80665
#: forward kinematics' tolerance (m): far below a pixel of the view
FK_TOL_M = 1e-6


class RateMeter:
    """A publisher's rate (Hz) from the sequence numbers of its samples over the last ``window_s``."""

    def __init__(self, window_s: float = 1.0):
        self.window_s = window_s
        self.hist: deque[tuple[float, int]] = deque()

    def add(self, now_s: float, seq: int) -> None:
        """A sample with header ``seq`` seen at ``now_s``; a smaller seq (a restarted publisher) starts afresh."""
        if self.hist and seq < self.hist[-1][1]:
            self.hist.clear()
        self.hist.append((now_s, seq))

    def rate_hz(self, now_s: float) -> float | None:
        """Samples per second over the window (None: fewer than two samples; 0 when silent for a window)."""
        while len(self.hist) > 2 and now_s - self.hist[1][0] > self.window_s:
            self.hist.popleft()
        if not self.hist or now_s - self.hist[-1][0] > self.window_s:
            return 0.0 if self.hist else None
        if len(self.hist) < 2:
            return None
        (t0, s0), (t1, s1) = self.hist[0], self.hist[-1]
        return (s1 - s0) / (t1 - t0) if t1 > t0 else None


class RigDirectory:
    """Every rig seen on the router (``motioncue/{rig}/...``): from liveliness tokens and samples."""

    def __init__(self):
        self.alive: dict[str, set[str]] = {}

    def on_key(self, key: str, alive: bool | None = None) -> str | None:
        """A key seen (``alive``: a health token appearing / going); returns its rig, or None."""
        parts = key.split("/")
        if len(parts) < 3 or parts[0] != "motioncue" or not parts[1]:
            return None
        rig = parts[1]
        stages = self.alive.setdefault(rig, set())
        if alive is not None and len(parts) == 4 and parts[2] == "health":
            (stages.add if alive else stages.discard)(parts[3])
        return rig

    def rigs(self) -> list[dict]:
        """The rigs, sorted, with the stages alive on each."""
        return [{"rig": r, "stages": sorted(s)} for r, s in sorted(self.alive.items())]


@dataclass
class _Clamp:
    samples: int = 0
    events: int = 0
    counts: dict = field(default_factory=dict)
    last_limits: list = field(default_factory=list)
    last_event_s: float | None = None


class ConsoleModel:
    """The page's data for one rig (module docstring).

    Parameters
    ----------
    platform : motioncue.stewart.geometry.Platform
        The rig's geometry and stroke (the profile the service runs).
    rig : str
        The rig's name.
    head_m : 3 floats
        The pilot's head in the platform frame (the lever arm of the platform's specific force).
    window_s, frame_hz : float
        The traces' length (s) and the frame rate the shell calls :meth:`frame` at.
    platform_name : str, optional
        The profile's name shown on the page (default: the geometry's source file).
    """

    def __init__(self, platform, rig: str = "sim", head_m=(0.0, 0.0, 0.8), window_s: float = 30.0,
                 frame_hz: float = 40.0, platform_name: str | None = None):
        self.platform = platform
        self.platform_name = platform_name or platform.source
        self.rig = rig
        self.head_m = np.asarray(head_m, float)
        self.frame_hz = frame_hz
        self.window_s = window_s
        self.history: deque[dict] = deque(maxlen=int(window_s * frame_hz))
        self.rates = {k: RateMeter() for k in STAGE_KEYS.values()}
        self.health: dict[str, bool] = {}
        self.command: tuple[float, wire.Header, wire.LegsCommand] | None = None
        self.measured: tuple[float, wire.Header, wire.LegsMeasured] | None = None
        self.clamp = _Clamp()
        self.status: dict[str, dict] = {}
        self._ac: list[np.ndarray] = []
        self._poses: list[tuple[float, np.ndarray]] = []
        self._pose_tail: list[tuple[float, np.ndarray]] = []
        self._fk_guess = {"measured": platform.neutral_abs.copy(), "ghost": platform.neutral_abs.copy()}
        self.fk_failures = 0
        self._views: dict[str, tuple[np.ndarray, dict]] = {}

    # ------------------------------------------------------------------ inputs
    def on_sample(self, suffix: str, h: wire.Header, msg, now_s: float) -> None:
        """A decoded sample on ``motioncue/{rig}/{suffix}``."""
        if suffix in self.rates:
            self.rates[suffix].add(now_s, h.seq)
        if isinstance(msg, wire.AircraftState):
            self._ac.append(np.concatenate([body_to_platform(msg.f_pilot_body_mps2) - [0.0, 0.0, G_MPS2],
                                            body_to_platform(msg.omega_body_rad_s)]))
        elif isinstance(msg, wire.LegsTarget):
            self._on_target(h, msg, now_s)
        elif isinstance(msg, wire.LegsCommand):
            self.command = (now_s, h, msg)
        elif isinstance(msg, wire.LegsMeasured):
            self.measured = (now_s, h, msg)

    def _on_target(self, h: wire.Header, msg: wire.LegsTarget, now_s: float) -> None:
        c = self.clamp
        c.samples += 1
        if msg.limits_mask:
            c.events += 1
            c.last_limits = msg.limits
            c.last_event_s = now_s
            for name in c.last_limits:
                c.counts[name] = c.counts.get(name, 0) + 1
        self._poses.append((h.t_s, self.platform.neutral_abs + msg.pose_offset))

    def on_json(self, suffix: str, obj: dict, now_s: float) -> None:
        """A JSON status (``source/status``, ``config/washout/status``, ``controller/status``), kept with the time it came."""
        self.status[suffix] = {"received_s": now_s, **obj} if isinstance(obj, dict) else {"received_s": now_s,
                                                                                          "value": obj}

    def on_health(self, stage: str, alive: bool) -> None:
        """A liveliness token ``motioncue/{rig}/health/{stage}`` appearing (True) or going (False)."""
        self.health[stage] = alive

    # ------------------------------------------------------------------ outputs
    def init(self) -> dict:
        """The page's first message: the geometry, the trace history, what the traces show."""
        pl = self.platform
        c = pl.cfg
        return {"type": "init", "rig": self.rig, "platform": self.platform_name,
                "base_joints_m": pl.joints.base_joints_m.tolist(),
                "neutral_pose": pl.neutral_abs.tolist(),
                "leg_min_length_m": c.leg_min_length_m, "leg_max_length_m": c.leg_max_length_m,
                "stroke_margin_m": c.stroke_margin_m, "frame_hz": self.frame_hz, "window_s": self.window_s,
                "platform_signal": "clamped pose target (legs/target), differentiated at the pilot's head",
                "axes": "platform axes: x fwd, y left, z up; specific force minus 1 g",
                "history": list(self.history)}

    def frame(self, now_s: float, views: bool = True) -> dict:
        """One frame for the page (module docstring); appends its trace point to the history.

        ``views`` False (no page connected): no forward kinematics (``measured``, ``ghost`` None).
        """
        point = self._trace_point(now_s)
        if point is not None:
            self.history.append(point)
        cmd = self.command if self.command is not None and now_s - self.command[0] < COMMAND_STALE_S else None
        out = {"type": "frame", "rig": self.rig, "t_wall": now_s,
               "mode": cmd[2].mode.name if cmd else None,
               "measurement_lost": bool(cmd and cmd[2].flags & wire.FLAG_MEASUREMENT_LOST),
               "command_age_ms": None if self.command is None else 1e3 * (now_s - self.command[0]),
               "measured": self._pose_view("measured", self.measured[2].lengths_m) if self.measured and views else None,
               "ghost": self._pose_view("ghost", cmd[2].lengths_m) if cmd and views else None,
               "measurement_age_ms": None if self.measured is None else 1e3 * (now_s - self.measured[1].wall_time_s),
               "health": {s: {"alive": self.health.get(s, False), "key": STAGE_KEYS[s],
                              "rate_hz": self.rates[STAGE_KEYS[s]].rate_hz(now_s)} for s in STAGES},
               "clamp": {"samples": self.clamp.samples, "events": self.clamp.events, "counts": dict(self.clamp.counts),
                         "last_limits": list(self.clamp.last_limits),
                         "since_last_s": None if self.clamp.last_event_s is None else now_s - self.clamp.last_event_s},
               "source_status": self.status.get("source/status"),
               "washout_status": self.status.get("config/washout/status"),
               "controller_status": self.status.get("controller/status"),
               "fk_failures": self.fk_failures,
               "trace": point}
        return out

    def _pose_view(self, which: str, lengths_m: np.ndarray) -> dict:
        """The pose of six leg lengths (forward kinematics, warm-started), its platform joints and stroke use."""
        pl = self.platform
        L = np.asarray(lengths_m, float)
        cached = self._views.get(which)
        if cached is not None and np.array_equal(cached[0], L):
            return cached[1]                    # a parked or held platform: nothing to solve
        ok = True
        try:
            # a micrometre is far below a pixel; the warm start needs one or two Newton steps
            pose, _, _ = pl.joints.forward(L, self._fk_guess[which], tol_m=FK_TOL_M, max_iter=25)
            self._fk_guess[which] = pose
        except KinematicsError:
            ok = False
            self.fk_failures += 1
            pose = self._fk_guess[which]
        R = R_platform2base(pose[3], pose[4], pose[5])
        joints = pose[:3] + pl.joints.platform_joints_m @ R.T
        lo, hi = pl.cfg.leg_min_length_m, pl.cfg.leg_max_length_m
        view = {"pose": pose.tolist(), "platform_joints_m": joints.tolist(), "lengths_m": L.tolist(),
                "stroke_use": ((L - lo) / (hi - lo)).tolist(), "fk_ok": ok}
        self._views[which] = (L.copy(), view)
        return view

    def _trace_point(self, now_s: float) -> dict | None:
        """The frame's trace point: means over the samples since the last frame (None per signal without any)."""
        ac = np.mean(self._ac, axis=0) if self._ac else None
        self._ac = []
        pf = self._platform_motion()
        cmd = self.command[2] if self.command is not None and now_s - self.command[0] < COMMAND_STALE_S else None
        if ac is None and pf is None and cmd is None:
            return None
        r = lambda a: None if a is None else [round(float(x), 5) for x in a]  # noqa: E731
        return {"t": round(now_s, 4), "ac_f": r(None if ac is None else ac[:3]), "ac_w": r(None if ac is None else ac[3:]),
                "pf_f": r(None if pf is None else pf[0]), "pf_w": r(None if pf is None else pf[1]),
                "v": r(None if cmd is None else cmd.voltages_v)}

    def _platform_motion(self):
        """Mean specific force deviation and rate of the clamped poses since the last frame (central differences)."""
        new, self._poses = self._poses, []
        if not new:
            return None
        seq = self._pose_tail + new
        # restart after a gap (or the stamps going back): no difference across it
        for i in range(len(seq) - 1, 0, -1):
            if not 0 < seq[i][0] - seq[i - 1][0] < 2.5 * FDM_DT_S:
                seq = seq[i:]
                break
        self._pose_tail = seq[-2:]
        if len(seq) < 3:
            return None
        P = np.array([p for _, p in seq])
        dt = float(np.median(np.diff([t for t, _ in seq])))
        df, w = simulator_motion(P, dt, self.head_m, G_MPS2)
        return df[1:-1].mean(axis=0), w[1:-1].mean(axis=0)
