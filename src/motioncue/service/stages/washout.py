"""The washout stage: ``aircraft/state`` -> washout -> ``platform/pose_target``; live-tunable.

Its configuration is layered: the schema's defaults <- the ``--washout`` file (only the keys it
changes) <- the ``--set KEY=VALUE`` options. Live updates: a YAML document put on
``config/washout`` is merged over the configuration in use (a partial document changes only
its keys); the ``--washout`` file changing on disk rebuilds the layers (defaults <- file <-
``--set``). A valid result cross-fades in; an invalid one is refused on ``config/washout/status``.


With ``--effects YAML`` the stage also subscribes to ``aircraft/effect_inputs`` and adds the
motion effects (:mod:`motioncue.cueing.effects`) to the washout's pose target, pairing each
state with the effect inputs of the same sequence number (the FDM publishes those first).
The effects retune on ``config/effects`` or a changed file, answering on
``config/effects/status``, like the washout.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from motioncue.service import wire
from motioncue.service.node import Node, StageOptions, log
from motioncue.service.transport import Fifo


def _mapping(text: str, source) -> dict:
    """A live update's YAML text as a mapping, or a ConfigError naming ``source``."""
    import yaml

    from motioncue.errors import ConfigError

    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"malformed YAML on {source}: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: top level must be a mapping")
    return data


def warm(rig, dt_s: float, cfg=None, **kw):
    """A washout of ``cfg`` (default: ``rig``'s profile's own) on ``rig`` with its kernel compiled (the zygote's warm-up).

    ``kw`` go to :class:`~motioncue.cueing.washout.RetunableWashout`; the washout is returned reset.
    """
    from motioncue.cueing.washout import NEEDS_FUTURE, RetunableWashout, load_washout_config

    if cfg is None:
        cfg = load_washout_config(rig.profile.washout_path if rig.profile is not None else None)
        if cfg.algorithm in NEEDS_FUTURE:
            return None
    kw.setdefault("realtime", True)
    wo = RetunableWashout(cfg, float(dt_s), platform=rig.platform, **kw)
    wo.step(np.array([0.0, 0.0, -9.80665]), np.zeros(3))
    wo.reset()
    return wo


@dataclass(frozen=True)
class WashoutOptions(StageOptions):
    """The washout stage's options.

    Parameters
    ----------
    washout : str, optional
        Washout YAML (default config/washout/classical.yaml), only the keys it changes; watched
        for changes.
    washout_set : tuple of str
        ``KEY=VALUE`` overrides over the YAML (``--set surge.gain=0.6``), applied in order.
    blend_time_s : float
        A retune blends from the old washout's output to the new one's over this time (s).
    effects : str, optional
        Motion-effects YAML (config/effects.yaml format): add the effects; watched for changes.
    """

    washout: str | None = None
    washout_set: tuple[str, ...] = ()
    blend_time_s: float = 2.0
    effects: str | None = None


#: aircraft/state stamps further apart than this (or going back) restart the washout; longer than the
#: controller's default stale timeout (0.1 s), so the platform is already fading when it happens
RESTART_GAP_S = 0.25
#: the queryable answering with the configuration in use (JSON: ``config``, ``retunes``); the console reads it
CURRENT_SUFFIX = "config/washout/current"


