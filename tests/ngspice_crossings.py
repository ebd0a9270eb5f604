"""ngspice's first crossings of a chip netlist, for tests that compare the engine with it."""

import subprocess

import numpy as np
from conftest import find_ngspice, require_ngspice

from cnnpath.mna import read_raw


def ngspice_crossings(tmp_path, netlist, level=1.2):
    """{node: first time ngspice's node voltage reaches ``level``} (s, linear between its
    points; nan: never) for ``netlist`` run with ``ngspice -b`` (skipped without ngspice,
    failed under CI: ``conftest.require_ngspice``)."""
    exe = require_ngspice(find_ngspice())
    (tmp_path / "chip.cir").write_text(netlist)
    p = subprocess.run([exe, "-b", "-r", "ng.raw", "chip.cir"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    names, data, _ = read_raw(tmp_path / "ng.raw")
    t, out = data[:, 0], {}
    for j, name in enumerate(names[1:], 1):
        v = data[:, j]
        hit = np.flatnonzero(v >= level)
        if not hit.size:
            out[name[2:-1]] = np.nan
            continue
        k = hit[0]
        out[name[2:-1]] = t[k - 1] + (level - v[k - 1]) * (t[k] - t[k - 1]) / (v[k] - v[k - 1])
    return out


def assert_engine_agrees(ng, sim, res):
    """Every node of ``ng`` crosses in the engine's run ``res`` of ``sim`` as in ngspice's
    (within max(0.5 ns, 0.3 %), or neither crosses); returns {node: ngspice's time} of the
    nodes that crossed."""
    crossed = {}
    for node, t_ng in ng.items():
        mine = res.crossings[sim.node_index(node)]
        if np.isnan(t_ng):
            assert np.isnan(mine), node
            continue
        assert abs(t_ng - mine) <= max(0.5e-9, 3e-3 * t_ng), (node, t_ng, mine)
        crossed[node] = t_ng
    return crossed
