"""JSBSim flight dynamics source: a scripted scenario -> aircraft motion in SI, per FDM step.

Emits, per step, the specific force at the pilot's eyepoint in body axes
(``f_pilot_body_mps2``, x fwd, y right, z down, gravity included: at rest
f_z = -9.81), inertial body rates (what the vestibular system senses), angular
accelerations, Euler attitude, weight-on-wheels and sim time.

JSBSim's a-pilot lags one frame behind rates and attitude (shared/reference/jsbsim.md):
the source pairs the forces read after step k with the rates and attitude read after
step k-1 and stamps the sample with step k-1's time, so every field of a sample
describes the same instant (at the cost of one frame, 8.3 ms at 120 Hz). The first
``settle_s`` after run_ic (a ~-1 g artefact on the ground) is run but not emitted.

Console output is silenced; unknown aircraft, missing or malformed scripts and unknown
properties raise :class:`ScenarioError` (never a silent 0.0).
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from motioncue.config import aircraft_dir
from motioncue.errors import ScenarioError

FT2M = 0.3048

PROPS = {
    "fx": "accelerations/a-pilot-x-ft_sec2",
    "fy": "accelerations/a-pilot-y-ft_sec2",
    "fz": "accelerations/a-pilot-z-ft_sec2",
    "p": "velocities/pi-rad_sec",
    "q": "velocities/qi-rad_sec",
    "r": "velocities/ri-rad_sec",
    "pd": "accelerations/pdot-rad_sec2",
    "qd": "accelerations/qdot-rad_sec2",
    "rd": "accelerations/rdot-rad_sec2",
    "phi": "attitude/phi-rad",
    "theta": "attitude/theta-rad",
    "psi": "attitude/psi-rad",
    "wow": "gear/wow",
    "t": "simulation/sim-time-sec",
    "h_agl": "position/h-agl-ft",
    "vc": "velocities/vc-kts",
}

#: the FDM's step (s): JSBSim runs the scenarios at 120 Hz; every stage that needs the rate uses this
FDM_DT_S = 1.0 / 120.0
FDM_RATE_HZ = 120.0


def _import_jsbsim():
    import jsbsim

    try:
        jsbsim.set_logger(jsbsim.DefaultLogger(jsbsim.LogLevel.ERROR))
    except AttributeError:  # older bindings
        pass
    return jsbsim


@dataclass(frozen=True)
class Scenario:
    """A runnable scenario: name, JSBSim script, description, and where it comes from (motioncue or jsbsim)."""
    name: str
    script: Path
    description: str
    source: str   # "motioncue" or "jsbsim"


def _describe(path: Path) -> str:
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError):
        return "(unreadable script)"
    name = root.get("name") or ""
    if not name:
        d = root.find("description")
        name = " ".join((d.text or "").split())[:100] if d is not None else ""
    return name or path.stem


def project_scripts_dir() -> Path:
    """The shipped aircraft/scripts folder."""
    return aircraft_dir() / "scripts"


def jsbsim_root() -> Path:
    """JSBSim's own data folder (aircraft, engines, scripts)."""
    return Path(_import_jsbsim().get_default_root_dir())


def list_scenarios(include_jsbsim: bool = True) -> list[Scenario]:
    """The shipped scenarios, and JSBSim's scripts too when ``include_jsbsim``."""
    out = [Scenario(p.stem, p, _describe(p), "motioncue") for p in sorted(project_scripts_dir().glob("*.xml"))]
    if include_jsbsim:
        names = {s.name for s in out}
        for p in sorted((jsbsim_root() / "scripts").glob("*.xml")):
            if p.stem not in names:
                out.append(Scenario(p.stem, p, _describe(p), "jsbsim"))
    return out


DEFAULT_SCENARIO = "c172_takeoff"


