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

With ``effect_inputs=True`` each sample also carries :class:`EffectInputs`, what the motion
effects (:mod:`motioncue.cueing.effects`) need: ground speed, sink rate, dynamic pressure,
angle of attack and the aircraft's stall angle, flap / spoiler / speedbrake / gear positions,
engine speed, and per gear (nose, left main, right main) weight-on-wheels and compression
velocity (:data:`EFFECT_PROPS`, :data:`GEAR_PROPS`). They are read with the rates and attitude,
so they describe the sample's instant too.

Console output is silenced, and the aircraft definition's own network sockets and output files
(JSBSim's c172x listens on TCP port 1137 on every interface) are removed from the copy that is
loaded, and so is the script's file output (its ``<output>`` files, its ``<set>`` of an output's
rate or of the state file: c1723 sets ``simulation/output/log_rate_hz`` of the c172x output that is
gone). A script that cannot fly is refused when it is named (:func:`resolve_scenario`: not a
``<runscript>``, unknown aircraft or initialisation file, a property this JSBSim lacks such as
``simulation/do_simplex_trim``) or loaded (:meth:`FlightDynamics.load`: every property its events
set or read exists), before anything moves, with a :class:`ScenarioError` naming the script and
what it lacks; unknown properties are never read as a silent 0.0.
"""

from __future__ import annotations

import math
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

#: the properties a sample takes from the step before its specific force (the rates, accelerations, attitude and
#: time JSBSim reports at the start of the step whose end the force is measured at), in FlightDynamics._prev order
_PREV_PROPS = ("p", "q", "r", "pd", "qd", "rd", "phi", "theta", "psi", "t", "wow", "h_agl", "vc")

#: what the motion effects read (SI after conversion), every one checked with hasNode on load.
#: c172x and 737 (the shipped scenarios' aircraft) have all of them (tests/cueing/test_fdm.py),
#: except the engine speed: a piston engine has engine-rpm, a turbine n2; the FDM reads the one
#: the aircraft has (:data:`ENGINE_PROPS`) and reports 0 for the other.
EFFECT_PROPS = {
    "vg": "velocities/vg-fps",                 # ground speed
    "hdot": "velocities/h-dot-fps",            # climb rate (sink rate = -hdot)
    "vc": "velocities/vc-kts",                 # calibrated airspeed
    "qbar": "aero/qbar-psf",                   # dynamic pressure
    "alpha": "aero/alpha-rad",                 # angle of attack
    "alpha_max": "aero/alpha-max-rad",         # the aircraft's stall angle (<alphalimits>; 0 if it defines none)
    "flap": "fcs/flap-pos-norm",
    "spoiler": "fcs/spoiler-pos-norm",         # ground spoilers (737)
    "speedbrake": "fcs/speedbrake-pos-norm",   # flight spoilers / speedbrake handle (737)
    "gear_pos": "gear/gear-pos-norm",          # 0 up, 1 down (fixed gear: 1)
    "n_gear": "gear/num-units",
}
#: engine speed of engine 0: piston rpm or turbine N2 (%)
ENGINE_PROPS = {"engine_rpm": "propulsion/engine[0]/engine-rpm", "engine_n2": "propulsion/engine[0]/n2"}
#: per gear unit i (``{i}`` replaced): weight on wheels, compression velocity (ft/s, > 0 compressing), location
GEAR_PROPS = {"wow": "gear/unit[{i}]/WOW", "cv": "gear/unit[{i}]/compression-velocity-fps",
              "x": "gear/unit[{i}]/x-position", "y": "gear/unit[{i}]/y-position"}
#: the gear slots of EffectInputs, in order
GEAR_SLOTS = ("nose", "left_main", "right_main")
KTS2MPS = 0.514444
PSF2PA = 47.880259

from motioncue.cueing import FDM_DT_S  # noqa: E402 - the FDM's step (s), 120 Hz: defined light, for the CLI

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
    """A runnable scenario: name, JSBSim script, description, where it comes from (motioncue, jsbsim,
    file), and the script's aircraft and duration (s; ``run`` end minus start) when known."""
    name: str
    script: Path
    description: str
    source: str   # "motioncue", "jsbsim" or "file"
    aircraft: str = ""
    duration_s: float = math.nan


#: properties some of JSBSim's own scripts set that the ``jsbsim`` Python package does not have,
#: with why: a script using one is refused when it is named (JSBSim would raise mid-flight)
UNSUPPORTED_PROPERTIES = {
    "simulation/do_simplex_trim": "the jsbsim Python package is built without the simplex trimmer (its classic "
                                  "trim is simulation/do_simple_trim; 737_cruise_steady_turn flies this turn with it)",
}

