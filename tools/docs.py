#!/usr/bin/env python3
"""The generated parts of the docs: one marker format, one check, every generator listed.

    python3 tools/docs.py --check [NAME ...]   # exit 1 and name every block that differs from the code
    python3 tools/docs.py --write [NAME ...]   # rewrite the blocks in place
    python3 tools/docs.py --show [NAME ...]    # print the blocks
    python3 tools/docs.py --list               # every generator: what it writes, and how to run the slow ones

NAME is a block name or a doc path (default: every block of :data:`BLOCKS`). A doc marks each
generated part, on lines of their own::

    <!-- BEGIN generated:NAME -->
    ...
    <!-- END generated:NAME -->

:data:`BLOCKS` holds the blocks cheap enough to check on every test run (seconds to a minute and a
half: tests/test_docs_generated.py runs ``--check``): tools/doc_blocks.py computes them, from the
code and the shipped config or from saved data files (docs/figures/bench/last.json, the
evaluation.json and omct.json files). :data:`SLOW` lists the generators that fly whole evaluations or
real-time flights; each has its own command and writes its own file (a whole file, naming its
generator), with this module's :func:`block` where a cheap part of it is checked here.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "src") not in sys.path:
    sys.path.insert(0, str(ROOT / "src"))

import doc_blocks as b  # noqa: E402

#: doc -> {block name: the function computing its text}; a block name is unique over all docs
BLOCKS = {
    "docs/paper.md": {"paper-results": b.paper_results, "paper-exp3": b.paper_exp3, "paper-mismatch": b.paper_mismatch},
    "docs/model-units.md": {"model-b": b.model_b, "model-hold": b.model_hold, "model-accel": b.model_accel},
    "docs/controller.md": {"controller-design": b.controller_design, "controller-poles": b.controller_poles,
                           "controller-antiwindup": b.controller_antiwindup, "controller-shaper": b.controller_shaper,
                           "controller-safe-refs": b.controller_safe_refs,
                           "controller-hold-guard": b.controller_hold_guard},
    "docs/scenarios.md": {"scenario-library": b.scenario_library},
    "docs/performance.md": {"bench-last": b.bench_last},
    "docs/washout.md": {"washout-keys": b.washout_keys},
    "docs/platforms.md": {"platforms-model": b.platforms_model},
    "docs/figures/cueing_numbers.md": {"cueing-numbers": b.cueing_numbers},
    "docs/figures/sweeps/paper_optimal_23.md": {"paper-optimal-23": b.paper_optimal_23},
    "docs/figures/sweeps/full-size_optimal_23.md": {"full-size-optimal-23": b.full_size_optimal_23},
    "docs/figures/sweeps/full-size_lookahead.md": {"full-size-lookahead": b.full_size_lookahead},
    "docs/figures/sweeps/paper_lookahead.md": {"paper-lookahead": b.paper_lookahead},
}

#: the generators too slow for the check: what each writes, and its command (each takes ``--help``)
SLOW = {
    "docs/platforms.md": "PYTHONPATH=src python3 tools/platforms_doc.py --zenoh    # minutes: flies every scenario",
    "docs/effects_figures.md": "PYTHONPATH=src python3 tools/effects_docs.py    # flies every scenario with effects",
    "docs/figures/cueing_numbers.md, docs/figures/evaluate/, docs/figures/omct/":
        "PYTHONPATH=src python3 tools/cueing_figures.py    # evaluate and omct of both profiles: hours",
    "docs/figures/evaluate_timing.md": "PYTHONPATH=src python3 tools/cueing_figures.py --timing",
    "docs/figures/mpc_bound.md": "PYTHONPATH=src python3 tools/mpc_bound.py    # the MPC with an oracle",
    "docs/figures/realtime_full-size.md": "PYTHONPATH=src python3 tools/realtime_doc.py    # real-time flights",
    "docs/figures/bench/last.json (read by bench-last)": "motioncue bench --runs 3 --json",
    "docs/figures/sweeps/full-size_lookahead/ (read by full-size-lookahead)":
        "PYTHONPATH=src python3 tools/lookahead_sweep.py --platform full-size    # 5 evaluations of 23 flights",
    "docs/figures/sweeps/paper_lookahead/ (read by paper-lookahead)":
        "PYTHONPATH=src python3 tools/lookahead_sweep.py --platform paper --trust 1.0 --trust 2.0",
    "docs/figures/sweeps/full-size_lookahead.md, its forecast table":
        "PYTHONPATH=src python3 tools/lookahead_sweep.py --fidelity",
}

BEGIN, END = "<!-- BEGIN generated:{} -->", "<!-- END generated:{} -->"
_NAME = r"[a-z0-9][a-z0-9-]*"
_BLOCK = re.compile(r"^<!-- BEGIN generated:(?P<name>" + _NAME + r") -->\n(?P<body>.*?)^<!-- END generated:(?P=name) -->$",
                    re.S | re.M)
_ANY_MARK = re.compile(r"^[ \t]*<!--\s*(BEGIN|END)\s+generated\b.*?-->", re.M)   # a line of its own


def block(name: str, body: str) -> str:
    """The marked block ``name`` with ``body`` (which ends in a newline), without a newline after the end marker."""
    return f"{BEGIN.format(name)}\n{body}{END.format(name)}"


def blocks_in(text: str) -> dict[str, str]:
    """The generated blocks marked in ``text``: name -> body."""
    return {m.group("name"): m.group("body") for m in _BLOCK.finditer(text)}


def apply(text: str, blocks: dict[str, str]) -> str:
    """``text`` with each marked block's body replaced; a block the text does not mark is an error."""
    missing = sorted(set(blocks) - set(blocks_in(text)))
    if missing:
        raise ValueError(f"no marker for block(s) {', '.join(missing)}")
    return _BLOCK.sub(lambda m: block(m.group("name"), blocks.get(m.group("name"), m.group("body"))), text)


