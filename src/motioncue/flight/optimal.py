"""``motioncue fly --washout optimal``: solve a known flight ahead, cache it, replay it through the chain.

A scripted (JSBSim) or recorded (``replay:FILE``) flight is known before it is flown, so the pilot
can have the offline optimum (cueing/washout/optimal.py) as motion seats in cinemas have motion
authored ahead. :func:`prepare` flies the scenario once in JSBSim as fast as it goes (or reads the
recording), runs the optimal washout over the whole flight and writes its pose target per FDM
sample with the sample's input (cueing/washout/precomputed.py); the flight then runs the
``precomputed`` washout (in-process with ``--fast``, or as the zenoh washout stage), through the
normal clamp, controller, plant and safety. The optimal washout's output depends on its inputs only
(its plan never reads the platform back), so replaying it is the same as running it in the chain.

Cache: ``<cache>/<scenario>_<platform>_<key>.npz`` with ``key`` the first 16 hex digits of a SHA-256
over the flight's inputs (every sample's specific force and rates, and the FDM period), the
platform's files (geometry, model or physics, controller, perception), the optimal configuration
as validated (overrides included) and the source of the washout code (optimal, MPC, perception):
the same flight on the same rig with the same configuration and code is solved once. ``<cache>``:
``$MOTIONCUE_CACHE_DIR``, else ``$XDG_CACHE_HOME/motioncue/optimal``, else
``~/.cache/motioncue/optimal``.

A live source (``flightgear:``, ``xplane:``, ``zenoh``) is refused: its future is not known
(:func:`refuse_live`).
"""

from __future__ import annotations

import hashlib
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from motioncue.config import config_dir
from motioncue.errors import ConfigError

#: the source kinds whose flight is known before it is flown
KNOWN_KINDS = ("jsbsim", "replay")


def cache_dir() -> Path:
    """Where the precomputed flights are kept (module docstring)."""
    if os.environ.get("MOTIONCUE_CACHE_DIR"):
        return Path(os.environ["MOTIONCUE_CACHE_DIR"])
    base = Path(os.environ["XDG_CACHE_HOME"]) if os.environ.get("XDG_CACHE_HOME") else Path.home() / ".cache"
    return base / "motioncue" / "optimal"


def refuse_live(spec) -> None:
    """Refuse a live motion source for the optimal washout, saying why (``spec``: a SourceSpec or None)."""
    if spec is not None and spec.kind not in KNOWN_KINDS:
        raise ConfigError(f"--washout optimal: --source {spec.text} is live: the optimum needs the whole flight "
                          f"before its first sample, and a live simulator's future is not known; fly a scripted "
                          f"scenario (jsbsim:SCENARIO) or a recording (replay:FILE), or a causal washout "
                          f"(--washout mpc)")


def record_known(scenario, source=None, *, max_duration_s: float | None = None, effect_inputs: bool = False,
                 progress: bool = False):
    """The known flight: one JSBSim pass of ``scenario`` as fast as it goes (progress bar on a terminal),
    or ``source`` (a replay) read whole; a RecordedFlight cropped at ``max_duration_s``."""
    import math
    import sys

    from motioncue.cueing.fdm import FlightDynamics, RecordedFlight

    src = source if source is not None else FlightDynamics(scenario, effect_inputs=effect_inputs)
    bar = None
    if progress and sys.stderr.isatty():
        from tqdm import tqdm

        end = getattr(src, "end_time_s", None)
        if max_duration_s is not None:
            end = min(end, max_duration_s) if end is not None and math.isfinite(end) else max_duration_s
        bar = tqdm(total=None if end is None or not math.isfinite(end) else round(end, 1), unit="s sim",
                   desc="flight (JSBSim, fast)", leave=False)

    class _Counted:                   # the source, advancing the bar by simulated time
        def __getattr__(self, name):
            return getattr(src, name)

        def step(self):
            s = src.step()
            if bar is not None and s is not None:
                bar.n = round(min(s.t_s, bar.total or s.t_s), 1)
                bar.refresh()
            return s

    try:
        return RecordedFlight.from_source(_Counted(), max_duration_s)
    finally:
        if bar is not None:
            bar.close()


def _file_bytes(paths) -> bytes:
    out = b""
    for p in paths:
        if p is not None and Path(p).is_file():
            out += str(Path(p).name).encode() + b"\0" + Path(p).read_bytes() + b"\0"
    return out


def flight_inputs(motion) -> np.ndarray:
    """(n, 6): every sample's body specific force (m/s^2) and rates (rad/s), as the washout steps them."""
    return np.array([np.concatenate([s.f_pilot_body_mps2, s.omega_body_rad_s]) for s in motion.states], float)