def resolve_scenario(name_or_path: str | None) -> Scenario:
    """A project scenario name, a JSBSim shipped script name, or a path to a script file."""
    name = name_or_path or DEFAULT_SCENARIO
    p = Path(name)
    if p.suffix == ".xml" or os.sep in name:
        if not p.is_file():
            raise ScenarioError(f"scenario script not found: {p}")
        return Scenario(p.stem, p.resolve(), _describe(p), "file")
    for base, src in ((project_scripts_dir(), "motioncue"), (jsbsim_root() / "scripts", "jsbsim")):
        cand = base / f"{name}.xml"
        if cand.is_file():
            return Scenario(name, cand, _describe(cand), src)
    known = [s.name for s in list_scenarios(include_jsbsim=False)]
    raise ScenarioError(f"unknown scenario {name!r}: motioncue scenarios are {', '.join(known)} "
                        "(JSBSim's shipped scripts and script paths work too; see 'motioncue scenarios')")


def _overlay_aircraft_dir() -> str:
    """A temporary aircraft folder: JSBSim's aircraft with the project's overlay files on top."""
    root = jsbsim_root() / "aircraft"
    overlay = aircraft_dir()
    tmp = Path(tempfile.mkdtemp(prefix="motioncue-aircraft-"))
    for d in root.iterdir():
        od = overlay / d.name
        if d.is_dir() and od.is_dir():
            (tmp / d.name).mkdir()
            for f in d.iterdir():
                (tmp / d.name / f.name).symlink_to(f)
            for f in od.iterdir():
                link = tmp / d.name / f.name
                if link.is_symlink():
                    link.unlink()
                link.symlink_to(f.resolve())
        else:
            (tmp / d.name).symlink_to(d)
    return str(tmp)


class AircraftState:
    """One FDM sample, SI, reused between steps (no per-step allocation)."""

    __slots__ = ("t_s", "f_pilot_body_mps2", "omega_body_rad_s", "omega_dot_body_rad_s2", "euler_rad",
                 "on_ground", "h_agl_m", "vc_mps")

    def __init__(self):
        self.t_s = 0.0
        self.f_pilot_body_mps2 = np.zeros(3)
        self.omega_body_rad_s = np.zeros(3)
        self.omega_dot_body_rad_s2 = np.zeros(3)
        self.euler_rad = np.zeros(3)
        self.on_ground = False
        self.h_agl_m = 0.0
        self.vc_mps = 0.0

    def copy(self) -> "AircraftState":
        """An independent copy (arrays copied)."""
        s = AircraftState()
        s.t_s, s.on_ground, s.h_agl_m, s.vc_mps = self.t_s, self.on_ground, self.h_agl_m, self.vc_mps
        for k in ("f_pilot_body_mps2", "omega_body_rad_s", "omega_dot_body_rad_s2", "euler_rad"):
            getattr(s, k)[:] = getattr(self, k)
        return s


