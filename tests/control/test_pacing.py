"""The real-time target pacer (control/pacing.py): targets applied at their stamped period plus a
delay, whatever the arrival jitter; judged by the stamps themselves (the oracle) and by the
voltages a jittered replay gives on the full-size platform against the on-time replay."""

import numpy as np
import pytest

from motioncue.control.pacing import TargetPacer

T = 1e-3
FDM_DT = 1 / 120


def _replay(arrivals, stamps, pacer):
    """Period at which each target (its index) is applied."""
    out = {}
    j = 0
    for k in range(int(max(arrivals)) + 10):
        while j < len(arrivals) and arrivals[j] <= k:
            pacer.arrive(k, stamps[j], j)
            j += 1
        got = pacer.due(k)
        if got is not None:
            out[got] = k
    return out


@pytest.mark.parametrize("jitter", [0, 1, 3, 4])
def test_jittered_arrivals_are_applied_on_the_stamps_grid(jitter):
    rng = np.random.default_rng(jitter)
    n = 600
    stamps = np.arange(n) * FDM_DT + 2.0
    on_time = np.round(stamps / T).astype(int) - 1500          # arrival period when on time (offset 1500)
    arrivals = on_time + rng.integers(0, jitter + 1, n)
    arrivals[::50] = on_time[::50]                               # now and then one on time (the min offset)
    applied = _replay(arrivals, stamps, TargetPacer(T, delay_periods=4))
    assert len(applied) == n                                     # none dropped: each is due in its own period
    k = np.array([applied[i] for i in range(n)])
    # after the first on-time sample fixes the offset: each at its stamped period + the delay
    np.testing.assert_array_equal(k[50:], on_time[50:] + 4)
    assert np.all(np.diff(k[50:]) >= 8) and np.all(np.diff(k[50:]) <= 9)      # 120 Hz on a 1 kHz grid


def test_a_late_target_is_applied_at_once_and_a_restart_of_the_stamps_is_followed():
    p = TargetPacer(T, delay_periods=4)
    p.arrive(100, 1.0, "a")                      # offset 100 - 1000 = -900: due at 104
    assert p.due(103) is None and p.due(104) == "a"
    p.arrive(120, 1.01, "b")                     # stamped 1010 -> slot 114: late, due at once
    assert p.due(120) == "b"
    p.arrive(130, 0.0, "c")                      # the FDM restarted: a new offset, due at 134
    assert p.held == 1 and p.due(133) is None and p.due(134) == "c"


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="period_s > 0"):
        TargetPacer(0.0)


def test_paced_jittered_targets_drive_the_full_size_platform_as_smoothly_as_on_time_ones():
    from motioncue.control.loop import ControlLoop
    from motioncue.rig import load_rig

    r = load_rig(platform="full-size")
    d, pl = r.design, r.platform
    n = 240                                      # 2 s of a 0.3 Hz, 50 mm heave-like leg motion at 120 Hz
    t = np.arange(n) * FDM_DT
    targets = pl.neutral_lengths_m + 0.05 * np.sin(2 * np.pi * 0.3 * t)[:, None] * np.ones(6)
    on_time = np.round(t / T).astype(int)
    rng = np.random.default_rng(3)
    late = on_time + rng.integers(0, 4, n)

    def volts(arrivals, paced):
        lp = ControlLoop(d, pl, physical=r.plant_physics)
        lp.reset(pl.neutral_lengths_m)
        pacer = TargetPacer(T, 4)
        cur, j, U = pl.neutral_lengths_m, 0, []
        for k in range(int(arrivals[-1]) + 20):
            while j < n and arrivals[j] <= k:
                if paced:
                    pacer.arrive(k, t[j], targets[j])
                else:
                    cur = targets[j]
                j += 1
            if paced:
                got = pacer.due(k)
                cur = cur if got is None else got
            U.append(lp.step(cur).copy())
        return np.array(U)

    def step_p99(U):
        return np.percentile(np.abs(np.diff(U, axis=0)).max(axis=1), 99)

    ref = step_p99(volts(on_time, False))
    raw = step_p99(volts(late, False))
    paced = step_p99(volts(late, True))
    assert raw > 1.3 * ref                        # jitter alone roughens the voltage (the oracle's other side)
    assert paced <= 1.05 * ref + 1e-9, (ref, raw, paced)


def test_the_gate_uses_each_commands_measurement_once():
    from motioncue.control.pacing import MeasurementGate

    g = MeasurementGate(32)
    assert g.accept(0, 0, started=False) == (0, True)          # before the first command: where the legs are
    assert g.accept(0, 0, started=False) == (None, True)       # a repeat: no correction, still the position
    assert g.accept(5, 4, started=True) == (1, True)           # one period late
    assert g.accept(6, 4, started=True) == (None, False)       # the same command's again: used already
    assert g.accept(6, 3, started=True) == (None, False)       # older than the last used
    assert g.accept(100, 50, started=True) == (None, False)    # 50 periods late: beyond 32
    assert g.accept(100, 101, started=True) == (None, False)   # a command never sent
    assert g.accept(100, 100, started=True) == (0, True)
    # not started (a restart after measurement loss): a stale answer is not the legs' position
    assert g.accept(200, 150, started=False) == (None, False)  # answers a command 50 periods old
    assert g.accept(200, 168, started=False) == (32, True)     # 32 old: still fresh enough
    assert g.accept(200, 900, started=False) == (None, True)   # a command never sent: another run's keep-alive


def test_a_repeated_measurement_corrected_twice_would_move_the_voltages():
    """Why the gate: a late measurement's innovation, applied again a period later, changes the
    estimate (the oracle: the loop fed each measurement once)."""
    from motioncue.control.loop import ControlLoop
    from motioncue.rig import load_rig

    r = load_rig(platform="full-size")
    d, pl = r.design, r.platform

    def run(repeat):
        lp = ControlLoop(d, pl, physical=r.plant_physics)
        lp.reset(pl.parked_lengths_m)
        goal = pl.neutral_lengths_m
        hist, U = [lp.measured_lengths_m.copy()], []
        for k in range(300):
            if repeat and k % 5 == 1:
                U.append(lp.step(goal, hist[-2], age=1).copy())      # last period's again, as a late one
            elif k % 5 == 1:
                U.append(lp.step(goal, None, age=None).copy())
            else:
                U.append(lp.step(goal, hist[-1], age=0).copy())
            hist.append(lp.measured_lengths_m.copy())
        return np.array(U)

    assert np.max(np.abs(run(True) - run(False))) > 0.2        # 0.55 V on this raise