def cache_key(inputs: np.ndarray, dt_s: float, rig, cfg) -> str:
    """16 hex digits identifying the flight, the rig, the configuration and the washout code (module docstring)."""
    import motioncue.cueing.perception as perception
    import motioncue.cueing.washout.mpc as mpc
    import motioncue.cueing.washout.optimal as optimal

    prof = getattr(rig, "profile", None)
    # a profile's perception file holds only what differs from config/perception.yaml: both count
    files = [] if prof is None else [prof.platform_path, prof.model_path, prof.physics_path, prof.controller_path,
                                     config_dir() / "perception.yaml", prof.perception_path]
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(inputs, dtype="<f8").tobytes())
    h.update(repr(float(dt_s)).encode())
    h.update(str(getattr(rig, "name", "")).encode())
    h.update(_file_bytes(files))
    h.update(cfg.model_dump_json().encode())
    if getattr(cfg, "perception", None):
        h.update(_file_bytes([cfg.perception]))
    mpc_files = sorted(Path(mpc.__file__).parent.glob("*.py"))          # the package: every part of the MPC
    h.update(_file_bytes([optimal.__file__, *mpc_files, perception.__file__]))
    return h.hexdigest()[:16]


@dataclass
class Prepared:
    """A known flight solved ahead: the flight, the precomputed washout's config and what it cost."""

    motion: object                 # the RecordedFlight
    config: object                 # PrecomputedConfig (poses: the cached .npz)
    yaml_path: Path                # the same as a washout YAML (the zenoh stage's --washout)
    cache_hit: bool
    solve_s: float                 # wall time of the solve (0 on a cache hit)
    key: str
    counts: dict                   # the solve's solves / failures / unfinished

    def summary(self) -> dict:
        """What summary.json reports of it."""
        return {"poses": self.config.poses, "washout_yaml": str(self.yaml_path), "cache_hit": self.cache_hit,
                "solve_s": self.solve_s, "key": self.key, **self.counts}


def solve(motion, cfg, platform, *, progress: bool = False) -> tuple[np.ndarray, dict]:
    """(n, 6) pose targets of the optimal washout ``cfg`` over the whole known flight ``motion``, and the
    solver's counts (``solves``, ``failures``: solves that braked the plan instead, ``unfinished``)."""
    import sys

    from motioncue.cueing.washout import make_washout

    wo = make_washout(cfg, motion.dt_s, platform)
    wo.set_future(motion)
    states = motion.states
    it = states
    if progress and sys.stderr.isatty():
        from tqdm import tqdm

        it = tqdm(states, unit="sample", desc="optimal washout (solve)", leave=False)
    out = np.empty((len(states), 6))
    for k, s in enumerate(it):
        out[k] = wo.step(s.f_pilot_body_mps2, s.omega_body_rad_s)
    return out, {"solves": int(wo.solves), "failures": int(wo.failures), "unfinished": int(wo.unfinished)}


def prepare(motion, cfg, rig, *, progress: bool = False, cache: str | Path | None = None) -> Prepared:
    """Solve the known flight ``motion`` with the optimal washout ``cfg`` on ``rig`` (a Rig: ``platform``,
    ``name``, ``profile``), or take it from the cache; returns what the chain flies (module docstring)."""
    import re

    from motioncue.cueing.washout.precomputed import PrecomputedConfig, write_poses

    if getattr(cfg, "algorithm", None) != "optimal":
        raise ConfigError(f"prepare: the washout must be algorithm optimal, got {getattr(cfg, 'algorithm', cfg)!r}")
    inputs = flight_inputs(motion)
    key = cache_key(inputs, motion.dt_s, rig, cfg)
    safe = lambda x: re.sub(r"[^A-Za-z0-9_.-]+", "-", str(x))   # noqa: E731
    folder = Path(cache) if cache is not None else cache_dir()
    npz = folder / f"{safe(motion.scenario.name)}_{safe(rig.name)}_{key}.npz"
    hit = npz.is_file()
    t0 = time.perf_counter()
    counts = {}
    if hit:
        with np.load(npz) as z:
            hit = z["inputs"].shape == inputs.shape and np.array_equal(z["inputs"], inputs)
            counts = {k: int(z[k]) for k in ("solves", "failures", "unfinished") if k in z}
    if not hit:
        poses, counts = solve(motion, cfg, rig.platform, progress=progress)
        write_poses(npz, poses, inputs, motion.dt_s, key=key, scenario=motion.scenario.name, platform=rig.name,
                    **counts)
    solve_s = 0.0 if hit else time.perf_counter() - t0
    pc = PrecomputedConfig(poses=str(npz.resolve()), g_mps2=cfg.g_mps2)
    yml = npz.with_suffix(".yaml")
    text = (f"# fly --washout optimal: {motion.scenario.name} on {rig.name}, solved ahead (flight/optimal.py)\n"
            f"algorithm: precomputed\nposes: {npz.resolve()}\ng_mps2: {cfg.g_mps2!r}\n")
    if not yml.is_file() or yml.read_text() != text:
        tmp = yml.with_name(yml.name + ".tmp")
        tmp.write_text(text)
        tmp.replace(yml)
    return Prepared(motion, pc, yml, hit, solve_s, key, counts)


__all__ = ["KNOWN_KINDS", "Prepared", "cache_dir", "cache_key", "flight_inputs", "prepare", "record_known",
           "refuse_live", "solve"]