class _PoseTargets:
    """Turns each aircraft state (with its effect inputs) into a published pose target; restarts after a gap."""

    def __init__(self, name: str, wo, fx, pub, dt: float, lockstep: bool = False):
        """Targets of washout ``wo`` (and effects ``fx``) put on ``pub``; no state seen yet."""
        self.name, self.wo, self.fx, self.pub, self.dt = name, wo, fx, pub, dt
        self.lockstep = bool(lockstep)   # lockstep: a solve's state always waits for its forecast (deterministic)
        self.seen = False                # a forecast came: the fdm forecasts, so states wait for theirs
        self.last_t = None
        self.forecasts: dict[int, np.ndarray] = {}      # seq -> the fdm's look-ahead from that state
        self.pending = None          # a state waiting for its forecast: (header, state, inputs, since)
        self.late = 0                # states that went without the forecast they waited for
        self._spec_of = (None, None)

    def _forecast_every(self) -> int | None:
        """Every how many FDM samples the washout in use wants a forecast (None: it does not look ahead)."""
        active = getattr(self.wo, "active", self.wo)
        if self._spec_of[0] is not active:
            spec = getattr(active, "lookahead_spec", None)
            spec = spec() if spec is not None else None
            self._spec_of = (active, None if spec is None else spec[1])
        return self._spec_of[1]

    def on_forecast(self, h, m) -> None:
        """``aircraft/forecast`` of FDM step ``h.seq``: kept for its state (published before it, but the two keys'
        samples may come in either order: a state waiting for it goes now)."""
        self.forecasts[h.seq] = m.rows
        self.seen = True
        for old in [k for k in self.forecasts if k < h.seq - 16]:
            del self.forecasts[old]
        if self.pending is not None and self.pending[0].seq == h.seq:
            ph, ps, pi, _ = self.pending
            self.pending = None
            self._step(ph, ps, pi)

    def flush(self, max_wait_s: float = 0.0) -> None:
        """A state that has waited ``max_wait_s`` (s) for its forecast goes without it (counted in ``late``)."""
        if self.pending is not None and time.monotonic() - self.pending[3] >= max_wait_s:
            ph, ps, pi, _ = self.pending
            self.pending = None
            self.late += 1
            self._step(ph, ps, pi)

    def __call__(self, h, s, inputs) -> None:
        """One aircraft state ``s`` of header ``h``: the washout (and effects) stepped, its pose target put; a
        state the fdm forecasts from (every n-th, when the washout looks ahead) waits for its forecast until
        it comes, the next state comes or 0.2 s pass (:meth:`flush`)."""
        if self.pending is not None:
            self.flush()
        every = self._forecast_every()
        if (every is not None and (self.seen or self.lockstep) and (h.seq - 1) % every == 0
                and h.seq not in self.forecasts):
            self.pending = (h, s, inputs, time.monotonic())
            return
        self._step(h, s, inputs)

    def _step(self, h, s, inputs) -> None:
        wo, dt, last_t = self.wo, self.dt, self.last_t
        if last_t is not None and (h.t_s - last_t > RESTART_GAP_S or h.t_s < last_t - 1e-9):
            # a live source that was silent or jumped (or a restarted fdm stage): the controller has
            # faded meanwhile; start from the new state instead of filtering across the gap
            log(self.name, f"aircraft/state resumed after a gap ({last_t:.3f} -> {h.t_s:.3f} s): the washout "
                           f"restarts from the new state")
            wo.reset()
        elif last_t is not None and abs((h.t_s - last_t) - dt) > 1e-6 and h.t_s > last_t:
            log(self.name, f"FDM step {h.t_s - last_t:.6f} s differs from the washout's {dt:.6f} s")
        self.last_t = h.t_s
        if self.forecasts:
            fc = self.forecasts.pop(h.seq, None)
            if fc is not None:
                wo.take_forecast(fc)
        pose = wo.step(s.f_pilot_body_mps2, s.omega_body_rad_s)
        if self.fx is not None:
            pose = self.fx.add(pose, inputs)
        self.pub.put(wire.encode(wire.PoseTarget(pose), h.seq, h.t_s))


@dataclass
class _Live:
    """What the washout stage's main loop tunes live: the washout, its updates and status, the effects."""

    wo: object
    tunes: Fifo
    status: object
    sets: tuple
    fx: "_StageEffects | None"
    process: _PoseTargets


def _changed_files(watched: list, mtimes: dict) -> None:
    """Call each watched file's retune whose modification time changed (a file gone keeps its old time)."""
    for p, retune in watched:
        if not p:
            continue
        try:
            mt = Path(p).stat().st_mtime
        except OSError:
            mt = mtimes[p]
        if mt != mtimes[p]:
            mtimes[p] = mt
            retune(p, None)


