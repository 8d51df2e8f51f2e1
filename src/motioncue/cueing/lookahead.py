"""A causal look-ahead of the aircraft: its own flight model flown ahead from now, controls held.

The MPC washout's plan needs the aircraft's motion over its horizon; a live flight's future is
unknown. Where the source is JSBSim, the flight model itself can say where the aircraft is going
from where it is: :class:`Lookahead` keeps a second JSBSim of the same aircraft (the same silenced
overlay, the same step, no script, no turbulence model), and every ``every`` samples sets it to the
flight's current state (position, body velocities, attitude, body rates; the wind of that instant,
turbulence included, held) with the flight's current control inputs (every writable ``fcs/``, ``ap/``
and ``guidance/`` property, the propulsion commands, the gear command and transit; the engines'
running state and a turbine's spools), and flies it ``horizon_s`` ahead. The samples it returns are
the source's own (:class:`motioncue.cueing.fdm.AircraftState` fields, time-aligned the same way: the
specific force after a step with the rates from before it).

Causal by construction: it reads the flight only at the sample it forecasts from; what the script
does later (its events, its pilot, its turbulence) is not known to it (tests/cueing/test_lookahead.py
changes the script after that sample and gets the same forecast).

JSBSim cannot copy an FDM's state (JSBSim-Team/jsbsim#194): ``run_ic`` sets the copy's kinematic
state but keeps its flight-control actuators, filters and engines where its previous look-ahead
left them (``FGFDMExec::RunIC`` does not re-initialise the models). Those settle to the held
controls within the horizon, so they stay close to the flight's; the first forecast flies one
horizon unseen to warm them. Where they did not (a turbine's spools, a piston's magnetos, the
turbulence), the constants below say what is set and why. How close the forecasts come to the
flights: docs/figures/sweeps/full-size_lookahead.md ("The forecasts themselves": on the c172
approach sway 0.23 m/s^2 RMS over 2 s against 1.25 for holding the present sample).

A forecast costs ``horizon_s / dt`` JSBSim steps (3-6 ms for 2.1 s on the shipped aircraft). Any
error in the copy (a JSBSim exception, a failed ``run_ic``, a non-finite sample) is not the flight's:
that forecast is None and counted in ``failures``; the flight goes on.
"""

from __future__ import annotations

import collections
import time

import numpy as np

from motioncue.cueing.fdm import FT2M, _import_jsbsim, jsbsim_root

#: the copy's initial conditions from the flight's properties: (ic property, flight property)
IC_FROM = (("ic/lat-geod-rad", "position/lat-geod-rad"), ("ic/long-gc-rad", "position/long-gc-rad"),
           ("ic/terrain-elevation-ft", "position/terrain-elevation-asl-ft"), ("ic/h-sl-ft", "position/h-sl-ft"),
           ("ic/u-fps", "velocities/u-fps"), ("ic/v-fps", "velocities/v-fps"), ("ic/w-fps", "velocities/w-fps"),
           ("ic/phi-rad", "attitude/phi-rad"), ("ic/theta-rad", "attitude/theta-rad"),
           ("ic/psi-true-rad", "attitude/psi-rad"), ("ic/p-rad_sec", "velocities/p-rad_sec"),
           ("ic/q-rad_sec", "velocities/q-rad_sec"), ("ic/r-rad_sec", "velocities/r-rad_sec"))
#: the wind (NED, ft/s) the copy flies in: the flight's steady wind plus its turbulence now, held (frozen:
#: the turbulence ahead is not known; without it the copy starts at another angle of attack and sideslip and
#: forecasts the aircraft's answer to a gust that stops)
WIND = (("atmosphere/wind-north-fps", "atmosphere/total-wind-north-fps"),
        ("atmosphere/wind-east-fps", "atmosphere/total-wind-east-fps"),
        ("atmosphere/wind-down-fps", "atmosphere/total-wind-down-fps"))
