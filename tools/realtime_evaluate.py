#!/usr/bin/env python3
"""``motioncue evaluate`` with every MPC solve time-bounded as the zenoh washout stage bounds it.

    MPC_BUDGET_S=0.00625 PYTHONPATH=src python3 tools/realtime_evaluate.py evaluate --platform full-size \
        --washout mpc --scenario c172_takeoff ... --workers 2 --json --out /tmp/rt

Offline, evaluate solves every QP to its end, so its numbers do not depend on the machine. This
runs the same command with each causal MPC built ``realtime=True`` (OSQP stopped at the budget,
the stage's fallbacks; the offline optimum is left as it is), and with ``MPC_BUDGET_S`` set, that budget (s) instead of the configured one:
what the time bound costs the cue on this machine, under this load (docs/performance.md, "MPC";
with ``--workers 2`` on a 2-core machine each solve shares it as in the service). Its numbers
depend on the machine by design.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "src") not in sys.path:
    sys.path.insert(0, str(ROOT / "src"))

from motioncue.cueing.washout.mpc import washout as _mpc  # noqa: E402

_init = _mpc.MPCWashout.__init__


def _bounded(self, cfg, dt_s, platform=None, perception=None, realtime=False):
    if getattr(self, "needs_future", False):       # the offline optimum stays offline
        return _init(self, cfg, dt_s, platform, perception, realtime=realtime)
    budget = os.environ.get("MPC_BUDGET_S")
    if budget:
        cfg = cfg.model_copy(update={"solver": cfg.solver.model_copy(update={"time_budget_s": float(budget)})})
    _init(self, cfg, dt_s, platform, perception, realtime=True)


def main() -> None:
    """Patch the MPC (before evaluate's worker processes fork), then run the CLI with this argv."""
    _mpc.MPCWashout.__init__ = _bounded
    from motioncue.cli import main as cli

    cli()


if __name__ == "__main__":
    main()
