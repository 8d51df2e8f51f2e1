"""The package's import graph obeys the layering of docs/architecture.md (read with ast, not by importing).

Parts, bottom to top: the base modules (config, errors, io, lti, _jit), stewart/, control/ and
cueing/, then service/ (transport only), flight/ (runners and yardsticks, over zenoh too), rig, bench
and cli. A module may import its own part and the parts
its part is allowed to; nothing imports cli but ``__main__`` (the stages' zygote process runs the
stage command of the service layer, not the CLI); there are no import circles.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "motioncue"

BASE = {"config", "errors", "io", "lti", "_jit", "profiles"}
#: part -> the parts it may import (besides itself and the base)
ALLOWED = {
    "base": set(),
    "stewart": set(),
    "control": {"stewart"},
    "cueing": {"stewart"},
    "flight": {"stewart", "control", "cueing", "rig", "service"},
    "rig": {"stewart", "control"},
    "service": {"stewart", "control", "cueing", "rig"},
    "bench": {"stewart", "control", "cueing", "flight", "service", "rig"},
    "cli": {"stewart", "control", "cueing", "flight", "service", "rig", "bench"},
    "__main__": {"cli", "service"},
    # the stages' zygote process: an entry point of the service (its children run service.stages.command)
    "zygote_process": {"stewart", "control", "cueing", "service", "rig"},
}


def part_of(module: str) -> str:
    """The part of a dotted module name below ``motioncue`` (``control.loop`` -> ``control``)."""
    head = module.split(".")[0]
    if head in BASE or head == "__init__":
        return "base"
    return head


def module_name(path: Path, root: Path = SRC) -> str:
    rel = path.relative_to(root).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1] or ["__init__"]
    return ".".join(parts)


def imports_of(path: Path, root: Path = SRC) -> set[str]:
    """Modules of motioncue imported by the file (absolute or relative), as names below ``motioncue``."""
    name = module_name(path, root)
    tree = ast.parse(path.read_text(), str(path))
    pkg = name.split(".")[:-1] if not path.name == "__init__.py" else name.split(".")
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("motioncue."):
                    out.add(a.name[len("motioncue."):])
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[: len(pkg) - node.level + 1] if node.level > 1 else pkg
                mod = ".".join(base + ([node.module] if node.module else []))
            elif node.module and (node.module == "motioncue" or node.module.startswith("motioncue.")):
                mod = node.module[len("motioncue."):] if node.module != "motioncue" else ""
            else:
                continue
            if node.module is None or mod == "" or (root / Path(*mod.split("."))).is_dir():
                # ``from motioncue.x import y``: y may itself be a module
                for a in node.names:
                    sub = f"{mod}.{a.name}" if mod else a.name
                    if (root / Path(*sub.split("."))).with_suffix(".py").exists() or (root / Path(*sub.split("."))).is_dir():
                        out.add(sub)
                    elif mod:
                        out.add(mod)
            else:
                out.add(mod)
    return out


def import_graph(root: Path = SRC) -> dict[str, set[str]]:
    return {module_name(p, root): imports_of(p, root) for p in root.rglob("*.py")}


def violations(graph: dict[str, set[str]]) -> list[str]:
    """Wrong-way imports and imports of cli, each naming both modules."""
    bad = []
    for mod, deps in sorted(graph.items()):
        me = part_of(mod)
        for dep in sorted(deps):
            other = part_of(dep)
            if other == "cli" and me != "__main__":
                bad.append(f"{mod} imports {dep}: nothing may import the CLI")
            elif other != me and other != "base" and other not in ALLOWED.get(me, set()):
                bad.append(f"{mod} imports {dep}: {me} may not import {other}")
    return bad


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Import circles between modules (Tarjan's strongly connected components of size > 1)."""
    index, low, on, stack, out = {}, {}, set(), [], []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_wrong_way_imports():
    assert violations(import_graph()) == []


def test_no_import_circles():
    assert cycles(import_graph()) == []


def test_the_graph_sees_the_packages_real_imports():
    g = import_graph()
    assert "control.loop" in g and "control.controller" in g["control.loop"]
    assert "stewart._kernels" in g["stewart.workspace"]
    assert "stewart.limits" in g["service.wire"]


@pytest.mark.parametrize("where, line, culprit", [
    ("stewart/geometry.py", "from motioncue.flight.inprocess import fly\n", "stewart.geometry imports flight.inprocess"),
    ("control/loop.py", "from ..service import wire\n", "control.loop imports service.wire"),
    ("cueing/fdm.py", "import motioncue.cli\n", "cueing.fdm imports cli"),
    ("zygote_process.py", "from motioncue.cli import main\n", "zygote_process imports cli"),
    ("service/node.py", "from motioncue.flight.inprocess import FlightResult\n", "service.node imports flight.inprocess"),
])
def test_a_wrong_way_import_is_caught_and_named(tmp_path, where, line, culprit):
    import shutil

    copy = tmp_path / "motioncue"
    shutil.copytree(SRC, copy, ignore=shutil.ignore_patterns("__pycache__"))
    f = copy / where
    f.write_text(line + f.read_text())
    bad = violations(import_graph(copy))
    assert any(culprit in b for b in bad), bad


def test_a_circle_is_caught_and_named():
    g = {"control.a": {"control.b"}, "control.b": {"control.c"}, "control.c": {"control.a"}, "control.d": {"control.a"}}
    assert cycles(g) == [["control.a", "control.b", "control.c"]]
