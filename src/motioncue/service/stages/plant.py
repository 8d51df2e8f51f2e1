"""The plant stage: the simulated platform behind ``legs/command`` -> ``legs/measured``."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from motioncue.service import wire
from motioncue.service.node import Node, StageOptions


@dataclass(frozen=True)
class PlantOptions(StageOptions):
    """The plant stage's options.

    Parameters
    ----------
    start : {"parked", "neutral"}
        Initial pose of the simulated platform.
    sensor_noise_m : float, optional
        Leg sensor noise (1-sigma, m); default: controller.yaml ``plant.sensor_noise_m``.
    """

    start: str = "parked"
    sensor_noise_m: float | None = None


class PlantNode(Node):
    """The simulated platform: applies each ``legs/command`` for one period, publishes ``legs/measured``."""

    name = "plant"
    Options = PlantOptions

    def loop(self) -> int:
        """Apply every leg command for one period and publish the measurement until stopped."""
        x = self.opts
        d, pl = self.design_and_platform()
        noise = d.config.plant.sensor_noise_m if x.sensor_noise_m is None else x.sensor_noise_m
        plant = self.rig.make_plant(noise, d.config.plant.seed)     # linear model or nonlinear physics
        start = pl.neutral_lengths_m if x.start == "neutral" else pl.parked_lengths_m
        # compile the plant's step before announcing: on a fresh install (no numba cache) the first
        # command would otherwise wait seconds for it, and the controller, raising the platform,
        # lose the measurements (found running the README's first command in a fresh venv)
        plant.step(np.zeros(6))
        plant.reset(plant.state_for_lengths(start))
        vmax = d.config.voltage_limit_v
        T = d.T
        pub = self.publisher(self.keys.legs_measured)
        st = {"y": plant.measure().copy(), "last_cmd": 0, "t_s": 0.0, "last_pub": 0.0}

        def on_command(h, c):
            st["y"] = plant.step(np.clip(c.voltages_v, -vmax, vmax)).copy()
            st["last_cmd"], st["t_s"] = h.seq, h.t_s + T
            pub.put(wire.encode(wire.LegsMeasured(plant.neutral + st["y"], h.seq), h.seq, st["t_s"]))
            st["last_pub"] = time.monotonic()

        sub = self.on_each(self.keys.legs_command, wire.MsgType.LEGS_COMMAND, on_command)
        self.wait_matching([pub])
        self.announce()
        while not self.stop.wait(0.02):
            # no command for a while: keep publishing the current measurement (a sensor does),
            # so that a (re)started controller can close the loop
            with self.lock:
                if time.monotonic() - st["last_pub"] > 0.02:
                    n = st["last_cmd"]
                    pub.put(wire.encode(wire.LegsMeasured(plant.neutral + st["y"], n), n, st["t_s"]))
                    st["last_pub"] = time.monotonic()
        sub.undeclare()
        return 0