#: script ``<set>`` targets that only drive JSBSim's file output: an ``<output>``'s rate or switch (the
#: aircraft's outputs are removed, :func:`_without_io`, and so are the script's), the forced output
#: and the state file (written to the working folder). The loaded copy of the script has none of them.
_IO_SET = re.compile(r"simulation/(output(\[\d+\])?/[\w-]+|force-output|write-state-file)")
#: a property path in a condition (``velocities/vc-kts >= 51``), optionally negated
_PROP_TOKEN = re.compile(r"-?([A-Za-z_][\w-]*(\[\d+\])?(/[\w-]+(\[\d+\])?)+)")


def _parse_script(path: Path) -> ET.Element:
    """The script's root element; ScenarioError naming the file when it cannot be read or parsed."""
    try:
        return ET.parse(path).getroot()
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario script {path}: {exc}") from None
    except ET.ParseError as exc:
        raise ScenarioError(f"malformed scenario script {path}: {exc}") from None


def _describe(root: ET.Element, path: Path) -> str:
    name = root.get("name") or ""
    if not name:
        d = root.find("description")
        name = " ".join((d.text or "").split())[:100] if d is not None else ""
    return name or path.stem


def _duration_s(root: ET.Element) -> float:
    run = root.find("run")
    try:
        return float(run.get("end")) - float(run.get("start") or 0.0)
    except (AttributeError, TypeError, ValueError):
        return math.nan


def _script_refs(root: ET.Element) -> list[tuple[str, str, str]]:
    """(property, event name, "sets" or "reads") for every property the script's events set or read.

    The ``<run>``'s own ``<property>`` children declare properties (JSBSim creates them) and are not
    listed, nor are the ``<notify>`` properties (only printed; the loaded copy has none).
    """
    out = []
    for ev in root.iter("event"):
        name = ev.get("name") or "(unnamed)"
        notified = {id(p) for n in ev.iter("notify") for p in n.iter("property")}
        out += [(st.get("name") or "", name, "sets") for st in ev.iter("set")]
        for c in ev.iter("condition"):
            out += [(m.group(1), name, "reads") for tok in (c.text or "").split() if (m := _PROP_TOKEN.fullmatch(tok))]
        out += [((pe.text or "").strip(), name, "reads") for pe in ev.iter("property") if id(pe) not in notified]
    return out


def _aircraft_file(aircraft: str, name: str) -> Path | None:
    """``aircraft/<aircraft>/<name>`` in the project's overlay or else JSBSim's data folder, if it exists."""
    for base in (aircraft_dir(), jsbsim_root() / "aircraft"):
        if (base / aircraft / name).is_file():
            return base / aircraft / name
    return None


def script_problem(root: ET.Element) -> str | None:
    """Why a parsed script cannot fly, found without loading JSBSim; None when nothing is found.

    Checks: a ``<runscript>`` (JSBSim's scripts folder also holds output directives and plot sets),
    an aircraft that JSBSim has, its initialisation file, a ``<run>``, and no
    :data:`UNSUPPORTED_PROPERTIES`. Loading checks more (:meth:`FlightDynamics.load`: every property
    the script's events set or read exists); the two agree on JSBSim's own scripts (tests/cueing/test_fdm.py).
    """
    if root.tag != "runscript":
        return (f"not a flight script: its root element is <{root.tag}> (a JSBSim "
                f"{'output directive' if root.tag == 'output' else 'file of another kind'}), a script's is <runscript>")
    use = root.find("use")
    aircraft = use.get("aircraft") if use is not None else None
    if not aircraft:
        return "names no aircraft (<use aircraft=...> is missing)"
    if not (jsbsim_root() / "aircraft" / aircraft / f"{aircraft}.xml").is_file():
        return f"unknown aircraft {aircraft!r} (JSBSim has no aircraft/{aircraft}/{aircraft}.xml)"
    init = use.get("initialize")
    if not init:
        return "names no initialisation file (<use initialize=...> is missing)"
    init_file = init if init.endswith(".xml") else f"{init}.xml"
    if _aircraft_file(aircraft, init_file) is None:
        return f"initialisation file aircraft/{aircraft}/{init_file} not found (<use initialize={init!r}>)"
    if root.find("run") is None:
        return "has no <run> section"
    for prop, event, how in _script_refs(root):
        if prop in UNSUPPORTED_PROPERTIES:
            return f"event {event!r} {how} {prop}, which this JSBSim does not have: {UNSUPPORTED_PROPERTIES[prop]}"
    return None


