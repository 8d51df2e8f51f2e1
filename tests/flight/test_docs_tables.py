"""Numbers in the docs come from the code (issue 12.5): every generated block equals what the code computes now."""

from pathlib import Path

import pytest

from motioncue.flight import docs

ROOT = Path(__file__).resolve().parents[2]


def test_every_generated_block_in_the_docs_matches_the_code():
    """Fails naming doc:block when a number in docs/paper.md, model-units.md or controller.md is stale.

    Fix: python3 scripts/docs_tables.py --write (and read the diff: a changed number is a changed behaviour).
    """
    for doc in docs.BLOCKS:
        text = (ROOT / doc).read_text()
        assert set(docs.blocks_in(text)) == set(docs.BLOCKS[doc]), doc     # every block is marked, once
    assert docs.differences(ROOT) == []


def test_a_changed_number_is_caught_and_rewritten(tmp_path, monkeypatch):
    (tmp_path / "docs").mkdir()
    doc = tmp_path / "docs" / "x.md"
    body = "| a | 1.00 V |\n"
    text = ("intro\n<!-- BEGIN generated:t (scripts/docs_tables.py) -->\n" + body
            + "<!-- END generated:t -->\noutro 3.5 V\n")
    doc.write_text(text)
    monkeypatch.setattr(docs, "BLOCKS", {"docs/x.md": {"t": lambda c: body}})
    assert docs.differences(tmp_path, ctx=object()) == []
    doc.write_text(text.replace("1.00 V", "1.01 V"))
    assert docs.differences(tmp_path, ctx=object()) == ["docs/x.md:t"]
    fixed = docs.apply(doc.read_text(), {"t": body})
    assert fixed == text                                        # only the block changes; the prose stays
    with pytest.raises(ValueError, match="no marker for block"):
        docs.apply("no markers here\n", {"t": body})


def test_bound_formatting():
    assert docs.bound(3e-17) == "< 1e-12 m"
    assert docs.bound(4.2e-8) == "< 1e-7 m"
    assert docs.bound(0.0819) == "81.9 mm"
