"""A live source's core, transport-free: datagrams in (``feed``), one aircraft state per FDM period out (``step``).

The receiver (a UDP socket thread in the service, a test feeding bytes) calls :meth:`LiveSource.feed`
with each datagram and its arrival time; the fdm stage calls :meth:`LiveSource.step` once per FDM
period with the same clock. What it does in between (docs/sources.md):

- **Decode and check** every datagram (the protocol's decoder, :mod:`.packet`): refused ones are
  counted per reason (``refused``) and logged once per reason and at most every ``log_every_s``
  after; so are samples that are physically impossible (specific force above
  ``max_specific_force_mps2``, a rate above ``max_rate_rad_s``, a pitch beyond +-90 deg), senders
  outside ``allow``, and arrivals beyond ``max_rate_hz`` on average (a flood: skipped before
  decoding; bursts of a tenth of a second pass, as when a late reader drains its queue).
- **Resample** by holding the newest sample (zero-order hold): the state used in a period is the
  newest that arrived before it; its age (``age_ms``) is at most one sender period plus jitter
  while the sender keeps up. No extrapolation, no interpolation delay.
- **Silence**: no valid sample for ``silence_timeout_s``: ``step`` returns None (the fdm stage
  publishes nothing, so the controller fades to neutral, FADING). The source is *live* again only
  after ``resume_after_s`` of steady arrivals (no gap above the timeout); the stage's time stamps
  then jump, which makes the washout restart from the new state behind the fade.
- **Jumps** (a reset, teleport or replay jump in the simulator): the sender's clock running
  backwards, an attitude step larger than ``max_rate_rad_s`` allows plus ``jump_attitude_rad``, a
  velocity step above 10 g over the interval plus ``jump_speed_mps``, a position step beyond what
  the speed explains plus ``jump_distance_m``: treated as silence followed by a fresh start.
- **End**: after it had been live, silent for ``end_after_s`` (None: never; ``fly`` sets it).
"""

from __future__ import annotations

import math
import threading
from collections import deque

import numpy as np
from pydantic import Field

from motioncue.config import Strict
from motioncue.cueing.fdm import AircraftState
from motioncue.cueing.sources.packet import (ALT, EULER, F, GROUND, H_AGL, LAT, LON, SAMPLE_SIZE, SIM_T, V_NED,
                                             VC, W, PacketError)

EARTH_R_M = 6_371_000.0


class LiveConfig(Strict):
    """A live source's timing, fault and exposure settings (docs/sources.md; spec options ``?key=value``)."""

    silence_timeout_s: float = Field(0.2, gt=0, le=5.0)     # no valid sample this long: fade (FADING)
    resume_after_s: float = Field(0.5, ge=0, le=30.0)       # steady arrivals this long before (re-)engaging
    end_after_s: float | None = Field(None, gt=0)           # silent this long after being live: the source ended
    max_rate_hz: float = Field(2000.0, gt=0)                # arrivals faster than this are skipped (flood)
    max_specific_force_mps2: float = Field(98.0665, gt=0)   # 10 g: beyond it a sample is impossible
    max_rate_rad_s: float = Field(10.0, gt=0)               # body rate beyond this: impossible
    jump_attitude_rad: float = Field(0.35, gt=0)            # attitude step beyond the rates' reach + this: a jump
    jump_speed_mps: float = Field(20.0, gt=0)               # velocity step beyond 10 g x interval + this: a jump
    jump_distance_m: float = Field(500.0, gt=0)             # position step beyond speed x interval + this: a jump
    log_every_s: float = Field(5.0, gt=0)                   # one log line per refusal reason at most this often
    allow: tuple[str, ...] = ()                             # sender addresses accepted (empty: any)


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


