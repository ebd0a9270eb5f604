"""``cnnpath demo`` solves the shipped room example and writes its two files here."""

import json

import pytest
from click.testing import CliRunner

from cnnpath.flows.cli import main as cli
from cnnpath.flows.cmd_demo import DEMO_START, DEMO_TARGET, room_map


@pytest.mark.slow
def test_demo_writes_path_and_json(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = CliRunner().invoke(cli, ["demo"])
    assert r.exit_code == 0, r.output
    doc = json.loads((tmp_path / "demo.json").read_text())
    assert doc["reached"] and doc["path"][0] == list(DEMO_START)
    assert doc["path"][-1] == list(DEMO_TARGET)
    assert doc["steps"] == doc["bfs_optimum"]
    room = room_map()
    assert all(room.free[r, c] for r, c in doc["path"])
    assert (tmp_path / "demo-path.png").read_bytes()[:4] == b"\x89PNG"
    assert f"path length {doc['steps']} steps" in r.output
    assert "eq. (5)" in r.output and "wall time" in r.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demo-path.png", "demo.json"]
