"""``motioncue fly --log-control PATH``: every control period to CSV or Parquet; the voltage plot comes from it."""

import json

import numpy as np
import pytest

from motioncue.cli import main
from motioncue.errors import MotioncueError
from motioncue.flight import controllog


def _fly(tmp_path, capsys, *extra):
    with pytest.raises(SystemExit) as ex:
        main(["fly", "--fast", "--duration", "3", "--out", str(tmp_path / "out"), "--json", *extra])
    assert ex.value.code in (0, None)
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_control_log_has_every_period_and_matches_the_flight(tmp_path, capsys, suffix):
    path = tmp_path / f"control{suffix}"
    s = _fly(tmp_path, capsys, "--log-control", str(path))
    assert s["control_log"] == str(path)
    c = controllog.read(path)
    n = len(c["t_s"])
    assert n == round(s["duration_s"] / 1e-3)                  # one row per 1 kHz period
    assert np.allclose(np.diff(c["t_s"]), 1e-3, atol=1e-9)
    assert np.abs(c["u_v"]).max() == pytest.approx(s["max_abs_voltage_v"], rel=1e-8)
    # the summary's smoothness figures recomputed from the file
    from motioncue.control.smoothness import voltage_step_p99_v
    assert voltage_step_p99_v(c["u_v"], c["t_s"], 1e-3) == pytest.approx(s["voltage_step_p99_v"], rel=1e-6, abs=1e-9)
    # the log.csv rows (120 Hz) are samples of the same stream
    log = np.genfromtxt(tmp_path / "out" / "log.csv", delimiter=",", names=True, usecols=range(25))
    k = np.rint((log["t_s"] + 1 / 120) / 1e-3).astype(int) - 1     # the last period of each FDM period
    ok = k < n
    assert ok.sum() > len(k) - 2
    assert np.allclose(c["u_v"][k[ok], 0], log["u1_v"][ok], rtol=1e-8, atol=1e-8)
    assert (tmp_path / "out" / "voltages.png").stat().st_size > 10000


def test_the_voltage_plot_is_drawn_from_the_file(tmp_path, monkeypatch, dsg, platform):
    """write_outputs reads the control log back and hands exactly that to the plot."""
    from motioncue.flight import inprocess, plots

    seen = {}

    def spy(out, res, series, pl, summary, control=None):
        seen["control"] = control
        return []

    monkeypatch.setattr(plots, "flight_plots", spy)
    res = type("R", (), {})()
    res.u_ctrl = np.full((5, 6), 1.5)
    res.r_ctrl = np.zeros((5, 6))
    res.leg_true_ctrl = np.ones((5, 6))
    res.leg_meas_ctrl = None
    res.t_ctrl = np.arange(5) * 1e-3
    res.T_ctrl = 1e-3
    res.t = np.zeros(1)
    monkeypatch.setattr(inprocess, "log_csv_text", lambda r: "x\n")
    path = tmp_path / "c.csv"
    inprocess.write_outputs(tmp_path / "o", res, {}, {"sim_df": None}, platform, plots=True, control_log=path)
    assert np.array_equal(seen["control"]["u_v"], controllog.read(path)["u_v"])
    assert np.array_equal(seen["control"]["measured_m"], np.ones((5, 6)))


def test_bad_control_log_paths_are_refused_before_flying(tmp_path, capsys, monkeypatch):
    with pytest.raises(SystemExit) as ex:
        main(["fly", "--fast", "--duration", "1", "--out", str(tmp_path / "o"), "--log-control", str(tmp_path / "c.txt")])
    assert ex.value.code == 2
    assert "unknown format '.txt'; use a .csv or .parquet file" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
    import builtins
    real = builtins.__import__

    def no_pyarrow(name, *a, **k):
        if name.startswith("pyarrow"):
            raise ImportError(name)
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_pyarrow)
    with pytest.raises(MotioncueError, match=r"Parquet needs pyarrow"):
        controllog.check_path(tmp_path / "c.parquet")
    with pytest.raises(MotioncueError, match="header is not"):
        (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
        controllog.read(tmp_path / "bad.csv")


def test_a_control_log_that_cannot_be_written_is_refused_before_the_flight(tmp_path, capsys):
    """Under a file, or in a folder that cannot be made: exit 2 naming the path, nothing flown or written."""
    from motioncue.cli import main

    (tmp_path / "afile").write_text("x")
    with pytest.raises(SystemExit) as ex:
        main(["fly", "--fast", "--duration", "1", "--out", str(tmp_path / "o"),
              "--log-control", str(tmp_path / "afile" / "c.csv")])
    assert ex.value.code == 2
    err = capsys.readouterr().err
    assert f"--log-control {tmp_path / 'afile' / 'c.csv'}: cannot write in folder" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()
    (tmp_path / "d.csv").mkdir()
    with pytest.raises(MotioncueError, match=r"d\.csv: is a directory"):
        controllog.check_path(tmp_path / "d.csv")
