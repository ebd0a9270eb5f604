"""Docs pages whose ```python blocks run, in order, in one namespace: docs/api.md (the API
walk-through), docs/check-with-ngspice.md, docs/tutorial.md."""

import re
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[2] / "docs"
DOC = DOCS / "api.md"
BLOCK = re.compile(r"^```python\n(.*?)^```$", re.MULTILINE | re.DOTALL)


def blocks(text):
    """The ```python blocks of a Markdown text, in order."""
    return BLOCK.findall(text)


def test_blocks_are_found():
    text = "a\n```python\nx = 1\n```\nb\n```text\nno\n```\n```python\ny = 2\n```\n"
    assert blocks(text) == ["x = 1\n", "y = 2\n"]


def run_page(page, folder, monkeypatch, least=1):
    """Run the page's ```python blocks in ``folder``; return their namespace."""
    code = blocks(page.read_text(encoding="utf-8"))
    assert len(code) >= least
    monkeypatch.chdir(folder)
    namespace = {"__name__": page.stem.replace("-", "_")}
    for k, block in enumerate(code, 1):  # a traceback names "<page> block K", line L
        exec(compile(block, f"{page.name} block {k}", "exec"), namespace)
    return namespace


def test_api_walkthrough_runs(tmp_path, monkeypatch):
    run_page(DOC, tmp_path, monkeypatch, least=10)
    # the files the walk-through says it writes
    for name in ("corner-path.png", "small.cir", "small-crossings.png", "small-wave.gif"):
        assert (tmp_path / name).stat().st_size > 0


@pytest.mark.ngspice
def test_check_with_ngspice_runs(tmp_path, monkeypatch, ngspice):
    ns = run_page(DOCS / "check-with-ngspice.md", tmp_path, monkeypatch, least=5)
    assert ns["ours"].complete and ns["theirs"].complete
    assert ns["worst"] < 0.5e-9 and (tmp_path / "ng.raw").stat().st_size > 0


def test_tutorial_runs(tmp_path, monkeypatch):
    ns = run_page(DOCS / "tutorial.md", tmp_path, monkeypatch, least=8)
    assert ns["res"].reached and len(ns["rows"]) == 4
    for name in ("my-room.png", "my-room-path.png", "sweep.sqlite", "summary.csv"):
        assert (tmp_path / name).stat().st_size > 0

