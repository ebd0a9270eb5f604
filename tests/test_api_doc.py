"""docs/api.md is a walk-through whose ```python blocks run, in order, in one namespace."""

import re
from pathlib import Path

DOC = Path(__file__).resolve().parent.parent / "docs" / "api.md"
BLOCK = re.compile(r"^```python\n(.*?)^```$", re.MULTILINE | re.DOTALL)


def blocks(text):
    """The ```python blocks of a Markdown text, in order."""
    return BLOCK.findall(text)


def test_blocks_are_found():
    text = "a\n```python\nx = 1\n```\nb\n```text\nno\n```\n```python\ny = 2\n```\n"
    assert blocks(text) == ["x = 1\n", "y = 2\n"]


def test_api_walkthrough_runs(tmp_path, monkeypatch):
    code = blocks(DOC.read_text(encoding="utf-8"))
    assert len(code) >= 10
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "api_doc"}
    for k, block in enumerate(code, 1):  # a traceback names "api.md block K", line L
        exec(compile(block, f"{DOC.name} block {k}", "exec"), namespace)
    # the files the walk-through says it writes
    for name in ("corner-path.png", "small.cir", "small-crossings.png", "small-wave.gif"):
        assert (tmp_path / name).stat().st_size > 0