#: the control inputs copied: every writable property under these folders, the propulsion commands
#: (``propulsion/*_cmd``: magnetos, starter, cutoff) and these
CONTROL_FOLDERS = ("fcs/", "ap/", "guidance/")
CONTROL_EXTRA = ("gear/gear-cmd-norm", "gear/gear-pos-norm")     # the gear command and its transit
#: per engine, whether it runs (set on the copy only where it differs: setting it restarts an engine)
RUNNING = "propulsion/engine[{i}]/set-running"
#: per engine, the state the copy takes from the flight where JSBSim lets it be set: a turbine's spools (N1, N2
#: in %). run_ic leaves a turbine in its trim phase, and the first step after it sets the spools to their
#: steady state at the throttle: they are set again after that step (the 737's stall recovery, thrust ramping
#: up: without it the copy's samples were 2.3 m/s^2 above the flight's)
SPOOLS = ("propulsion/engine[{i}]/n1", "propulsion/engine[{i}]/n2")
#: the piston engines' magnetos: write-only in JSBSim, so they follow the flight's engines on the copy (off
#: when none of them runs, both when one does), or a windmilling piston engine the flight stopped restarts there
MAGNETOS = "propulsion/magneto_cmd"
#: what a forecast row holds, as the source's sample: specific force at the pilot (ft/s^2) and inertial body rates
FORCE = ("accelerations/a-pilot-x-ft_sec2", "accelerations/a-pilot-y-ft_sec2", "accelerations/a-pilot-z-ft_sec2")
RATES = ("velocities/pi-rad_sec", "velocities/qi-rad_sec", "velocities/ri-rad_sec")


#: how many forecasts' wall times a Lookahead keeps (``times_s``: the last 4 min at 40 Hz)
TIMES_KEPT = 10_000


def _writable(fdm, folder: str) -> list[str]:
    """Every read-write property under ``folder`` of a loaded FGFDMExec."""
    return [line[:-5].strip() for line in fdm.query_property_catalog(folder).splitlines() if line.endswith("(RW)")]


