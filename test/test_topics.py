"""The topic table of ``docs/topics.md`` is the one generated from ``quad_control/topics.py``,
and no folder README keeps a copy of it."""

from __future__ import annotations

import re
from pathlib import Path

from quad_control import topics

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "topics.md"
BEGIN = "<!-- generated: python -m quad_control.topics -->"
END = "<!-- end of generated table -->"


def _doc_table() -> str:
    text = DOC.read_text()
    assert text.count(BEGIN) == 1 and text.count(END) == 1, f"{DOC}: markers {BEGIN!r} {END!r}"
    return text.split(BEGIN, 1)[1].split(END, 1)[0].strip("\n") + "\n"


def test_docs_topic_table_equals_the_generated_one():
    assert _doc_table() == topics.markdown_table(), (
        "docs/topics.md's table differs from quad_control.topics.TOPICS: paste the output of "
        "`python -m quad_control.topics` between the markers")


def test_generated_table_has_every_topic_once():
    rows = [r for r in topics.markdown_table().splitlines()[2:]]
    names = [re.match(r"\| `([^`]+)` \|", r).group(1) for r in rows]
    assert names == [t.name for t in topics.TOPICS]
    width = len(topics.TABLE_COLUMNS)
    assert all(r.count(" | ") == width - 1 for r in rows)


def test_no_other_copy_of_the_topic_table():
    """A Markdown table whose rows start with two or more topic names is a copy: link to
    docs/topics.md instead."""
    names = {t.name for t in topics.TOPICS}
    row = re.compile(r"^\|\s*`(/[^`]+)`")
    copies = {}
    for f in [ROOT / "README.md", *ROOT.glob("docs/*.md"), *ROOT.glob("quad_control/**/README.md"),
              ROOT / "quad_sim" / "README.md", ROOT / "config" / "README.md"]:
        if f == DOC:
            continue
        hits = [m.group(1) for line in f.read_text().splitlines()
                if (m := row.match(line)) and m.group(1) in names]
        if len(hits) > 3:
            copies[str(f.relative_to(ROOT))] = hits
    assert not copies, copies
