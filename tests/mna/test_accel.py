"""The acceleration switches (mna/accel.py) and the t_p(G) tables kept for a process."""

import json
from dataclasses import replace

import numpy as np
import pytest

from cnnpath.devices.cell import load_params
from cnnpath.flows import speed
from cnnpath.mna import accel, front, jit, latent
from cnnpath.netlist import terrain


@pytest.mark.parametrize("text, value", [("0", False), ("off", False), (" No ", False),
                                         ("1", True), ("TRUE", True), ("on", True),
                                         ("", None), ("maybe", None)])
def test_the_environment_sets_each_switch(monkeypatch, text, value):
    for var in accel.VARIABLES.values():
        monkeypatch.setenv(var, text)
    assert accel.Accel.from_env() == accel.Accel(value, value, value)


def test_the_size_rules_follow_the_switches(monkeypatch):
    for var in accel.VARIABLES.values():
        monkeypatch.delenv(var, raising=False)
    assert front.enabled(front.MIN_SIZE) and not front.enabled(front.MIN_SIZE - 1)
    assert latent.enabled(latent.MIN_SIZE) and not latent.enabled(latent.MIN_SIZE - 1)
    assert jit.enabled() and not jit.forced()
    monkeypatch.setenv("CNNPATH_FRONT", "1")
    monkeypatch.setenv("CNNPATH_JIT", "0")
    assert front.enabled(1) and not jit.enabled()


def test_using_overrides_the_environment_inside_its_block(monkeypatch):
    monkeypatch.setenv("CNNPATH_FRONT", "1")
    with accel.using(accel.Accel.off()):
        assert not front.enabled(10 ** 7) and not latent.enabled(10 ** 7)
        assert not jit.enabled()
    assert front.enabled(1)


def test_a_missing_relation_is_measured_at_the_flows_level(monkeypatch):
    """Below flows nothing measures: a cell model the shipped table lacks raises, and
    ``with_tp_tables`` measures it once, keeps it, and the call goes through."""
    p = load_params()
    other = replace(p, c_i=p.c_i * 1.01)
    with pytest.raises(terrain.MissingRelation, match="speed --tp-table"):
        terrain.relation(other, p.ib)
    shipped = json.loads(terrain.TABLE.read_text())
    calls = []

    def fake_table(params, ibs):  # the shipped numbers under the other model's key
        calls.append(ibs)
        return {**shipped, "params": terrain.table_key(params)}

    monkeypatch.setattr(speed, "tp_table", fake_table)
    monkeypatch.setattr(terrain, "_KEPT", [])
    rel = speed.with_tp_tables(terrain.relation, other, p.ib)
    assert calls == [[p.ib]]
    assert np.array_equal(rel.g, terrain.relation(p, p.ib).g)
    speed.with_tp_tables(terrain.relation, other, p.ib)
    assert len(calls) == 1  # kept for the process
    terrain.relation.cache_clear()


def test_simulate_takes_the_switches_and_gives_the_same_numbers(monkeypatch):
    """``cnnpath.simulate(..., accel=...)``: the front and latent rows forced on at any size
    (they leave their counters) and everything off give the same points, times within 1e-12
    relative and waveforms within 1e-12 V (tests/mna/test_front.py's bounds)."""
    import cnnpath

    monkeypatch.delenv("CNNPATH_FRONT", raising=False)
    free = np.ones((14, 14), bool)
    circuit = cnnpath.compile_map(free, (7, 7), tstop=60e-9)
    off = cnnpath.simulate(circuit, accel=accel.Accel.off())
    on = cnnpath.simulate(circuit, accel=accel.Accel(front=True, latent=True, jit=False))
    assert len(off.time) == len(on.time)
    np.testing.assert_allclose(on.time, off.time, rtol=1e-12, atol=0.0)
    assert np.abs(off.data[:, 1:] - on.data[:, 1:]).max() <= 1e-12
    assert "latent_points" not in off.stats and on.stats.get("latent_points", 0) > 0
