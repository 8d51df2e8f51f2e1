"""The plant stage: the simulated platform behind ``legs/command`` -> ``legs/measured``."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np

from motioncue.service import wire
from motioncue.service.node import Node, StageOptions, _zenoh, log
from motioncue.service.rt import PLANT_LOOP_PRIORITY, thread_realtime


def warm(rig, dt_s: float, noise_m: float | None = None):
    """The rig's simulated platform with its step compiled (before announcing; also the zygote's warm-up).

    On a fresh install (no numba cache) the first command would otherwise wait seconds for the
    compiler, and the controller, raising the platform, lose its measurements (found running the
    README's first command in a fresh venv).
    """
    c = rig.design.config.plant
    plant = rig.make_plant(c.sensor_noise_m if noise_m is None else noise_m, c.seed)   # linear model or physics
    plant.step(np.zeros(6))
    return plant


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
        plant = warm(self.rig, float(x.dt_s), x.sensor_noise_m)
        start = pl.neutral_lengths_m if x.start == "neutral" else pl.parked_lengths_m
        plant.reset(plant.state_for_lengths(start))
        vmax = d.config.voltage_limit_v
        T = d.T
        pub = self.publisher(self.keys.legs_measured)
        st = {"y": plant.measure().copy(), "last_cmd": 0, "t_s": 0.0, "last_pub": 0.0}
        key = self.keys.legs_command

        def publish(seq: int, t_s: float) -> None:
            pub.put(wire.encode(wire.LegsMeasured(plant.neutral + st["y"], seq), seq, t_s))
            st["last_pub"] = time.monotonic()

        def apply(batch) -> None:
            """Every command of ``batch`` for one period each, in order; one measurement after the last.

            A plant that fell behind (a starved CPU) catches up in one go: the physics still sees
            each period's voltage, but only the newest command is answered, so the controller's
            measurements stay fresh instead of queueing up behind a growing backlog (which its
            MeasurementGate would refuse as stale, and fall to 0 V)."""
            last = None
            for sample in batch:
                d = self.decode(key, sample.payload.to_bytes(), wire.MsgType.LEGS_COMMAND)
                if d is not None:
                    last = d[0]
                    st["y"] = plant.step(np.clip(d[1].voltages_v, -vmax, vmax))
            if last is not None:
                st["y"] = st["y"].copy()
                st["last_cmd"], st["t_s"] = last.seq, last.t_s + T
                publish(last.seq, st["t_s"])
                self.batches += 1
                self.caught_up += len(batch) - 1

        sub = self.session.declare_subscriber(key, _zenoh().handlers.FifoChannel(4096))

        def commands() -> None:
            # the simulated platform answers every 1 ms command: real time like the controller's loop
            # (below it). At the normal policy, on 2 cores shared with a browser or another test, it went
            # silent for the controller's 250 ms measurement timeout, which fell to 0 V and raised again.
            log(self.name, f"1 kHz command thread: {thread_realtime(PLANT_LOOP_PRIORITY)}")
            while True:
                try:
                    batch = [sub.recv()]
                except Exception:  # noqa: BLE001 - the session closed: the stage stops
                    return
                while len(batch) < 4096 and (more := sub.try_recv()) is not None:
                    batch.append(more)
                if self.stop.is_set():
                    return
                try:
                    with self.lock:
                        apply(batch)
                except Exception as exc:  # noqa: BLE001 - a running stage never dies of one sample
                    n = self.errors.get(key, 0) + 1
                    self.errors[key] = n
                    if n <= 3 or n % 1000 == 0:
                        log(self.name, f"error #{n} handling a sample on {key}: {exc.__class__.__name__}: {exc}")

        self.batches = self.caught_up = 0
        threading.Thread(target=commands, daemon=True, name="plant-commands").start()
        self.wait_matching([pub])
        self.announce()
        while not self.stop.wait(0.02):
            # no command for a while: keep publishing the current measurement (a sensor does),
            # so that a (re)started controller can close the loop
            with self.lock:
                if time.monotonic() - st["last_pub"] > 0.02:
                    publish(st["last_cmd"], st["t_s"])
        if self.caught_up:
            log(self.name, f"fell behind and caught up: {self.caught_up} commands applied without an answer "
                           f"of their own, in {self.batches} batches")
        return 0   # the session's close ends the command thread (never undeclare under a blocking recv)
