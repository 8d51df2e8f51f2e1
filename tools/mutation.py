#!/usr/bin/env python3
"""Mutation testing of motioncue's safety-relevant parts with mutmut (one command, not in CI: slow).

    python3 tools/mutation.py [PART ...] [--max-children N] [--out docs/mutation/]

PART is one of the names in PARTS (default: all). Each part runs in its own scratch copy of the
project (``/tmp/motioncue-mutation/PART``) with a ``[tool.mutmut]`` section naming only that part's
source files and only the test files that exercise them, under ``nice -n 19`` with one worker by
default (the machine is shared). Results: ``docs/mutation/PART.json`` (every mutant and its status)
and a summary table printed at the end; docs/testing.md explains the numbers and lists the
surviving mutants judged equivalent.

mutmut does not mutate decorated functions, so the numba kernels (``@njit``) are out of its reach
as written. A part listed in ``JIT_FREE`` (``clamp``) is made mutable instead: in its scratch copy
the ``@njit(...)`` decorators of the named files are deleted and its tests run with
``NUMBA_DISABLE_JIT=1``, so the kernels the product runs (``stewart/_kernels.py``: the pose check,
the segment distance, the clamp's search and step) are mutated and executed as plain Python, the
same source numba compiles. Pure-Python kernels are ~1000x slower, so that part's test selection is
the small-input oracle tests of ``tests/stewart/test_clamp_small.py`` (docs/testing.md).
``cueing/_kernels.py`` and ``control/_kernels.py`` are still covered only by the kernel-equals-numpy
tests and the hand-seeded kernel mutants.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRATCH = Path(os.environ.get("MOTIONCUE_MUTATION_DIR", "/tmp/motioncue-mutation"))

#: part -> (source files to mutate, test files that judge them)
PARTS = {
    "wire": (["src/motioncue/service/wire.py"],
             ["tests/service/test_wire.py", "tests/service/test_wire_structured.py"]),
    "eigenstructure": (["src/motioncue/control/eigenstructure.py"],
                       ["tests/control/test_eigenstructure.py", "tests/control/test_eigenstructure_strategies.py"]),
    "clamp": (["src/motioncue/stewart/_kernels.py", "src/motioncue/stewart/workspace.py",
               "src/motioncue/stewart/limits.py", "src/motioncue/stewart/geometry.py", "src/motioncue/_jit.py"],
              ["tests/stewart/test_clamp_small.py"]),
    "geometry": (["src/motioncue/stewart/geometry.py"],
                 ["tests/stewart/test_oracles.py", "tests/stewart/test_workspace.py"]),
    "kinematics": (["src/motioncue/stewart/kinematics.py", "src/motioncue/stewart/frames.py"],
                   ["tests/stewart/test_kinematics.py", "tests/cueing/test_washout.py"]),
    "washout": (["src/motioncue/cueing/washout/classical.py", "src/motioncue/cueing/washout/__init__.py"],
                ["tests/cueing/test_washout.py", "tests/cueing/test_kernels.py"]),
    "controller": (["src/motioncue/control/controller.py"],
                   ["tests/control/test_eigenstructure.py", "tests/control/test_controller_runtime.py",
                    "tests/control/test_kernels.py"]),
}

#: part -> files whose ``@njit`` decorators are deleted in the scratch copy; the part runs with NUMBA_DISABLE_JIT=1
JIT_FREE = {"clamp": ["src/motioncue/stewart/_kernels.py", "src/motioncue/_jit.py"]}
#: part -> {file: functions and classes not to mutate} (``Class.method`` for methods): the scratch copy
#: gets ``# pragma: no mutate start`` / ``end`` around them. For ``clamp``: geometry.py's config
#: loading, platform building and reporting (the ``geometry`` part's) and _jit.predict (the control
#: kernels'), so that what is mutated is the limit checks, the clamp and what they call.
EXCLUDE = {"clamp": {"src/motioncue/stewart/geometry.py": ["GeometryConfig", "LegCapability", "default_platform_path",
                                                          "load_platform", "build_platform", "Platform.geometry_json",
                                                          "Platform.usable_stroke_m"],
                     "src/motioncue/_jit.py": ["predict"]}}
_NJIT = re.compile(r"(?m)^@njit(\(.*\))?\n")

STATUS = re.compile(r"^\s*(\S+):\s*(\w[\w ]*)$")


EXCLUDED_MARK = "# mutation: excluded"


def _exclude(path: Path, names: list[str]) -> None:
    """Mark every line of the named top-level functions, classes and methods with EXCLUDED_MARK, which
    ``do_not_mutate_patterns`` then matches (mutmut's patterns act on single lines; its pragma
    start/end pairs trip over comments between top-level definitions)."""
    import ast

    lines = path.read_text().splitlines()
    spans = []
    for node in ast.parse("\n".join(lines)).body:
        if not isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            continue
        subs = [(node.name, node)]
        if isinstance(node, ast.ClassDef):
            subs += [(f"{node.name}.{n.name}", n) for n in node.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))]
        for qual, n in subs:
            if qual in names:
                first = min([n.lineno] + [d.lineno for d in getattr(n, "decorator_list", [])])
                spans.append((first, n.end_lineno, qual))
    missing = set(names) - {q for *_, q in spans}
    if missing:
        raise SystemExit(f"{path}: nothing named {sorted(missing)} to exclude from mutation")
    for first, last, _ in spans:
        for i in range(first - 1, last):
            if lines[i].rstrip().endswith("\\"):
                raise SystemExit(f"{path}:{i + 1}: a continuation line cannot take the exclusion mark")
            if lines[i].strip():
                lines[i] = lines[i] + "  " + EXCLUDED_MARK
    path.write_text("\n".join(lines) + "\n")


def _pyproject(sources: list[str], tests: list[str]) -> str:
    text = (ROOT / "pyproject.toml").read_text()
    text = re.sub(r"(?ms)^\[tool\.mutmut\].*?(?=^\[|\Z)", "", text)
    cfg = ["[tool.mutmut]", f"source_paths = {json.dumps(['src'])}",
           f"only_mutate = {json.dumps(sources)}",
           f"also_copy = {json.dumps(['config', 'aircraft', 'examples', 'docs'])}",
           f"pytest_add_cli_args_test_selection = {json.dumps(tests)}",
           'pytest_add_cli_args = ["-p", "no:cacheprovider", "-q", "-x"]',
           "timeout_multiplier = 5.0", "use_git_change_detection = false",
           f"do_not_mutate_patterns = {json.dumps([re.escape(EXCLUDED_MARK) + '$'])}", ""]
    return text.rstrip() + "\n\n" + "\n".join(cfg)


def run_part(name: str, max_children: int, out_dir: Path) -> dict:
    sources, tests = PARTS[name]
    work = SCRATCH / name
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    for d in ("src", "tests", "config", "aircraft", "examples", "docs"):
        if (ROOT / d).exists():
            shutil.copytree(ROOT / d, work / d, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc"))
    (work / "pyproject.toml").write_text(_pyproject(sources, tests))
    for rel, names in EXCLUDE.get(name, {}).items():
        _exclude(work / rel, names)
    env = dict(os.environ, PYTHONPATH="", OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
    env.pop("PYTHONPATH")
    for rel in JIT_FREE.get(name, []):
        f = work / rel
        text, n = _NJIT.subn("", f.read_text())
        if not n:
            raise SystemExit(f"{rel}: no @njit decorator found to remove")
        f.write_text(text)
    if name in JIT_FREE:
        env["NUMBA_DISABLE_JIT"] = "1"
    cmd = ["nice", "-n", "19", sys.executable, "-m", "mutmut", "run", "--max-children", str(max_children)]
    print(f"== {name}: mutating {', '.join(sources)} against {', '.join(tests)}", flush=True)
    with open(work / "mutmut-run.log", "w") as log:
        subprocess.run(cmd, cwd=work, env=env, stdout=log, stderr=subprocess.STDOUT, check=False)
    res = subprocess.run([sys.executable, "-m", "mutmut", "results", "--all", "true"], cwd=work, env=env,
                         capture_output=True, text=True, check=False)
    mutants = {}
    for line in res.stdout.splitlines():
        m = STATUS.match(line)
        if m:
            mutants[m.group(1)] = m.group(2).strip()
    counts: dict[str, int] = {}
    for st in mutants.values():
        counts[st] = counts.get(st, 0) + 1
    diffs = {}
    for mname, st in mutants.items():
        if st not in ("killed", "caught by type check"):
            d = subprocess.run([sys.executable, "-m", "mutmut", "show", mname], cwd=work, env=env,
                               capture_output=True, text=True, check=False)
            diffs[mname] = d.stdout
    out_dir.mkdir(parents=True, exist_ok=True)
    report = {"part": name, "sources": sources, "tests": tests, "counts": counts, "mutants": mutants,
              "surviving_diffs": diffs}
    (out_dir / f"{name}.json").write_text(json.dumps(report, indent=1, sort_keys=True) + "\n")
    return report


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("parts", nargs="*", help=f"parts to run (default all): {', '.join(PARTS)}")
    ap.add_argument("--max-children", type=int, default=1)
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "mutation")
    a = ap.parse_args(argv)
    unknown = [p for p in a.parts if p not in PARTS]
    if unknown:
        ap.error(f"unknown part(s) {unknown}; choose from {', '.join(PARTS)}")
    rows = []
    for name in a.parts or list(PARTS):
        r = run_part(name, a.max_children, a.out)
        c = r["counts"]
        total = sum(c.values())
        killed = c.get("killed", 0) + c.get("caught by type check", 0)
        rows.append((name, total, killed, total - killed))
    print(f"{'part':<16}{'mutants':>8}{'killed':>8}{'other':>8}")
    for name, total, killed, other in rows:
        print(f"{name:<16}{total:>8}{killed:>8}{other:>8}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