class LiveSource:
    """See the module docstring. ``decode(buf, out)`` fills a sample or raises PacketError."""

    WAITING, STARTING, LIVE, SILENT = "waiting", "starting", "live", "silent"

    def __init__(self, decode, cfg: LiveConfig | None = None, name: str = "source"):
        self.decode = decode
        self.cfg = cfg or LiveConfig()
        self.name = name
        self._buf = np.full(SAMPLE_SIZE, np.nan)
        self._new = np.full(SAMPLE_SIZE, np.nan)
        self._wdot = np.zeros(3)
        self._state = AircraftState()
        self._lock = threading.Lock()
        self.events: deque[str] = deque(maxlen=256)
        self.reset()

    def reset(self) -> None:
        """Forget every sample and counter: waiting for the first packet."""
        with self._lock:
            self.phase = self.WAITING
            self.packets = 0            # datagrams received (accepted or not)
            self.accepted = 0
            self.refused: dict[str, int] = {}
            self.frozen = 0             # accepted datagrams byte-equal to the one before (a paused simulator)
            self.jumps = 0
            self.restarts = 0           # times the source became live (the first included)
            self.t_new = -math.inf      # arrival of the newest valid sample
            self.t_raw = -math.inf      # arrival of the newest datagram of any kind
            self._tokens = self.cfg.max_rate_hz * 0.1
            self.steady_since = math.inf
            self.was_live = False
            self._intervals: deque[float] = deque(maxlen=256)
            self._last_bytes = b""
            self._logged: dict[str, float] = {}
            self.used_age_s = math.nan
            self.used = 0
            self._new[:] = np.nan

    # ---------------------------------------------------------------- receiving
    def _refuse(self, reason: str, message: str, now_s: float) -> None:
        n = self.refused.get(reason, 0) + 1
        self.refused[reason] = n
        last = self._logged.get(reason)
        if last is None or now_s - last >= self.cfg.log_every_s:
            self._logged[reason] = now_s
            self.events.append(f"{self.name}: refused {n} packet(s) ({reason}): {message}")

    def feed(self, buf: bytes, arrival_s: float, sender: str | None = None) -> bool:
        """Take one datagram that arrived at ``arrival_s`` (s, the clock ``step`` gets); True if it was used."""
        with self._lock:
            self.packets += 1
            if self.cfg.allow and sender is not None and sender not in self.cfg.allow:
                self._refuse("sender", f"sender {sender} is not in the allow-list", arrival_s)
                return False
            # token bucket: max_rate_hz on average, bursts of a tenth of a second (a late reader drains a queue)
            rate = self.cfg.max_rate_hz
            self._tokens = min(rate * 0.1, self._tokens + max(arrival_s - self.t_raw, 0.0) * rate)
            self.t_raw = arrival_s
            if self._tokens < 1.0:
                self._refuse("flood", f"more than {rate:g} packets/s: skipped", arrival_s)
                return False
            self._tokens -= 1.0
            try:
                self.decode(buf, self._buf)
                self._plausible(self._buf)
            except PacketError as exc:
                self._refuse(exc.reason, str(exc), arrival_s)
                return False
            self._take(buf, arrival_s)
            return True

    def _plausible(self, s: np.ndarray) -> None:
        c = self.cfg
        fmag = float(np.sqrt(s[F] @ s[F]))
        if not np.all(np.isfinite(s[0:9])):
            raise PacketError("nonfinite", "force, rate or attitude not finite")
        if fmag > c.max_specific_force_mps2:
            raise PacketError("implausible", f"specific force {fmag:.1f} m/s^2 above {c.max_specific_force_mps2:g}")
        wmax = float(np.max(np.abs(s[W])))
        if wmax > c.max_rate_rad_s:
            raise PacketError("implausible", f"body rate {wmax:.2f} rad/s above {c.max_rate_rad_s:g}")
        if abs(s[EULER.start]) > math.pi + 1e-6 or abs(s[EULER.start + 1]) > math.pi / 2 + 1e-6:
            raise PacketError("implausible", f"attitude roll {s[6]:.3f} / pitch {s[7]:.3f} rad out of range")

    def _jump(self, s: np.ndarray, p: np.ndarray, dt: float) -> str | None:
        c = self.cfg
        if math.isfinite(s[SIM_T]) and math.isfinite(p[SIM_T]) and s[SIM_T] < p[SIM_T]:
            return f"the sender's clock went back from {p[SIM_T]:.3f} to {s[SIM_T]:.3f}"
        d_att = float(np.max(np.abs(_wrap(s[EULER] - p[EULER]))))
        if d_att > c.max_rate_rad_s * dt + c.jump_attitude_rad:
            return f"attitude stepped {math.degrees(d_att):.0f} deg in {dt * 1e3:.0f} ms"
        v, vp = s[V_NED], p[V_NED]
        if np.all(np.isfinite(v)) and np.all(np.isfinite(vp)):
            dv = float(np.sqrt((v - vp) @ (v - vp)))
            if dv > 98.0665 * dt + c.jump_speed_mps:
                return f"velocity stepped {dv:.0f} m/s in {dt * 1e3:.0f} ms"
        pos = (s[LAT], s[LON], s[ALT], p[LAT], p[LON], p[ALT])
        if all(map(math.isfinite, pos)):
            dn = (s[LAT] - p[LAT]) * EARTH_R_M
            de = (s[LON] - p[LON]) * EARTH_R_M * math.cos(p[LAT])
            dist = math.sqrt(dn * dn + de * de + (s[ALT] - p[ALT]) ** 2)
            speed = float(np.sqrt(vp @ vp)) if np.all(np.isfinite(vp)) else 350.0
            if dist > speed * dt + c.jump_distance_m:
                return f"position jumped {dist:.0f} m in {dt * 1e3:.0f} ms"
        return None

    def _take(self, buf: bytes, t: float) -> None:
        s = self._buf
        self.accepted += 1
        if bytes(buf) == self._last_bytes:
            self.frozen += 1
        self._last_bytes = bytes(buf)
        gap = t - self.t_new
        have_prev = self.t_new > -math.inf
        why = self._jump(s, self._new, max(gap, 1e-3)) if have_prev and gap <= self.cfg.silence_timeout_s else None
        if why is not None:
            self.jumps += 1
            self.events.append(f"{self.name}: jump ({why}): fading, then a fresh start")
        if not have_prev or gap > self.cfg.silence_timeout_s or why is not None:
            self.steady_since = t
            self._wdot[:] = 0.0
            if self.phase in (self.LIVE, self.WAITING):
                self.phase = self.STARTING if self.phase == self.WAITING else self.SILENT
        else:
            self._intervals.append(gap)
            self._wdot[:] = (s[W] - self._new[W]) / max(gap, 1e-3)
        self._new, self._buf = s, self._new        # the decode buffer becomes the newest sample
        self.t_new = t

    # ---------------------------------------------------------------- one FDM period
    def step(self, now_s: float) -> AircraftState | None:
        """The state for the period at ``now_s`` (newest sample, held), or None while waiting, silent or re-syncing."""
        c = self.cfg
        with self._lock:
            age = now_s - self.t_new
            if age > c.silence_timeout_s:
                if self.phase == self.LIVE:
                    self.phase = self.SILENT
                    self.events.append(f"{self.name}: silent for {age:.2f} s: fading to neutral")
                return None
            if self.phase != self.LIVE:
                if self.phase == self.WAITING or now_s - self.steady_since < c.resume_after_s:
                    return None
                self.phase = self.LIVE
                self.was_live = True
                self.restarts += 1
                self.events.append(f"{self.name}: live ({'first samples' if self.restarts == 1 else 'again'}, "
                                   f"{self.rate_hz():.0f} Hz)")
            s, n = self._state, self._new
            s.f_pilot_body_mps2[:] = n[F]
            s.omega_body_rad_s[:] = n[W]
            s.omega_dot_body_rad_s2[:] = self._wdot
            s.euler_rad[:] = n[EULER]
            s.h_agl_m = float(n[H_AGL]) if math.isfinite(n[H_AGL]) else 0.0
            s.vc_mps = float(n[VC]) if math.isfinite(n[VC]) else 0.0
            s.on_ground = bool(n[GROUND] == 1.0)
            self.used_age_s = age
            self.used += 1
            return s

    def finished(self, now_s: float) -> bool:
        """Whether the source has ended: it had been live and is silent for ``end_after_s``."""
        e = self.cfg.end_after_s
        return e is not None and self.was_live and now_s - self.t_new > e

    # ---------------------------------------------------------------- reporting
    def rate_hz(self) -> float:
        """Mean arrival rate of the recent valid samples (Hz; 0 before two)."""
        iv = self._intervals
        return len(iv) / sum(iv) if iv and sum(iv) > 0 else 0.0

    def stats(self, now_s: float) -> dict:
        """What ``source probe`` and ``source/status`` report (see docs/sources.md)."""
        with self._lock:
            iv = np.array(self._intervals) if self._intervals else np.zeros(0)
            n = self._new
            last = None
            if self.t_new > -math.inf:
                last = {"f_x_mps2": n[0], "f_y_mps2": n[1], "f_z_mps2": n[2], "p_rad_s": n[3], "q_rad_s": n[4],
                        "r_rad_s": n[5], "roll_rad": n[6], "pitch_rad": n[7], "yaw_rad": n[8],
                        "h_agl_m": n[H_AGL], "vc_mps": n[VC], "on_ground": None if math.isnan(n[GROUND]) else bool(n[GROUND])}
                last = {k: (None if isinstance(v, float) and not math.isfinite(v) else
                            (float(v) if not isinstance(v, bool) and v is not None else v)) for k, v in last.items()}
            return {
                "source": self.name, "phase": self.phase, "packets": self.packets, "accepted": self.accepted,
                "refused": dict(self.refused), "frozen": self.frozen, "jumps": self.jumps, "restarts": self.restarts,
                "rate_hz": float(len(iv) / iv.sum()) if len(iv) and iv.sum() > 0 else 0.0,
                "jitter_ms": float(iv.std() * 1e3) if len(iv) > 1 else None,
                "age_ms": float((now_s - self.t_new) * 1e3) if self.t_new > -math.inf else None,
                "used": self.used, "last": last,
            }