def _scenario(name: str, path: Path, source: str) -> tuple[Scenario, str | None]:
    """The scenario of a script file, and why it cannot fly (None: nothing found statically)."""
    root = _parse_script(path)
    use = root.find("use")
    aircraft = (use.get("aircraft") or "") if use is not None else ""
    sc = Scenario(name, path, _describe(root, path), source, aircraft, _duration_s(root))
    return sc, script_problem(root)


def _refusal(sc: Scenario, problem: str) -> ScenarioError:
    return ScenarioError(f"scenario {sc.name!r} ({sc.script}) cannot fly: {problem}")


def project_scripts_dir() -> Path:
    """The shipped aircraft/scripts folder."""
    return aircraft_dir() / "scripts"


def jsbsim_root() -> Path:
    """JSBSim's own data folder (aircraft, engines, scripts)."""
    return Path(_import_jsbsim().get_default_root_dir())


def _all_scenarios(include_jsbsim: bool) -> list[tuple[Scenario, str | None]]:
    files = [(p, "motioncue") for p in sorted(project_scripts_dir().glob("*.xml"))]
    if include_jsbsim:
        names = {p.stem for p, _ in files}
        files += [(p, "jsbsim") for p in sorted((jsbsim_root() / "scripts").glob("*.xml")) if p.stem not in names]
    out = []
    for p, src in files:
        try:
            out.append(_scenario(p.stem, p, src))
        except ScenarioError as exc:                 # unreadable or malformed
            out.append((Scenario(p.stem, p, "(unreadable script)", src), str(exc)))
    return out


def list_scenarios(include_jsbsim: bool = True) -> list[Scenario]:
    """The shipped scenarios, and JSBSim's scripts too when ``include_jsbsim``: only those that can fly.

    A script :func:`script_problem` finds fault with is left out (:func:`refused_scenarios` says why).
    """
    return [sc for sc, problem in _all_scenarios(include_jsbsim) if problem is None]


def refused_scenarios(include_jsbsim: bool = True) -> list[tuple[Scenario, str]]:
    """The scripts :func:`list_scenarios` leaves out, each with why it cannot fly."""
    return [(sc, problem) for sc, problem in _all_scenarios(include_jsbsim) if problem is not None]


DEFAULT_SCENARIO = "c172_takeoff"


def resolve_scenario(name_or_path: str | None) -> Scenario:
    """A project scenario name, a JSBSim shipped script name, or a path to a script file.

    Raises ScenarioError for an unknown name, a missing or malformed file, and a script that
    cannot fly (:func:`script_problem`), naming the script and what it lacks.
    """
    name = name_or_path or DEFAULT_SCENARIO
    p = Path(name)
    found = None
    if p.suffix == ".xml" or os.sep in name:
        if not p.is_file():
            raise ScenarioError(f"scenario script not found: {p}")
        found = _scenario(p.stem, p.resolve(), "file")
    for base, src in ((project_scripts_dir(), "motioncue"), (jsbsim_root() / "scripts", "jsbsim")):
        cand = base / f"{name}.xml"
        if found is None and cand.is_file():
            found = _scenario(name, cand, src)
    if found is None:
        known = [s.name for s in list_scenarios(include_jsbsim=False)]
        raise ScenarioError(f"unknown scenario {name!r}: motioncue scenarios are {', '.join(known)} "
                            "(JSBSim's shipped scripts and script paths work too; see 'motioncue scenarios')")
    sc, problem = found
    if problem is not None:
        raise _refusal(sc, problem)
    return sc


def _without_script_io(root: ET.Element) -> list[str]:
    """Remove the script's file output from ``root`` (in place); what changed the script's effect, for a note.

    Gone: its ``<output>`` elements (CSV files in the working folder), every ``<set>`` of an
    :data:`_IO_SET` property (an output's rate, the state file; the output it sets may be one
    :func:`_without_io` removed, and JSBSim would raise mid-flight) and the ``<notify>`` properties
    (console lines, silenced anyway; an unknown one would raise when its event fires).
    """
    dropped = []
    for out in root.findall("output"):
        root.remove(out)
        dropped.append(f"<output name={out.get('name')!r}>")
    for ev in root.iter("event"):
        for st in ev.findall("set"):
            if _IO_SET.fullmatch(st.get("name") or ""):
                ev.remove(st)
                dropped.append(f"<set name={st.get('name')!r}> in event {ev.get('name')!r}")
        for n in ev.iter("notify"):
            for pe in n.findall("property"):
                n.remove(pe)
    return dropped


