"""A non-editable install works away from the source tree (issue 18.5).

Builds the wheel from a copy of the files the build needs (pyproject.toml, setup.py,
MANIFEST.in, README.md, src/, config/, aircraft/), installs it with ``--no-deps`` into a fresh
virtualenv that sees the running interpreter's site-packages (the dependencies are not downloaded
again), and runs ``motioncue fly --fast`` from an empty folder: the shipped configuration and
scenarios must come from the installed package (``motioncue/_data``), and the flight must
equal the recorded in-tree baseline.
"""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from _support.fingerprint import log_differences, log_fingerprint, summary_differences

ROOT = Path(__file__).resolve().parents[1]
NEEDED = ("pyproject.toml", "setup.py", "MANIFEST.in", "README.md", "src", "config", "aircraft")
BASELINE = json.loads((ROOT / "tests" / "data" / "fly_fast_baseline.json").read_text())["c172_takeoff"]
VOLATILE = {"wall_time_s", "realtime_factor", "stage_time_s", "scenario_script", "plots"}


def _run(argv, cwd, timeout_s, env=None):
    out = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout_s)
    assert out.returncode == 0, f"{' '.join(map(str, argv))} failed ({out.returncode}):\n{out.stdout[-3000:]}\n{out.stderr[-3000:]}"
    return out


def _running_site() -> tuple[list[str], list[str]]:
    """(prefixes, site-packages folders) the running interpreter imports from: a virtualenv's own (and
    the base interpreter's only when that virtualenv sees them), else the system's (and the user's)."""
    dirs = list(site.getsitepackages())
    if site.ENABLE_USER_SITE:
        dirs.append(site.getusersitepackages())
    return list(site.PREFIXES), [d for d in dirs if Path(d).is_dir()]


def _see_the_running_site_packages(py: Path, base: Path, env: dict) -> None:
    """Make the venv of ``py`` import what this interpreter imports, after its own site-packages.

    ``venv --system-site-packages`` would show it the *base* interpreter's: run from a virtualenv on a
    machine whose system Python lacks the dependencies, that is "No module named 'jsbsim'" (issue 24).
    A .pth line adds each folder as a site folder (its own .pth files processed) and its prefix to
    ``site.PREFIXES``, as --system-site-packages does for the base's: JSBSim finds its data through
    ``site.getsitepackages()``."""
    purelib = _run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], base, 60,
                   env).stdout.strip()
    prefixes, dirs = _running_site()
    line = f"import site; site.PREFIXES.extend({prefixes!r}); list(map(site.addsitedir, {dirs!r}))"
    (Path(purelib) / "motioncue_test_running_site.pth").write_text(line + "\n")


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(venv python, venv bin dir, a clean environment) with the freshly built wheel installed."""
    base = tmp_path_factory.mktemp("pkg")
    src = base / "src-copy"
    src.mkdir()
    for name in NEEDED:
        p = ROOT / name
        if p.is_dir():
            shutil.copytree(p, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info"))
        else:
            shutil.copy2(p, src / name)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    wheels = base / "wheels"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(src)], base, 300, env)
    (wheel,) = wheels.glob("motioncue-*.whl")
    venv = base / "venv"
    _run([sys.executable, "-m", "venv", str(venv)], base, 120, env)
    py = venv / "bin" / "python"
    _see_the_running_site_packages(py, base, env)
    _run([str(py), "-m", "pip", "install", "--no-deps", "-q", str(wheel)], base, 120, env)
    return {"python": py, "bin": venv / "bin", "env": env, "wheel": wheel, "venv": venv}


def test_the_wheel_carries_config_and_aircraft(installed):
    names = set(zipfile.ZipFile(installed["wheel"]).namelist())
    for folder in ("config", "aircraft"):
        shipped = {str(p.relative_to(ROOT)) for p in (ROOT / folder).rglob("*") if p.is_file()
                   and "__pycache__" not in p.parts}
        assert shipped and {f"motioncue/_data/{f}" for f in shipped} <= names, folder
    assert "motioncue/py.typed" in names
    # the console's page: every asset ships in the wheel (no CDN at run time)
    static = ROOT / "src" / "motioncue" / "service" / "console" / "static"
    assets = {f"motioncue/service/console/static/{p.name}" for p in static.iterdir()}
    assert {"motioncue/service/console/static/index.html", "motioncue/service/console/static/console.js"} <= assets
    assert assets <= names
    # every module of the source tree is in the wheel
    mods = {f"motioncue/{p.relative_to(ROOT / 'src' / 'motioncue')}" for p in (ROOT / "src" / "motioncue").rglob("*.py")}
    assert mods <= names


def test_the_installed_package_finds_its_data_inside_itself(installed, tmp_path):
    code = ("import json, motioncue, motioncue.config as c; from motioncue.cueing.fdm import resolve_scenario; "
            "print(json.dumps([motioncue.__file__, str(c.config_dir()), str(c.aircraft_dir()), "
            "str(resolve_scenario(None).script), str(resolve_profile(None, 'full-size')[0].physics_path)]))")
    code = code.replace("import json, ", "import json, motioncue.rig; from motioncue.rig import resolve_profile; import ")
    out = _run([str(installed["python"]), "-c", code], tmp_path, 120, installed["env"])
    mod, cfg, air, script, physics = json.loads(out.stdout)
    site = str(installed["venv"])
    assert mod.startswith(site) and cfg.startswith(site) and air.startswith(site) and script.startswith(site)
    assert physics.startswith(site) and physics.endswith("platforms/full-size/physics.yaml")   # fly's default profile
    assert cfg.endswith("motioncue/_data/config") and air.endswith("motioncue/_data/aircraft")


def test_fly_fast_from_outside_the_source_tree_equals_the_in_tree_flight(installed, tmp_path):
    work = tmp_path / "elsewhere"
    work.mkdir()
    assert ROOT not in work.parents
    # the recorded baseline is the paper profile's flight (fly's default is full-size)
    out = _run([str(installed["bin"] / "motioncue"), "fly", "--fast", "--platform", "paper", "--json", "--no-plots"], work, 600,
               installed["env"])
    summary = json.loads(out.stdout.strip().splitlines()[-1])
    assert summary["scenario"] == "c172_takeoff" and summary["limit_violations"] == 0
    assert summary["scenario_script"].startswith(str(installed["venv"]))
    folder = work / "out" / "c172_takeoff"
    assert (folder / "summary.json").is_file() and (folder / "log.csv").is_file()
    got = {k: v for k, v in json.loads((folder / "summary.json").read_text()).items() if k not in VOLATILE}
    exp = {k: v for k, v in BASELINE["summary"].items() if k not in VOLATILE}
    # the recorded keys (keys added since, such as response_lag_s, are the baseline test's business)
    assert summary_differences(got, exp) == [] and got["platform"] == "paper"
    assert log_differences(log_fingerprint((folder / "log.csv").read_bytes()), BASELINE["log_csv"]) == []
