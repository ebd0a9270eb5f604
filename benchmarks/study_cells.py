"""Per chip of a sweep results file: how many free cells its draw leaves without a low state,
and the outcomes of its cases (docs/mismatch.md, "The study").

    python3 benchmarks/study_cells.py docs/data/mismatch-study.sqlite --maps examples \
        --sigma-j 0.1

A chip is one (map, I_B, sigmas, sample) of the file's one-wave cases; its draw is rebuilt
from the case's seed as the sweep drew it.
"""

import argparse
import os
import sqlite3
from collections import Counter

from cnnpath.netlist.compile_map import make_spec
from cnnpath.netlist.maps import load_map
from cnnpath.netlist.mismatch import Mismatch

CHIP = ("map", "ib", "sigma_j", "sigma_v", "sigma_g", "sigma_ib", "sample")


def chips(db, sigma_j=None):
    """{chip key: (seed, target, [outcome, ...])} of the file's one-wave cases."""
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    query = (f"select {', '.join(CHIP)}, seed, target_row, target_col, outcome from cases "
             "where mode = 'one-wave'" + ("" if sigma_j is None else " and sigma_j = ?")
             + f" order by {', '.join(CHIP)}")
    out = {}
    for row in con.execute(query, () if sigma_j is None else (sigma_j,)):
        key, (seed, tr, tc, outcome) = row[:len(CHIP)], row[len(CHIP):]
        out.setdefault(key, (seed, (tr, tc), []))[2].append(outcome)
    con.close()
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("db")
    ap.add_argument("--maps", default="examples", help="folder holding the file's maps")
    ap.add_argument("--sigma-j", type=float, default=None, help="only chips of this sigma_j")
    args = ap.parse_args(argv)
    maps = {}
    print("| map | I_B (uA) | sigma_j | sigma_v (mV) | sample | free cells without a low "
          "state | outcomes |")
    print("|---|---|---|---|---|---|---|")
    for key, (seed, target, outcomes) in chips(args.db, args.sigma_j).items():
        name, ib, sj, sv, sg, sib, sample = key
        m = maps.get(name) or maps.setdefault(name, load_map(os.path.join(args.maps, name)))
        mm = Mismatch(sigma_j=sj, sigma_v=sv, sigma_g=sg, sigma_ib=sib, seed=seed)
        fires = make_spec(m, target, ib=ib, mismatch=mm).cells(m.free).self_firing
        n = 0 if fires is None else int((fires & m.free).sum())
        counts = ", ".join(f"{k} {v}" for k, v in sorted(Counter(outcomes).items()))
        print(f"| {name} | {ib * 1e6:g} | {sj:g} | {sv * 1e3:g} | {sample} | "
              f"{n} of {int(m.free.sum())} | {counts} |")


if __name__ == "__main__":
    main()