class FlightDynamics:
    """Transport-free FDM stage: ``reset()`` then ``step()`` until it returns None."""

    def __init__(self, scenario: Scenario | str | None = None, settle_s: float = 0.05, dt_s: float | None = None):
        self.scenario = scenario if isinstance(scenario, Scenario) else resolve_scenario(scenario)
        self.settle_s = float(settle_s)
        self.dt_override = dt_s
        self.fdm = None
        self._tmp_aircraft: str | None = None
        self.state = AircraftState()
        self.dt_s = FDM_DT_S
        self.end_time_s = float("inf")

    def close(self) -> None:
        """Release JSBSim and delete the temporary aircraft overlay folder."""
        self.fdm = None
        if self._tmp_aircraft:
            shutil.rmtree(self._tmp_aircraft, ignore_errors=True)
            self._tmp_aircraft = None

    def __del__(self):  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass

    def _node(self, prop: str):
        pm = self.fdm.get_property_manager()
        if not pm.hasNode(prop):
            raise ScenarioError(f"JSBSim property {prop!r} does not exist for aircraft of scenario {self.scenario.name!r}")
        return pm.get_node(prop)

    def reset(self) -> None:
        """(Re)load the scenario's script in a fresh, silenced JSBSim and run its initial settle."""
        jsbsim = _import_jsbsim()
        self.close()
        root = str(jsbsim_root())
        fdm = jsbsim.FGFDMExec(root)
        fdm.set_debug_level(0)
        self._tmp_aircraft = _overlay_aircraft_dir()
        fdm.set_aircraft_path(self._tmp_aircraft)
        script = self.scenario.script
        try:
            text = script.read_text()
        except OSError as exc:
            raise ScenarioError(f"cannot read scenario script {script}: {exc}") from None
        try:
            ET.fromstring(text)
        except ET.ParseError as exc:
            raise ScenarioError(f"malformed scenario script {script}: {exc}") from None
        m = re.search(r'<use\s+aircraft="([^"]+)"', text)
        if m and not (Path(self._tmp_aircraft) / m.group(1)).exists():
            raise ScenarioError(f"scenario {self.scenario.name!r} ({script}): unknown aircraft {m.group(1)!r}")
        try:
            kw = {"delta_t": self.dt_override} if self.dt_override else {}
            ok = fdm.load_script(str(script), **kw)
        except FileNotFoundError:
            raise ScenarioError(f"scenario script not found: {script}") from None
        except jsbsim.BaseError as exc:
            raise ScenarioError(f"JSBSim refused scenario {self.scenario.name!r} ({script}): {exc}") from None
        if not ok:
            raise ScenarioError(f"JSBSim could not load scenario {self.scenario.name!r} ({script}): bad aircraft or initialisation file")
        self.fdm = fdm
        self.nodes = {k: self._node(v) for k, v in PROPS.items()}
        try:
            fdm.run_ic()
        except jsbsim.BaseError as exc:
            raise ScenarioError(f"JSBSim initial conditions failed for {self.scenario.name!r}: {exc}") from None
        self.dt_s = float(fdm.get_delta_t())
        root_el = ET.fromstring(text).find("run")
        self.end_time_s = float(root_el.get("end")) if root_el is not None and root_el.get("end") else float("inf")
        self._prev = np.zeros(10)
        self._have_prev = False
        self._done = False
        # settle: run (not emit) the first settle_s, keep the last rates/attitude for pairing
        t0 = fdm.get_sim_time()
        while fdm.get_sim_time() - t0 < self.settle_s - 1e-9:
            if not fdm.run():
                raise ScenarioError(f"scenario {self.scenario.name!r} ended during its first {self.settle_s} s")
        self._read_prev()

    def _read_prev(self) -> None:
        n = self.nodes
        p = self._prev
        p[0], p[1], p[2] = n["p"].get_double_value(), n["q"].get_double_value(), n["r"].get_double_value()
        p[3], p[4], p[5] = n["pd"].get_double_value(), n["qd"].get_double_value(), n["rd"].get_double_value()
        p[6], p[7], p[8] = n["phi"].get_double_value(), n["theta"].get_double_value(), n["psi"].get_double_value()
        p[9] = n["t"].get_double_value()
        self._wow_prev = n["wow"].get_double_value() > 0.5
        self._h_prev = n["h_agl"].get_double_value() * FT2M
        self._vc_prev = n["vc"].get_double_value() * 0.514444

    def step(self) -> AircraftState | None:
        """Advance one FDM step; returns the time-aligned sample, or None at the end."""
        if self.fdm is None:
            raise ScenarioError("FlightDynamics.step() before reset()")
        if self._done:
            return None
        if not self.fdm.run() or self.fdm.get_sim_time() > self.end_time_s + 1e-9:
            self._done = True
            return None
        n, s, p = self.nodes, self.state, self._prev
        f = s.f_pilot_body_mps2
        f[0] = n["fx"].get_double_value() * FT2M
        f[1] = n["fy"].get_double_value() * FT2M
        f[2] = n["fz"].get_double_value() * FT2M
        s.omega_body_rad_s[:] = p[0:3]
        s.omega_dot_body_rad_s2[:] = p[3:6]
        s.euler_rad[:] = p[6:9]
        s.t_s = p[9] - self.settle_s
        s.on_ground = self._wow_prev
        s.h_agl_m = self._h_prev
        s.vc_mps = self._vc_prev
        self._read_prev()
        return s
