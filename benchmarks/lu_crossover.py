"""Dense against sparse LU on the Jacobians of MOS circuits: where ``sparse_lu.DENSE_MAX`` lies.

    python3 benchmarks/lu_crossover.py [--cases ringmos_35,inv_40,adder_2,adder_4,...]

For each case of benchmarks/general.py it runs the transient until ``--count`` Jacobians were
factorised, keeps them, and times one factorisation and one solve of each by LAPACK's dense
``getrf``/``getrs`` (``sparse_lu.DenseLU``) and by SuperLU (``sparse_lu.factorize_sparse``);
the table gives the unknowns and the mean CPU microseconds per Jacobian (best of ``--repeat``).
"""

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from cnnpath.mna import linsolve, sparse_lu  # noqa: E402
from cnnpath.mna.simulator import Simulator  # noqa: E402
from cnnpath.netlist.reader import read_file  # noqa: E402
from general import CASES, write_case  # noqa: E402

DEFAULT = "ringmos_35,inv_40,adder_2,sigmoid_8,adder_4,ringmos_101,inv_150"


class _Enough(Exception):
    pass


def jacobians(net, count):
    """(system, the first ``count`` Jacobian data arrays the LU path factorised)."""
    kept = []
    factor = linsolve.LinearSolver.factor

    def keep(self, data, *args):
        kept.append((self.system, data.copy()))
        if len(kept) >= count:
            raise _Enough
        return factor(self, data, *args)

    c = read_file(net)
    linsolve.LinearSolver.factor = keep
    try:
        Simulator(c).tran(c.tran.tstep, c.tran.tstop, uic=c.tran.uic)
    except _Enough:
        pass
    finally:
        linsolve.LinearSolver.factor = factor
    return kept


def per_jacobian(kept, factorize, repeat):
    """Best over ``repeat`` passes of the mean CPU microseconds of factorise + one solve."""
    best = np.inf
    for _ in range(repeat):
        start = time.process_time()
        for system, data in kept:
            factorize(system, data).solve(np.ones(system.n))
        best = min(best, (time.process_time() - start) / len(kept))
    return best * 1e6


def _dense_ok(system, data):
    """False for a matrix singular within rounding that the dense LU refuses (left out)."""
    try:
        sparse_lu.DenseLU.of(system, data)
    except RuntimeError:
        return False
    return True


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=DEFAULT)
    ap.add_argument("--count", type=int, default=40, help="Jacobians kept per case")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    print("| case | unknowns | dense (us) | sparse (us) | dense / sparse |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.cases.split(","):
            if name not in CASES:
                ap.error(f"unknown case {name!r}")
            net = Path(tmp) / f"{name}.cir"
            write_case(name, net)
            kept = [(s, d) for s, d in jacobians(net, args.count) if _dense_ok(s, d)]
            if not kept:
                print(f"| {name} | - | no LU factorisation | | |")
                continue
            dense = per_jacobian(kept, sparse_lu.DenseLU.of, args.repeat)
            sparse = per_jacobian(kept, sparse_lu.factorize_sparse, args.repeat)
            print(f"| {name} | {kept[0][0].n} | {dense:.0f} | {sparse:.0f} | "
                  f"{dense / sparse:.2f} |")


if __name__ == "__main__":
    main()
