"""The washout stage: ``aircraft/state`` -> washout -> ``platform/pose_target``; live-tunable.

Its configuration is layered: the schema's defaults <- the ``--washout`` file (only the keys it
changes) <- the ``--set KEY=VALUE`` options. Live updates: a YAML document put on
``config/washout`` is merged over the configuration in use (a partial document changes only
its keys); the ``--washout`` file changing on disk rebuilds the layers (defaults <- file <-
``--set``). A valid result cross-fades in; an invalid one is refused on ``config/washout/status``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
import time
from pathlib import Path

import numpy as np

from motioncue.service import wire
from motioncue.service.node import Node, StageOptions, log
from motioncue.service.transport import Fifo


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
    """

    washout: str | None = None
    washout_set: tuple[str, ...] = ()
    blend_time_s: float = 2.0


class WashoutNode(Node):
    """``aircraft/state`` -> washout -> ``platform/pose_target``; live-tunable."""

    name = "washout"
    Options = WashoutOptions

    def loop(self) -> int:
        """Turn every aircraft state into a pose target; retune on config/washout or a changed YAML file."""
        from motioncue.cueing.washout import RetunableWashout, load_washout_config

        x = self.opts
        path = x.washout
        sets = tuple(x.washout_set)
        cfg = load_washout_config(path, overrides=sets)
        dt = float(x.dt_s)
        _, pl = self.design_and_platform()      # the MPC washout's constraints are the platform's limits
        wo = RetunableWashout(cfg, dt, blend_time_s=float(x.blend_time_s), platform=pl,
                              realtime=not self.args.lockstep)
        wo.step(np.array([0.0, 0.0, -9.80665]), np.zeros(3))    # compile the kernel before announcing
        wo.reset()
        tunes = Fifo()
        pub = self.publisher(self.keys.pose_target)
        status = self.publisher(self.keys.config_washout_status, express=False, realtime=False)
        last_t = None

        def on_state(h, s):
            nonlocal last_t
            if last_t is not None and abs((h.t_s - last_t) - dt) > 1e-6 and h.t_s > last_t:
                log(self.name, f"FDM step {h.t_s - last_t:.6f} s differs from the washout's {dt:.6f} s")
            last_t = h.t_s
            pose = wo.step(s.f_pilot_body_mps2, s.omega_body_rad_s)
            pub.put(wire.encode(wire.PoseTarget(pose), h.seq, h.t_s))

        sub = self.on_each(self.keys.aircraft_state, wire.MsgType.AIRCRAFT_STATE, on_state)
        sub_cfg = self.subscribe(self.keys.config_washout, tunes)
        self.wait_matching([pub])
        self.announce()
        mtime = Path(path).stat().st_mtime if path else None
        last_check = time.monotonic()
        while not self.stop.wait(0.05):
            # live tuning: a put on config/washout, or the YAML file changing on disk
            for text in tunes.drain():
                self._retune(wo, text.decode("utf-8", "replace"), self.keys.config_washout, status, sets)
            if path and time.monotonic() - last_check > 0.5:
                last_check = time.monotonic()
                try:
                    mt = Path(path).stat().st_mtime
                except OSError:
                    mt = mtime
                if mt != mtime:
                    mtime = mt
                    self._retune(wo, None, path, status, sets)
        sub.undeclare()
        sub_cfg.undeclare()
        return 0

    def _retune(self, wo, text, source, status, sets=()) -> None:
        """Validate an update and cross-fade to it, or refuse it and keep the configuration in use.

        ``text`` None: the ``--washout`` file changed (defaults <- file <- ``sets``); else a YAML
        document from ``source`` (a zenoh key), merged over the configuration in use.
        """
        import yaml

        from motioncue.cueing.washout import load_washout_config
        from motioncue.errors import ConfigError

        try:
            if text is None:
                cfg = load_washout_config(source, overrides=sets)
            else:
                try:
                    data = yaml.safe_load(text)
                except yaml.YAMLError as exc:
                    raise ConfigError(f"malformed YAML on {source}: {exc}") from None
                if not isinstance(data, dict):
                    raise ConfigError(f"{source}: top level must be a mapping")
                cfg = load_washout_config(source, data=data, base=wo.cfg)
        except ConfigError as exc:
            log(self.name, f"refused washout update, keeping the old one: {exc}")
            status.put(json.dumps({"ok": False, "error": str(exc), "source": str(source)}))
            return
        with self.lock:                 # parsed above, outside the lock: the callback waits only for this
            wo.retune(cfg)
        log(self.name, f"washout retuned from {source} (blend {wo.blend_time_s} s)")
        status.put(json.dumps({"ok": True, "source": str(source), "retunes": wo.retunes}))