# Top-level elements of an aircraft definition that open network sockets or write files: JSBSim's
# c172x listens on TCP port 1137 on every interface and sends to localhost:1138/1140, the 737
# listens on 5137 and 5139 (an input port per loaded aircraft; a second concurrent FDM prints
# "Could not bind"). The overlay copy of the aircraft a scenario uses has none of them.
_IO_ELEMENTS = ("input", "output")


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


def _without_io(overlay_dir: str, aircraft: str) -> None:
    """Replace the overlay's ``aircraft/aircraft.xml`` by a copy without top-level input and output.

    Only the definition's own ``<input port=...>`` and ``<output ...>`` children of ``fdm_config``
    go (sockets, CSV files); the components' ``<input>``/``<output>`` properties are nested
    deeper and stay. A folder that was a symlink to JSBSim's becomes a folder of symlinks first.
    """
    folder = Path(overlay_dir) / aircraft
    src = folder / f"{aircraft}.xml"
    if not src.exists():
        return                                   # JSBSim reports the missing definition itself
    try:
        tree = ET.parse(src)
    except ET.ParseError as exc:
        raise ScenarioError(f"malformed aircraft definition {src.resolve()}: {exc}") from None
    root = tree.getroot()
    io = [el for el in root if el.tag in _IO_ELEMENTS]
    if not io:
        return
    for el in io:
        root.remove(el)
    if folder.is_symlink():
        target = folder.resolve()
        folder.unlink()
        folder.mkdir()
        for f in target.iterdir():
            (folder / f.name).symlink_to(f)
    (folder / src.name).unlink()
    tree.write(folder / src.name, encoding="utf-8", xml_declaration=True)


def check_scenario(scenario: Scenario | str | None) -> Scenario:
    """Load ``scenario`` in JSBSim and check it (:meth:`FlightDynamics.load`) without flying; the scenario.

    About 10 ms for JSBSim's scripts: what ``motioncue up`` does before anything starts.
    """
    f = FlightDynamics(scenario)
    try:
        f.load()
    finally:
        f.close()
    return f.scenario


class EffectInputs:
    """What the motion effects need from the FDM at one sample, SI (:mod:`motioncue.cueing.effects`).

    Attributes
    ----------
    ground_speed_mps : float
        Ground speed (m/s).
    sink_rate_mps : float
        Descent rate (m/s, > 0 descending).
    vc_mps : float
        Calibrated airspeed (m/s).
    qbar_pa : float
        Dynamic pressure (Pa).
    alpha_rad : float
        Angle of attack (rad).
    alpha_stall_rad : float
        The aircraft's stall angle of attack (JSBSim ``aero/alpha-max-rad``), 0 if it defines none.
    flap_pos_norm, spoiler_pos_norm, speedbrake_pos_norm, gear_pos_norm : float
        Surface and gear positions, 0 retracted .. 1 fully extended (gear: 1 down).
    engine_rpm : float
        Engine 0 crankshaft speed (rev/min; piston engines, else 0).
    engine_n2_pct : float
        Engine 0 N2 (% ; turbines, else 0).
    gear_wow : (3,) bool array
        Weight on wheels of the nose, left-main and right-main gear (:data:`GEAR_SLOTS`).
    gear_compression_velocity_mps : (3,) array
        Their compression velocities (m/s, > 0 compressing).
    """

    __slots__ = ("ground_speed_mps", "sink_rate_mps", "vc_mps", "qbar_pa", "alpha_rad", "alpha_stall_rad",
                 "flap_pos_norm", "spoiler_pos_norm", "speedbrake_pos_norm", "gear_pos_norm", "engine_rpm",
                 "engine_n2_pct", "gear_wow", "gear_compression_velocity_mps")
    #: the scalar fields in wire order (then gear_wow, then gear_compression_velocity_mps)
    SCALARS = __slots__[:12]
    SIZE = 18

    def __init__(self):
        for k in self.SCALARS:
            setattr(self, k, 0.0)
        self.gear_wow = np.zeros(3, bool)
        self.gear_compression_velocity_mps = np.zeros(3)

    def to_array(self, out: np.ndarray | None = None) -> np.ndarray:
        """The 18 numbers in wire order (docs/wire-format.md, EFFECT_INPUTS); wow as 1.0 / 0.0."""
        a = np.empty(self.SIZE) if out is None else out
        for i, k in enumerate(self.SCALARS):
            a[i] = getattr(self, k)
        a[12:15] = self.gear_wow
        a[15:18] = self.gear_compression_velocity_mps
        return a

    @classmethod
    def from_array(cls, a) -> "EffectInputs":
        """The inputs of 18 numbers in wire order (wow: > 0.5 is on the ground)."""
        a = np.asarray(a, float)
        if a.shape != (cls.SIZE,):
            raise ValueError(f"EffectInputs.from_array needs {cls.SIZE} numbers, got shape {a.shape}")
        e = cls()
        for i, k in enumerate(cls.SCALARS):
            setattr(e, k, float(a[i]))
        e.gear_wow[:] = a[12:15] > 0.5
        e.gear_compression_velocity_mps[:] = a[15:18]
        return e

    def copy(self) -> "EffectInputs":
        """An independent copy."""
        return EffectInputs.from_array(self.to_array())


