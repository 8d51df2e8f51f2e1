from pathlib import Path

import numpy as np
import pytest

from motioncue.flight.paper import EXPERIMENTS, run_experiment


@pytest.fixture(scope="module")
def runs(dsg, platform):
    return {(e.name, m): run_experiment(e, m, dsg, platform) for e in EXPERIMENTS for m in ("paper", "saturated")}


def test_paper_mode_converges_to_ik(runs):
    for e in EXPERIMENTS:
        r = runs[(e.name, "paper")]
        assert r["max_abs_final_error_m"] < 1e-4
        assert r["settling_time_s"] < 3.0


def test_saturated_runs_never_exceed_12v_and_reach_feasible_targets(runs):
    for e in EXPERIMENTS:
        r = runs[(e.name, "saturated")]
        assert r["peak_voltage_v"] <= 12.0
        assert r["max_abs_final_error_vs_commanded_m"] < 1e-4


def test_experiments_1_and_2_saturated_reach_the_ik_target(runs):
    for name in ("exp1_heave", "exp2_pitch"):
        r = runs[(name, "saturated")]
        assert r["governed_fraction"] == 1.0
        assert r["max_abs_final_error_m"] < 1e-4


def test_experiment_3_needs_more_than_12v_to_hold_and_is_governed(runs, platform):
    """The combined pose needs ~38 V of static holding on this model (mm reading): not deliverable."""
    r = runs[("exp3_combined", "saturated")]
    L = np.array(r["ik_lengths_m"])
    hold = np.abs((L - platform.neutral_lengths_m) @ platform.hold_gain.T).max()
    assert hold > 12.0
    assert "hold_voltage" in r["governing_limits"] and 0 < r["governed_fraction"] < 1


def test_paper_mode_is_unsaturated(runs):
    assert runs[("exp3_combined", "paper")]["peak_voltage_v"] > 12.0


def test_experiments_2_and_3_start_at_neutral_unless_parked_is_asked(runs, dsg, platform):
    """The paper: experiment 1's pose "will serve as the initial condition" of the others."""
    assert runs[("exp1_heave", "saturated")]["start"] == "parked"
    for name in ("exp2_pitch", "exp3_combined"):
        for mode in ("paper", "saturated"):
            r = runs[(name, mode)]
            assert r["start"] == "neutral"
            assert np.allclose(r["_series"]["L_m"][0], platform.neutral_lengths_m, atol=1e-12)
    parked = run_experiment(EXPERIMENTS[1], "saturated", dsg, platform, start_parked=True, duration_s=1.0)
    assert parked["start"] == "parked"
    assert np.allclose(parked["_series"]["L_m"][0], platform.parked_lengths_m, atol=1e-12)


def test_figures_have_unclipped_titles_a_governed_target_and_voltages(runs, tmp_path, monkeypatch):
    """Three figures per run; every text inside the figure; experiment 3's saturated plot draws the governed target."""
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from motioncue.flight.paper import plot_experiment

    seen = {}
    real = Figure.savefig

    def spy(fig, fname, *a, **k):
        fig.canvas.draw()
        box = fig.bbox
        texts = [fig._suptitle] if fig._suptitle is not None else []
        for ax in fig.axes:          # titles, axis labels and legends (tick labels beyond the view are not drawn)
            texts += [ax.title, ax.xaxis.label, ax.yaxis.label]
            if ax.get_legend() is not None:
                texts += list(ax.get_legend().get_texts())
        texts = [t for t in texts if t.get_text() and t.get_visible()]
        out = [t.get_text() for t in texts
               if (lambda e: e.x0 < box.x0 - 1 or e.x1 > box.x1 + 1 or e.y0 < box.y0 - 1 or e.y1 > box.y1 + 1)(
                   t.get_window_extent())]
        labels = [ln.get_label() for ax in fig.axes for ln in ax.get_lines()]
        seen[Path(fname).name] = (out, labels)
        return real(fig, fname, *a, **k)

    monkeypatch.setattr(Figure, "savefig", spy)
    for (name, mode), r in runs.items():
        paths = plot_experiment(r, tmp_path)
        assert [Path(p).name for p in paths] == [f"{name}_{mode}_{s}.png" for s in ("lengths", "errors", "voltages")]
    for fname, (clipped, _) in seen.items():
        assert clipped == [], (fname, clipped)
    labels = seen["exp3_combined_saturated_lengths.png"][1]
    assert any(lab.startswith("governed target") for lab in labels)
    assert not any(lab.startswith("governed target") for lab in seen["exp2_pitch_saturated_lengths.png"][1])
    assert {f"u{i}" for i in range(1, 7)} <= set(seen["exp3_combined_saturated_voltages.png"][1])