class Lookahead:
    """See the module docstring.

    Parameters
    ----------
    horizon_s : float
        How far each forecast reaches (s).
    every : int
        Forecast on every ``every``-th sample (from the first, index 0).
    """

    def __init__(self, horizon_s: float, every: int = 1):
        if not horizon_s > 0:
            raise ValueError(f"Lookahead horizon_s must be > 0 s, got {horizon_s!r}")
        if int(every) < 1:
            raise ValueError(f"Lookahead every must be >= 1 sample, got {every!r}")
        self.horizon_s = float(horizon_s)
        self.every = int(every)
        self._copy = None
        self.forecasts = 0
        self.failures = 0
        self.times_s: collections.deque = collections.deque(maxlen=TIMES_KEPT)

    def attach(self, fdm, aircraft_path: str, aircraft: str) -> None:
        """Build the copy for the flight ``fdm`` (a loaded, initialised FGFDMExec) of ``aircraft``, found
        in ``aircraft_path`` (the flight's own silenced overlay)."""
        jsbsim = _import_jsbsim()
        cp = jsbsim.FGFDMExec(str(jsbsim_root()))
        cp.set_debug_level(0)
        cp.set_aircraft_path(aircraft_path)
        if not cp.load_model(aircraft):
            raise ValueError(f"Lookahead: JSBSim could not load aircraft {aircraft!r} from {aircraft_path}")
        self.dt_s = float(fdm.get_delta_t())
        cp.set_dt(self.dt_s)
        self.n = max(1, int(round(self.horizon_s / self.dt_s)))
        pm, cpm = fdm.get_property_manager(), cp.get_property_manager()
        names = [p for f in CONTROL_FOLDERS for p in _writable(fdm, f)] + [p for p in CONTROL_EXTRA if pm.hasNode(p)]
        names += [p for p in _writable(fdm, "propulsion/") if p.endswith("_cmd") and p.count("/") == 1]
        names = [p for p in names if cpm.hasNode(p)]
        n_eng = int(fdm.get_propulsion().get_num_engines())
        run = [RUNNING.format(i=i) for i in range(n_eng)]
        self._running = [(pm.get_node(p).get_double_value, cpm.get_node(p).get_double_value,
                          cpm.get_node(p).set_double_value) for p in run if pm.hasNode(p) and cpm.hasNode(p)]
        spools = [p.format(i=i) for i in range(n_eng) for p in SPOOLS]
        self._spools = [(pm.get_node(p).get_double_value, cpm.get_node(p).set_double_value)
                        for p in spools if pm.hasNode(p) and cpm.hasNode(p)]
        self._magnetos = cpm.get_node(MAGNETOS).set_double_value if cpm.hasNode(MAGNETOS) else None
        self._any_ran = True
        self._controls = [(pm.get_node(p).get_double_value, cpm.get_node(p).set_double_value) for p in names]
        self._ic = [(pm.get_node(b).get_double_value, cpm.get_node(a).set_double_value) for a, b in IC_FROM]
        self._wind = [(pm.get_node(b).get_double_value, cpm.get_node(a).set_double_value) for a, b in WIND]
        self._f = tuple(cpm.get_node(p).get_double_value for p in FORCE)
        self._w = tuple(cpm.get_node(p).get_double_value for p in RATES)
        self._w_flight = tuple(pm.get_node(p).get_double_value for p in RATES)
        self._copy = cp
        self._warm = False
        self.forecasts = 0
        self.failures = 0
        self.times_s.clear()           # the last TIMES_KEPT forecasts' wall times (s)

    def close(self) -> None:
        """Release the copy."""
        self._copy = None

    def _fly(self) -> np.ndarray:
        cp = self._copy
        for get, put in self._controls:
            put(get())
        for get, put in self._ic:
            put(get())
        if not cp.run_ic():
            raise RuntimeError("run_ic of the look-ahead copy failed")
        for get, put in self._wind:          # after run_ic: it sets the wind from the (windless) IC
            put(get())
        if not self._warm:                   # the copy's engines, actuators and filters from rest: one horizon
            cp["propulsion/set-running"] = -1
            for _ in range(self.n):
                cp.run()
            self._warm = True
            return self._fly()
        any_runs = False
        for flight, now, put in self._running:
            runs = flight() > 0.5
            any_runs |= runs
            if runs != (now() > 0.5):
                put(float(runs))
        if self._magnetos is not None and any_runs != self._any_ran:
            self._magnetos(3.0 if any_runs else 0.0)
            self._any_ran = any_runs
        out = np.empty((self.n, 6))
        gx, gy, gz = self._f
        gp, gq, gr = self._w
        w = [g() for g in self._w_flight]    # the next sample's rates: the flight's, now
        for i in range(self.n):
            cp.run()
            if i == 0:
                for get, put in self._spools:    # after the trim phase's step (SPOOLS)
                    put(get())
            out[i, 0], out[i, 1], out[i, 2] = gx() * FT2M, gy() * FT2M, gz() * FT2M
            out[i, 3], out[i, 4], out[i, 5] = w
            w = [gp(), gq(), gr()]
        return out

    def forecast(self) -> np.ndarray | None:
        """The flight's next ``n`` samples from its current state, controls held: rows of the source's
        ``f_pilot_body_mps2`` (3) and ``omega_body_rad_s`` (3), the first row the sample after the one
        the flight has just given. None if the copy failed (counted)."""
        if self._copy is None:
            raise ValueError("Lookahead.forecast() before attach()")
        t0 = time.perf_counter()
        try:
            out = self._fly()
        except Exception:                    # noqa: BLE001 - the copy's failure is never the flight's
            self.failures += 1
            return None
        finally:
            self.times_s.append(time.perf_counter() - t0)
        if not np.isfinite(out).all():
            self.failures += 1
            return None
        self.forecasts += 1
        return out


def config_spec(cfg, dt_s: float) -> tuple[float, int] | None:
    """What a washout configuration asks its source to forecast at FDM period ``dt_s`` (the MPC's
    :meth:`~motioncue.cueing.washout.mpc.MPCConfig.lookahead_spec`: horizon in s, every how many samples),
    or None (another algorithm, or another predictor)."""
    spec = getattr(cfg, "lookahead_spec", None)
    return None if spec is None else spec(float(dt_s))


def for_washout(washout) -> Lookahead | None:
    """The look-ahead a washout asks its source for (``washout.lookahead_spec()``: the MPC's with
    ``predictor.kind: lookahead``), or None."""
    spec = getattr(washout, "lookahead_spec", None)
    spec = spec() if spec is not None else None
    return None if spec is None else Lookahead(*spec)


def stage_args(washout_yaml, sets, dt_s: float) -> list[str]:
    """The fdm stage's ``--lookahead-s`` and ``--lookahead-every`` that washout file ``washout_yaml`` (with the
    ``--set`` overrides ``sets``) asks for at FDM period ``dt_s`` (an MPC with ``predictor.kind: lookahead``),
    or none."""
    from motioncue.cueing.washout import load_washout_config

    spec = config_spec(load_washout_config(washout_yaml, overrides=tuple(sets)), dt_s)
    return [] if spec is None else ["--lookahead-s", repr(spec[0]), "--lookahead-every", str(spec[1])]