class AircraftState:
    """One FDM sample, SI, reused between steps (no per-step allocation).

    ``effects`` is the sample's :class:`EffectInputs` when the source reads them, else None.
    ``forecast`` is the aircraft's look-ahead from this sample (:class:`motioncue.cueing.lookahead.Lookahead`:
    rows of the next samples' ``f_pilot_body_mps2`` and ``omega_body_rad_s``, never changed once made) on
    the samples a source with a look-ahead forecasts from, else None.
    """

    __slots__ = ("t_s", "f_pilot_body_mps2", "omega_body_rad_s", "omega_dot_body_rad_s2", "euler_rad",
                 "on_ground", "h_agl_m", "vc_mps", "effects", "forecast")

    def __init__(self):
        self.t_s = 0.0
        self.f_pilot_body_mps2 = np.zeros(3)
        self.omega_body_rad_s = np.zeros(3)
        self.omega_dot_body_rad_s2 = np.zeros(3)
        self.euler_rad = np.zeros(3)
        self.on_ground = False
        self.h_agl_m = 0.0
        self.vc_mps = 0.0
        self.effects: EffectInputs | None = None
        self.forecast: np.ndarray | None = None

    def copy(self) -> "AircraftState":
        """An independent copy (arrays copied)."""
        s = AircraftState()
        s.t_s, s.on_ground, s.h_agl_m, s.vc_mps = self.t_s, self.on_ground, self.h_agl_m, self.vc_mps
        for k in ("f_pilot_body_mps2", "omega_body_rad_s", "omega_dot_body_rad_s2", "euler_rad"):
            getattr(s, k)[:] = getattr(self, k)
        s.effects = None if self.effects is None else self.effects.copy()
        s.forecast = self.forecast
        return s