def stray_markers(text: str) -> list[str]:
    """Marker lines in ``text`` that are not the first or last line of a well-formed block: another
    format, unpaired, or inside another block (a marker quoted within a line of prose is none)."""
    ok = set()
    for m in _BLOCK.finditer(text):
        ok |= {m.start(), m.end() - len(END.format(m.group("name")))}
    return [m.group(0) for m in _ANY_MARK.finditer(text) if m.start() not in ok]


def select(names: list[str] | None) -> dict[str, list[str]]:
    """doc -> the block names chosen by ``names`` (block names or doc paths; None: all)."""
    if not names:
        return {doc: list(bl) for doc, bl in BLOCKS.items()}
    known = {n for bl in BLOCKS.values() for n in bl}
    unknown = [n for n in names if n not in known and n not in BLOCKS]
    if unknown:
        raise SystemExit(f"unknown block or doc: {', '.join(unknown)} (tools/docs.py --list names them)")
    out = {}
    for doc, bl in BLOCKS.items():
        chosen = list(bl) if doc in names else [n for n in bl if n in names]
        if chosen:
            out[doc] = chosen
    return out


def render(doc: str, ctx: b.Context, names: list[str] | None = None) -> dict[str, str]:
    """The generated blocks of ``doc`` (a key of :data:`BLOCKS`; ``names``: only those), computed now."""
    return {n: fn(ctx) for n, fn in BLOCKS[doc].items() if names is None or n in names}


def differences(root: Path, ctx: b.Context | None = None, names: list[str] | None = None) -> list[str]:
    """``doc:block`` for every chosen block whose text differs from what the code computes, and
    ``doc: ...`` for a marker a doc lacks or has in another form."""
    ctx = ctx or b.Context()
    out = []
    for doc, chosen in select(names).items():
        text = (root / doc).read_text()
        have = blocks_in(text)
        out += [f"{doc}: marker {s!r} is not part of a block {BEGIN.format('NAME')} ... {END.format('NAME')}"
                for s in stray_markers(text)]
        out += [f"{doc}: block {n!r} is marked but not generated (tools/docs.py BLOCKS)"
                for n in sorted(set(have) - set(BLOCKS[doc]))]
        for name, body in render(doc, ctx, chosen).items():
            if name not in have:
                out.append(f"{doc}:{name} (no marker)")
            elif have[name] != body:
                out.append(f"{doc}:{name}")
    return out


def main(argv: list[str] | None = None, root: Path = ROOT) -> int:
    """The command: ``--check``, ``--write``, ``--show`` or ``--list`` (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--write", action="store_true", help="rewrite the generated blocks in place")
    g.add_argument("--check", action="store_true", help="exit 1 when a block differs from the code")
    g.add_argument("--show", action="store_true", help="print the blocks")
    g.add_argument("--list", action="store_true", help="list every generator and what it writes")
    ap.add_argument("names", nargs="*", metavar="NAME", help="block names or doc paths (default: all)")
    a = ap.parse_args(argv)
    if a.list:
        for doc, bl in BLOCKS.items():
            print(f"{doc}: {', '.join(bl)} (tools/docs.py)")
        for doc, cmd in SLOW.items():
            print(f"{doc}: {cmd}")
        return 0
    ctx = b.Context()
    if a.check:
        bad = differences(root, ctx, a.names)
        for d in bad:
            print(f"differs from the code: {d}", file=sys.stderr)
        if bad:
            print("fix: python3 tools/docs.py --write [NAME ...], and read the diff: a changed number is a "
                  "changed behaviour", file=sys.stderr)
        return 1 if bad else 0
    for doc, chosen in select(a.names).items():
        blocks = render(doc, ctx, chosen)
        if a.show:
            for name, body in blocks.items():
                print(f"--- {doc}:{name}\n{body}")
        else:
            p = root / doc
            p.write_text(apply(p.read_text(), blocks))
            print(f"wrote {doc} ({', '.join(blocks)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
