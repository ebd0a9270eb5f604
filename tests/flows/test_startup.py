"""A small job imports only what it uses: no SciPy package (its import costs about 0.3 s of
CPU, several times a small circuit's run), no numba, no plotting or sweep libraries."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from cnnpath.flows.cli import COMMANDS
from cnnpath.netlist.compile_map import write_map_netlist
from cnnpath.netlist.maps import from_free

HEAVY = ("scipy", "scipy.sparse", "scipy.linalg", "numba", "matplotlib", "networkx", "PIL",
         "distributed")

RC = """rc low-pass
v1 in 0 PULSE(0 1 1n 1n 1n 20n 50n)
r1 in out 1k
c1 out 0 10p
c2 out 0 5p
.tran 1n 30n
.end
"""


def _run_cli(args, cwd, *more):
    """``cnnpath ARGS`` (then each of ``more``) in one fresh interpreter; (the last exit code,
    the heavy modules loaded by then)."""
    code = ("import json, sys\n"
            "from cnnpath.flows.cli import main\n"
            f"for args in {[list(args), *map(list, more)]!r}:\n"
            "    sys.argv = ['cnnpath'] + args\n"
            "    try:\n        main()\n    except SystemExit as e:\n        code = e.code\n"
            f"print(json.dumps([code, sorted(m for m in {list(HEAVY)!r} if m in sys.modules)]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=cwd, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_simulate_of_a_small_rc_loads_no_scipy_package(tmp_path):
    (tmp_path / "rc.cir").write_text(RC)
    code, heavy = _run_cli(["simulate", "rc.cir", "-o", "rc.raw", "-q"], tmp_path)
    assert code == 0 and heavy == []
    assert (tmp_path / "rc.raw").stat().st_size > 0


def test_simulate_of_a_small_diode_circuit_loads_no_scipy_package(tmp_path):
    """B sources whose slopes change take the Woodbury update (LAPACK's dgetrf, dgecon and
    dgetrs on its small matrix), still without scipy.linalg."""
    net = Path(__file__).resolve().parents[1] / "reference" / "diode_jump.cir"
    code, heavy = _run_cli(["simulate", str(net), "-o", "d.raw", "-q", "--stats", "d.json"],
                           tmp_path)
    assert code == 0 and heavy == []
    assert json.loads((tmp_path / "d.json").read_text())["woodbury_columns"] > 0


def test_sparse_lu_and_kept_pivot_order_load_no_scipy_package(tmp_path):
    """SuperLU (a 150-node ladder: more unknowns than the dense LU takes) and a MOS chain's
    kept pivot order (its factors' patterns read once) run without importing scipy.sparse;
    numba comes for the chain's compiled load only (``CNNPATH_JIT=1``)."""
    lines = ["ladder", "v1 n0 0 PULSE(0 1 1n 1n 1n 20n 50n)"]
    lines += [f"r{k} n{k} n{k + 1} 100\nc{k} n{k + 1} 0 1p" for k in range(150)]
    (tmp_path / "l.cir").write_text("\n".join(lines + [".tran 1n 10n", ".end"]) + "\n")
    code, heavy = _run_cli(["simulate", "l.cir", "-o", "l.raw", "-q", "--stats", "l.json"],
                           tmp_path)
    assert code == 0 and heavy == []
    assert json.loads((tmp_path / "l.json").read_text())["factorizations"] > 0
    lines = ["chain", "vdd vdd 0 1.8", "vin i0 0 PULSE(0 1.8 0.2n 0.1n 0.1n 2n 4n)"]
    for k in range(8):
        lines += [f"mp{k} i{k + 1} i{k} vdd vdd pch w=2u l=0.18u",
                  f"mn{k} i{k + 1} i{k} 0 0 nch w=1u l=0.18u", f"c{k} i{k + 1} 0 5f"]
    lines += [".model nch nmos (level=1 vto=0.45 kp=120u)",
              ".model pch pmos (level=1 vto=-0.45 kp=40u)", ".tran 10p 3n", ".end"]
    (tmp_path / "m.cir").write_text("\n".join(lines) + "\n")
    env = dict(os.environ, CNNPATH_JIT="1")
    code = ("import sys\nfrom cnnpath.flows.cli import main\n"
            "sys.argv = ['cnnpath', 'simulate', 'm.cir', '-o', 'm.raw', '-q']\n"
            "try:\n    main()\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in sys.modules if m.startswith('scipy.sparse') and "
            "not m.startswith('scipy.sparse.linalg._dsolve') and "
            "m != 'scipy.sparse._sparsetools'),"
            " 'cnnpath.mna.lu_jit' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=tmp_path, check=True, env=env)
    assert out.stdout.split() == ["[]", "True"], out.stdout + out.stderr


def test_solve_of_a_small_map_loads_no_scipy_package(tmp_path):
    (tmp_path / "m.txt").write_text(".....\n.#.#.\n.....\n.#.#.\n.....\n")
    code, heavy = _run_cli(["solve", "m.txt", "--start", "0,0", "--target", "4,4",
                            "--json", "out.json"], tmp_path)
    assert code == 0 and heavy == []
    assert json.loads((tmp_path / "out.json").read_text())["reached"] is True


def test_the_small_rc_gives_the_same_numbers_with_scipy_imported(tmp_path):
    """The kernels loaded without their packages are SciPy's own: the rawfile is the same
    bytes when scipy.sparse and scipy.linalg are imported first."""
    (tmp_path / "rc.cir").write_text(RC)
    run = ("import sys\n{pre}sys.argv = ['cnnpath', 'simulate', 'rc.cir', '-o', '{out}', '-q']\n"
           "from cnnpath.flows.cli import main\nmain()\n")
    for pre, out in (("", "a.raw"), ("import scipy.sparse, scipy.linalg\n", "b.raw")):
        subprocess.run([sys.executable, "-c", run.format(pre=pre, out=out)], cwd=tmp_path,
                       check=True, capture_output=True,
                       env=dict(os.environ, SOURCE_DATE_EPOCH="1700000000"))
    assert (tmp_path / "a.raw").read_bytes() == (tmp_path / "b.raw").read_bytes()


def test_the_commands_help_loads_no_heavy_library(tmp_path):
    """Every command's ``--help`` (its module imported) without SciPy, numba, matplotlib or
    distributed (PIL, cheap, comes with the animate command's module)."""
    helps = [[m[len("cmd_"):], "--help"] for m, _, _ in COMMANDS]
    code, heavy = _run_cli(["--help"], tmp_path, *helps)
    assert code == 0 and [m for m in heavy if m != "PIL"] == []


def test_a_cell_array_swept_on_its_front_loads_no_scipy_package(tmp_path):
    """The front's coupling graph (``mna.front.Reach``) is built without scipy.sparse: a cell
    array whose sweeps run on the front (on at any size here) imports no SciPy package."""
    with open(tmp_path / "g.cir", "w") as out:
        write_map_netlist(from_free(np.ones((12, 12), bool)), (6, 6), out, tstop=60e-9)
    code = ("import json, sys\nfrom cnnpath.mna import Simulator\n"
            "from cnnpath.netlist.reader import read_file\n"
            "c = read_file('g.cir'); sim = Simulator(c); tr = c.tran\n"
            "sim.tran(tr.tstep, tr.tstop, uic=tr.uic, record=False)\n"
            f"print(json.dumps([sim.totals['front_solves'], sorted(m for m in {list(HEAVY)!r} "
            "if m in sys.modules)]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=tmp_path, check=True, env=dict(os.environ, CNNPATH_FRONT="1"))
    front_solves, heavy = json.loads(out.stdout.strip().splitlines()[-1])
    assert front_solves > 0 and heavy == []