class FlightDynamics:
    """Transport-free FDM stage: ``reset()`` then ``step()`` until it returns None.

    Parameters
    ----------
    scenario : Scenario or str, optional
        The scenario (default: the default scenario).
    settle_s : float
        Run but do not emit the first ``settle_s`` (s) after run_ic.
    dt_s : float, optional
        Override the script's step (s).
    effect_inputs : bool
        Also read :class:`EffectInputs` every step (``state.effects``); off, nothing extra is read.
    output_directive : path, optional
        A JSBSim ``<output>`` file loaded before the initial conditions, e.g. a ``type="FLIGHTGEAR"``
        output that makes this flight send FlightGear's native FDM packets (a stand-in simulator:
        examples/jsbsim_flightgear_sender.py). The aircraft's own outputs stay removed.
    lookahead : Lookahead, optional
        Forecast the aircraft from its current state on every ``lookahead.every``-th sample
        (``state.forecast``; :mod:`motioncue.cueing.lookahead`).
    """

    def __init__(self, scenario: Scenario | str | None = None, settle_s: float = 0.05, dt_s: float | None = None,
                 effect_inputs: bool = False, output_directive: str | None = None, lookahead=None):
        self.lookahead = lookahead
        self.scenario = scenario if isinstance(scenario, Scenario) else resolve_scenario(scenario)
        self.effect_inputs = bool(effect_inputs)
        self.settle_s = float(settle_s)
        self.dt_override = dt_s
        self.output_directive = None if output_directive is None else str(Path(output_directive).resolve())
        self.fdm = None
        self._tmp_aircraft: str | None = None
        self.ignored: list[str] = []
        self.state = AircraftState()
        self.dt_s = FDM_DT_S
        self.end_time_s = float("inf")

    def close(self) -> None:
        """Release JSBSim and delete the temporary aircraft overlay folder."""
        self.fdm = None
        if getattr(self, "lookahead", None) is not None:
            self.lookahead.close()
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

    def load(self):
        """Load the scenario's script in a fresh, silenced JSBSim and check it; nothing is run.

        The copy JSBSim loads has no file output (:func:`_without_script_io`; what it dropped is in
        ``self.ignored``, one line each), and every property the script's events set or read must
        exist (hasNode), so a script that cannot fly is refused here, not mid-flight. Returns
        (the FGFDMExec, the script's root element). Raises ScenarioError naming the script.
        """
        jsbsim = _import_jsbsim()
        self.close()
        sc, script = self.scenario, self.scenario.script
        root = _parse_script(script)
        problem = script_problem(root)
        if problem is not None:
            raise _refusal(sc, problem)
        fdm = jsbsim.FGFDMExec(str(jsbsim_root()))
        fdm.set_debug_level(0)
        self._tmp_aircraft = _overlay_aircraft_dir()
        fdm.set_aircraft_path(self._tmp_aircraft)
        _without_io(self._tmp_aircraft, root.find("use").get("aircraft"))
        self.ignored = _without_script_io(root)
        loaded = Path(self._tmp_aircraft) / f"_script_{script.stem}.xml"   # JSBSim finds aircraft and IC by path, not by the script's folder
        ET.ElementTree(root).write(loaded, encoding="utf-8", xml_declaration=True)
        try:
            kw = {"delta_t": self.dt_override} if self.dt_override else {}
            ok = fdm.load_script(str(loaded), **kw)
        except jsbsim.BaseError as exc:
            raise ScenarioError(f"JSBSim refused scenario {sc.name!r} ({script}): {exc}") from None
        if not ok:
            raise ScenarioError(f"JSBSim could not load scenario {sc.name!r} ({script}): bad aircraft or initialisation file")
        pm = fdm.get_property_manager()
        for prop, event, how in _script_refs(root):
            if not pm.hasNode(prop):
                raise _refusal(sc, f"event {event!r} {how} {prop!r}, a property JSBSim does not have for aircraft "
                                   f"{root.find('use').get('aircraft')!r}")
        return fdm, root

    def reset(self) -> None:
        """(Re)load the scenario (:meth:`load`), run its initial conditions and its initial settle."""
        jsbsim = _import_jsbsim()
        fdm, root = self.load()
        self.fdm = fdm
        self._jsbsim_error = jsbsim.BaseError
        if self.output_directive is not None and not fdm.set_output_directive(self.output_directive):
            raise ScenarioError(f"JSBSim refused the output directive {self.output_directive}")
        self.nodes = {k: self._node(v) for k, v in PROPS.items()}
        self._get_f = tuple(self.nodes[k].get_double_value for k in ("fx", "fy", "fz"))
        self._get_prev = tuple(self.nodes[k].get_double_value for k in _PREV_PROPS)
        if self.effect_inputs:
            self._setup_effect_nodes()
        try:
            fdm.run_ic()
        except jsbsim.BaseError as exc:
            raise ScenarioError(f"JSBSim initial conditions failed for {self.scenario.name!r}: {exc}") from None
        self.dt_s = float(fdm.get_delta_t())
        run = root.find("run")
        self.end_time_s = float(run.get("end")) if run.get("end") else float("inf")
        self._prev = [0.0] * len(_PREV_PROPS)
        self._have_prev = False
        self._done = False
        # settle: run (not emit) the first settle_s, keep the last rates/attitude for pairing
        t0 = fdm.get_sim_time()
        while fdm.get_sim_time() - t0 < self.settle_s - 1e-9:
            if not self._run():
                raise ScenarioError(f"scenario {self.scenario.name!r} ended during its first {self.settle_s} s")
        self._read_prev()
        self._n = 0
        if self.lookahead is not None:
            self.lookahead.attach(fdm, self._tmp_aircraft, root.find("use").get("aircraft"))

    def _run(self) -> bool:
        """One JSBSim step; a JSBSim error (a failed trim, ...) becomes a ScenarioError naming the scenario."""
        try:
            return self.fdm.run()
        except self._jsbsim_error as exc:
            raise ScenarioError(f"JSBSim failed in scenario {self.scenario.name!r} ({self.scenario.script}) at "
                                f"t = {self.fdm.get_sim_time():.2f} s: {exc}") from None

    def _read_prev(self) -> None:
        """The properties a sample takes from the step before (:data:`_PREV_PROPS`, as read), kept in a list."""
        self._prev = [g() for g in self._get_prev]
        if self.effect_inputs:
            self._read_effects(self._eff_prev)

    def _setup_effect_nodes(self) -> None:
        """Resolve the effect inputs' properties (each checked with hasNode) and the gear slots."""
        pm = self.fdm.get_property_manager()
        self.eff_nodes = {k: self._node(v) for k, v in EFFECT_PROPS.items()}
        engine = {k: pm.get_node(v) for k, v in ENGINE_PROPS.items() if pm.hasNode(v)}
        if not engine:
            raise ScenarioError(f"JSBSim properties {' / '.join(ENGINE_PROPS.values())} (engine speed for the motion "
                                f"effects): neither exists for the aircraft of scenario {self.scenario.name!r}")
        self.eng_nodes = engine
        self.gear_slots = self._gear_slots(pm)
        self._eff_prev = EffectInputs()
        self.state.effects = EffectInputs()

    def _gear_slots(self, pm) -> list[list[tuple]]:
        """Gear units grouped into the slots nose, left main, right main.

        Wheel units are those that have every property of :data:`GEAR_PROPS` (JSBSim binds none
        for STRUCTURE contact points). The nose slot holds the unit nearest the centre line
        (the most forward on a tie), the left/right main slots every other unit left (y < 0)
        or right (y > 0) of it. A slot's weight on wheels is any of its units', its
        compression velocity the largest. Tricycle gear assumed (c172x, 737): a tail wheel
        would sit in the nose slot.
        """
        units = []
        n = int(self.eff_nodes["n_gear"].get_double_value())
        for i in range(n):
            names = {k: v.format(i=i) for k, v in GEAR_PROPS.items()}
            if all(pm.hasNode(p) for p in names.values()):
                nodes = {k: pm.get_node(p) for k, p in names.items()}
                units.append((nodes["x"].get_double_value(), nodes["y"].get_double_value(), nodes))
        if len(units) < 3:
            raise ScenarioError(f"the aircraft of scenario {self.scenario.name!r} has {len(units)} wheel units with "
                                f"{', '.join(GEAR_PROPS.values())}; the motion effects need a nose and two main gears")
        nose = min(range(len(units)), key=lambda j: (abs(units[j][1]), units[j][0]))
        rest = [u for j, u in enumerate(units) if j != nose]
        left = [(u[2]["wow"], u[2]["cv"]) for u in rest if u[1] < 0]
        right = [(u[2]["wow"], u[2]["cv"]) for u in rest if u[1] > 0]
        if not left or not right:
            raise ScenarioError(f"the aircraft of scenario {self.scenario.name!r}: no main gear on "
                                f"{'the left' if not left else 'the right'} (gear/unit[*]/y-position)")
        return [[(units[nose][2]["wow"], units[nose][2]["cv"])], left, right]

    def _read_effects(self, e: EffectInputs) -> None:
        n = self.eff_nodes
        e.ground_speed_mps = n["vg"].get_double_value() * FT2M
        e.sink_rate_mps = -n["hdot"].get_double_value() * FT2M
        e.vc_mps = n["vc"].get_double_value() * KTS2MPS
        e.qbar_pa = n["qbar"].get_double_value() * PSF2PA
        e.alpha_rad = n["alpha"].get_double_value()
        e.alpha_stall_rad = n["alpha_max"].get_double_value()
        e.flap_pos_norm = n["flap"].get_double_value()
        e.spoiler_pos_norm = n["spoiler"].get_double_value()
        e.speedbrake_pos_norm = n["speedbrake"].get_double_value()
        e.gear_pos_norm = n["gear_pos"].get_double_value()
        eng = self.eng_nodes
        e.engine_rpm = eng["engine_rpm"].get_double_value() if "engine_rpm" in eng else 0.0
        e.engine_n2_pct = eng["engine_n2"].get_double_value() if "engine_n2" in eng else 0.0
        for j, slot in enumerate(self.gear_slots):
            e.gear_wow[j] = any(w.get_double_value() > 0.5 for w, _ in slot)
            e.gear_compression_velocity_mps[j] = max(cv.get_double_value() for _, cv in slot) * FT2M

    def step(self) -> AircraftState | None:
        """Advance one FDM step; returns the time-aligned sample, or None at the end."""
        if self.fdm is None:
            raise ScenarioError("FlightDynamics.step() before reset()")
        if self._done:
            return None
        if not self._run() or self.fdm.get_sim_time() > self.end_time_s + 1e-9:
            self._done = True
            return None
        s, p = self.state, self._prev
        gx, gy, gz = self._get_f
        f = s.f_pilot_body_mps2
        f[0] = gx() * FT2M
        f[1] = gy() * FT2M
        f[2] = gz() * FT2M
        w, wd, e = s.omega_body_rad_s, s.omega_dot_body_rad_s2, s.euler_rad    # element stores: no slice objects
        w[0], w[1], w[2] = p[0], p[1], p[2]
        wd[0], wd[1], wd[2] = p[3], p[4], p[5]
        e[0], e[1], e[2] = p[6], p[7], p[8]
        s.t_s = p[9] - self.settle_s
        s.on_ground = p[10] > 0.5
        s.h_agl_m = p[11] * FT2M
        s.vc_mps = p[12] * 0.514444
        if self.effect_inputs:
            # the inputs of the previous read describe this sample's instant; swap the buffers
            s.effects, self._eff_prev = self._eff_prev, s.effects
        self._read_prev()
        if self.lookahead is not None:
            s.forecast = self.lookahead.forecast() if self._n % self.lookahead.every == 0 else None
        self._n += 1
        return s


