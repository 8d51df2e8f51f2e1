"""A stand-in simulator: a scripted JSBSim flight that sends FlightGear's native FDM packets over UDP.

JSBSim writes FGNetFDM v24 itself (its ``<output type="FLIGHTGEAR" protocol="UDP">`` directive,
FGOutputFG: the encoder FlightGear's own reader is written against). This script flies one of
motioncue's scenarios in real time and sends those packets, as ``fgfs
--native-fdm=socket,out,60,127.0.0.1,5500,udp`` would. Use it to try ``--source flightgear`` without
FlightGear:

    motioncue up --source flightgear:udp://127.0.0.1:5500 &
    python3 examples/jsbsim_flightgear_sender.py c172_takeoff --port 5500 --rate 60

Options: ``--rate`` packets per second (JSBSim sends every ``round(120 / rate)``-th step),
``--duration`` simulated seconds, ``--speed`` pacing factor (1 = real time), ``--host`` (loopback by
default).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from motioncue.cueing.fdm import FlightDynamics

DIRECTIVE = """<?xml version="1.0"?>
<output name="{host}" type="FLIGHTGEAR" protocol="UDP" port="{port}" rate="{rate}">
  <time type="simulation" resolution="0.001"/>
</output>
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="c172_takeoff")
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=5500)
    ap.add_argument("--rate", type=float, default=60.0, help="packets per second")
    ap.add_argument("--duration", type=float, default=None, help="stop after this many simulated seconds")
    ap.add_argument("--speed", type=float, default=1.0, help="pacing: 1 real time, 2 twice as fast, ...")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="motioncue-fg-") as tmp:
        out = Path(tmp) / "flightgear.xml"
        out.write_text(DIRECTIVE.format(host=a.host, port=a.port, rate=a.rate))
        fdm = FlightDynamics(a.scenario, output_directive=str(out))
        fdm.reset()
        end = min(fdm.end_time_s, a.duration if a.duration is not None else fdm.end_time_s)
        t0, n = time.perf_counter(), 0
        try:
            while True:
                s = fdm.step()
                if s is None or s.t_s > end:
                    break
                n += 1
                delay = t0 + s.t_s / a.speed - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
        except KeyboardInterrupt:
            pass
        finally:
            fdm.close()
    print(f"sent {a.scenario}: {n} FDM steps ({end:.1f} s) to udp {a.host}:{a.port} at {a.rate:g} Hz", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