class WashoutNode(Node):
    """``aircraft/state`` -> washout -> ``platform/pose_target``; live-tunable."""

    name = "washout"
    Options = WashoutOptions

    def _config(self):
        """The washout file (the profile's by default), the ``--set`` overrides, and the configuration they make."""
        from motioncue.cueing.washout import load_washout_config

        x = self.opts
        path = x.washout
        if path is None and x.platform:
            from motioncue.rig import resolve_profile

            path = str(resolve_profile(x.platform)[0].washout_path)   # the profile's default washout
        sets = tuple(x.washout_set)
        cfg = load_washout_config(path, overrides=sets)
        from motioncue.cueing.washout import NEEDS_FUTURE

        if cfg.algorithm in NEEDS_FUTURE:
            from motioncue.errors import ConfigError

            raise ConfigError(f"washout stage: algorithm {cfg.algorithm} ({path}) needs the whole flight before its "
                              f"first sample and a stage sees one sample at a time: fly --washout optimal solves "
                              f"the known flight ahead and runs this stage with the precomputed washout")
        return path, sets, cfg

    def loop(self) -> int:
        """Turn every aircraft state into a pose target; retune on config/washout or a changed YAML file."""
        x = self.opts
        path, sets, cfg = self._config()
        dt = float(x.dt_s)
        self.design_and_platform()      # the rig: the MPC washout's constraints are the platform's limits
        wo = warm(self.rig, dt, cfg, blend_time_s=float(x.blend_time_s),      # compiled before announcing
                  realtime=not self.args.lockstep)
        tunes = Fifo()
        pub = self.publisher(self.keys.pose_target)
        status = self.publisher(self.keys.config_washout_status, express=False, realtime=False)
        fx = _StageEffects(self, dt, x.effects) if x.effects else None
        process = _PoseTargets(self.name, wo, fx, pub, dt, lockstep=self.args.lockstep)
        if fx is None:
            sub = self.on_each(self.keys.aircraft_state, wire.MsgType.AIRCRAFT_STATE, lambda h, s: process(h, s, None))
            sub_fx = None
        else:
            sub = self.on_each(self.keys.aircraft_state, wire.MsgType.AIRCRAFT_STATE, lambda h, s: fx.on_state(h, s, process))
            sub_fx = self.on_each(self.keys.aircraft_effect_inputs, wire.MsgType.EFFECT_INPUTS,
                                  lambda h, m: fx.on_inputs(h, m, process))
        sub_fc = self.on_each(self.keys.aircraft_forecast, wire.MsgType.AIRCRAFT_FORECAST, process.on_forecast)
        sub_cfg = self.subscribe(self.keys.config_washout, tunes)
        qry = self.session.declare_queryable(self.keys.key(CURRENT_SUFFIX), lambda q: self._reply_current(q, wo))
        self.wait_matching([pub])
        self.announce()
        watched = [(path, lambda src, text: self._retune(wo, text, src, status, sets))]
        if fx is not None:
            watched.append((x.effects, fx.retune))
        self._serve(_Live(wo, tunes, status, sets, fx, process), watched)
        sub.undeclare()
        sub_fc.undeclare()
        sub_cfg.undeclare()
        qry.undeclare()
        report = getattr(wo.active, "solver_report", None)
        if report is not None:
            log(self.name, report())            # the MPC's fallbacks and solve times of this run
        if process.late:
            log(self.name, f"{process.late} states went without the forecast they waited for 0.2 s (does the fdm "
                           f"stage run with --lookahead-s?)")
        if fx is not None:
            sub_fx.undeclare()
            fx.close()
        return 0

    def _serve(self, live: _Live, watched: list) -> None:
        """Until stopped: apply live updates (config/washout, config/effects) and watch the YAML files."""
        fx = live.fx
        mtimes = {p: Path(p).stat().st_mtime for p, _ in watched if p}
        last_check = time.monotonic()
        while not self.stop.wait(0.05):
            with self.lock:
                live.process.flush(max_wait_s=0.2)     # a state whose forecast never came goes without it
            # live tuning: a put on config/washout (config/effects), or a YAML file changing on disk
            for text in live.tunes.drain():
                self._retune(live.wo, text.decode("utf-8", "replace"), self.keys.config_washout, live.status, live.sets)
            if fx is not None:
                fx.tick(live.process)
                for text in fx.tunes.drain():
                    fx.retune(self.keys.config_effects, text.decode("utf-8", "replace"))
            if time.monotonic() - last_check > 0.5:
                last_check = time.monotonic()
                _changed_files(watched, mtimes)

    def _reply_current(self, query, wo) -> None:
        """Answer a query on ``config/washout/current``: the configuration in use as JSON."""
        with self.lock:
            cfg, n = wo.cfg, wo.retunes
        query.reply(query.key_expr, json.dumps({"config": cfg.model_dump(mode="json"), "retunes": n}))

    def _retune(self, wo, text, source, status, sets=()) -> None:
        """Validate an update and cross-fade to it, or refuse it and keep the configuration in use.

        ``text`` None: the ``--washout`` file changed (defaults <- file <- ``sets``); else a YAML
        document from ``source`` (a zenoh key), merged over the configuration in use.
        """

        from motioncue.cueing.washout import load_washout_config
        from motioncue.errors import ConfigError

        try:
            if text is None:
                cfg = load_washout_config(source, overrides=sets)
            else:
                cfg = load_washout_config(source, data=_mapping(text, source), base=wo.cfg)
        except ConfigError as exc:
            log(self.name, f"refused washout update, keeping the old one: {exc}")
            status.put(json.dumps({"ok": False, "error": str(exc), "source": str(source)}))
            return
        with self.lock:                 # parsed above, outside the lock: the callback waits only for this
            wo.retune(cfg)
        log(self.name, f"washout retuned from {source} (blend {wo.blend_time_s} s)")
        status.put(json.dumps({"ok": True, "source": str(source), "retunes": wo.retunes}))