class RecordedFlight:
    """A scenario's aircraft motion flown once by JSBSim, kept in memory and replayed.

    The aircraft does not depend on the platform, so every washout, platform and tuning
    candidate flying a scenario sees the same samples: ``evaluate`` and ``tune`` fly JSBSim once
    per scenario and replay it (the 737 costs about 0.5 s of CPU per simulated second, the rest
    of the chain a tenth of that). A replay has FlightDynamics' interface (``reset``, ``step``,
    ``close``, ``dt_s``, ``end_time_s``, ``scenario``, ``effect_inputs``) and gives the same
    samples bit for bit (tests/cueing/test_fdm_recording.py). ``step`` returns the stored
    samples themselves: read them, do not change them.

    Parameters
    ----------
    scenario : Scenario
        The scenario flown.
    states : list of AircraftState
        Its samples in order (independent copies).
    dt_s, end_time_s : float
        The FDM period and the script's end time (s).
    effect_inputs : bool
        Whether the samples carry :class:`EffectInputs`.
    """

    def __init__(self, scenario: Scenario, states: list, dt_s: float, end_time_s: float, effect_inputs: bool,
                 cropped_at_s: float | None = None):
        self.scenario = scenario
        self.states = states
        self.dt_s = float(dt_s)
        self.end_time_s = float(end_time_s)
        self.effect_inputs = bool(effect_inputs)
        self.cropped_at_s = cropped_at_s
        self._i = 0

    @classmethod
    def record(cls, scenario: Scenario | str | None = None, *, effect_inputs: bool = False,
               max_duration_s: float | None = None, lookahead=None) -> "RecordedFlight":
        """Fly ``scenario`` in JSBSim to its end (or to the first sample after ``max_duration_s``) and keep it
        (with the forecasts of ``lookahead``, if given: :class:`motioncue.cueing.lookahead.Lookahead`)."""
        return cls.from_source(FlightDynamics(scenario, effect_inputs=effect_inputs, lookahead=lookahead),
                               max_duration_s)

    @classmethod
    def from_source(cls, source, max_duration_s: float | None = None) -> "RecordedFlight":
        """Keep the samples of any source with FlightDynamics' interface (e.g. a replay), cropped like :meth:`record`."""
        states = []
        stop = math.inf if max_duration_s is None else float(max_duration_s)
        try:
            source.reset()
            while True:
                s = source.step()
                if s is None:
                    break
                states.append(s.copy())
                if s.t_s > stop + 1e-9:          # the sample a flight cropped there stops at is kept too
                    break
        finally:
            source.close()
        return cls(source.scenario, states, source.dt_s, source.end_time_s, bool(source.effect_inputs),
                   None if max_duration_s is None else stop)

    def covers(self, max_duration_s: float | None, effect_inputs: bool) -> bool:
        """Whether this recording replays a live flight cropped at ``max_duration_s`` (None: whole) exactly."""
        if effect_inputs and not self.effect_inputs:
            return False
        return self.cropped_at_s is None or (max_duration_s is not None and max_duration_s <= self.cropped_at_s)

    def reset(self) -> None:
        """Back to the first sample."""
        self._i = 0

    def step(self) -> AircraftState | None:
        """The next sample, or None at the end."""
        if self._i >= len(self.states):
            return None
        s = self.states[self._i]
        self._i += 1
        return s

    def close(self) -> None:
        """Nothing to release (FlightDynamics' interface)."""