class _StageEffects:
    """The washout stage's motion effects: pairs states with effect inputs by seq, retunes live.

    A state is processed as soon as the effect inputs of its seq are there (the FDM publishes
    them first, but the two keys' samples may be delivered in either order); one that arrives
    before them waits until they come, the next state arrives or 0.2 s pass (then it goes
    with the last inputs received, counted in ``stale``; none yet: without effects, and a
    warning that the fdm stage may lack --effect-inputs).
    """

    def __init__(self, node: Node, dt_s: float, path: str):
        from motioncue.cueing.effects import RetunableEffects, load_effects_config
        from motioncue.cueing.fdm import EffectInputs

        self.node = node
        self.path = path
        self.fx = RetunableEffects(load_effects_config(path), dt_s)
        self.fx.step(EffectInputs())        # compile the kernel before announcing
        self.fx.reset()
        self.req = np.zeros(6)
        self.inputs: dict[int, object] = {}
        self.last = None
        self.pending = None
        self.stale = 0
        self.warned = False
        self.tunes = Fifo()
        self.sub_cfg = node.subscribe(node.keys.config_effects, self.tunes)
        self.status = node.publisher(node.keys.config_effects_status, express=False, realtime=False)

    def on_inputs(self, h, m, process) -> None:
        """Effect inputs of FDM step ``h.seq``: kept, and a state waiting for them processed."""
        self.inputs[h.seq] = m.to_inputs()
        for old in [k for k in self.inputs if k < h.seq - 8]:
            del self.inputs[old]
        if self.pending is not None and self.pending[0].seq == h.seq:
            ph, ps, _ = self.pending
            self.pending = None
            process(ph, ps, self.inputs.pop(h.seq))

    def on_state(self, h, s, process) -> None:
        """A state: processed with its effect inputs, or held until they arrive."""
        if self.pending is not None:          # its inputs never came: go with the last ones
            self._flush(process)
        got = self.inputs.pop(h.seq, None)
        if got is not None:
            process(h, s, got)
        else:
            self.pending = (h, s, time.monotonic())

    def _flush(self, process) -> None:
        ph, ps, _ = self.pending
        self.pending = None
        self.stale += 1
        if self.last is None and not self.warned:
            log(self.node.name, "no aircraft/effect_inputs for a state: does the fdm stage run with --effect-inputs? "
                                "states go with the last inputs received (none yet: no effects)")
            self.warned = True
        process(ph, ps, self.last)

    def tick(self, process, max_wait_s: float = 0.2) -> None:
        """From the main loop: a state that has waited ``max_wait_s`` (s) for its inputs goes with the last ones."""
        with self.node.lock:
            if self.pending is not None and time.monotonic() - self.pending[2] > max_wait_s:
                self._flush(process)

    def add(self, pose, inputs):
        """The washout's pose plus the effects of ``inputs`` (None: no effect inputs, the effects rest)."""
        from motioncue.cueing.effects import add_effect

        if inputs is None:
            return pose
        self.last = inputs
        return add_effect(pose, self.fx.step(inputs), self.req)

    def retune(self, source, text) -> None:
        """Validate an effects YAML (``text``, or the file ``source`` when None) and switch to it without a jump."""

        from motioncue.cueing.effects import load_effects_config
        from motioncue.errors import ConfigError

        try:
            if text is None:
                cfg = load_effects_config(source)
            else:
                cfg = load_effects_config(source, data=_mapping(text, source))
            with self.node.lock:
                self.fx.retune(cfg, str(source))
        except ConfigError as exc:
            log(self.node.name, f"refused effects update, keeping the old one: {exc}")
            self.status.put(json.dumps({"ok": False, "error": str(exc), "source": str(source)}))
            return
        log(self.node.name, f"effects retuned from {source} (the old ones ring down)")
        self.status.put(json.dumps({"ok": True, "source": str(source), "retunes": self.fx.retunes}))

    def close(self) -> None:
        """Undeclare the config subscriber."""
        self.sub_cfg.undeclare()
