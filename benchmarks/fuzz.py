"""Long fuzz profile: the targets of tests/netlist/test_fuzz.py for a wall-clock budget.

    python3 benchmarks/fuzz.py [--minutes 10] [--seed 0]

Runs hypothesis rounds (random netlists, mutated reference netlists, mutated map files and
rawfiles) in turn until the budget is spent and prints a table: cases per target and the
failures found (each shrunk by hypothesis to a minimal input). Exit status 1 when anything
failed.
"""

import argparse
import sys
import time
import traceback
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from fuzzing import (any_netlists, check_map, check_netlist, check_raw, map_files,  # noqa: E402
                     mutated_netlists, raw_files)
from hypothesis import HealthCheck, given, seed, settings  # noqa: E402

ROUND = 500  # examples per hypothesis round


def targets():
    return {
        "netlist (token/random text)": (any_netlists(), check_netlist),
        "netlist (mutated reference)": (mutated_netlists(), check_netlist),
        "map file (mutated bytes/text)": (map_files(), lambda case: check_map(*case)),
        "rawfile (mutated)": (raw_files(), check_raw),
    }


def run_round(strategy, check, round_seed, counter):
    @seed(round_seed)
    @settings(max_examples=ROUND, deadline=None, database=None,
              suppress_health_check=list(HealthCheck), print_blob=False)
    @given(strategy)
    def prop(x):
        counter[0] += 1
        check(x)

    prop()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    budget = args.minutes * 60.0
    t0 = time.perf_counter()
    counts = {name: 0 for name in targets()}
    failures = []
    seed = args.seed
    while time.perf_counter() - t0 < budget:
        for name, (strategy, check) in targets().items():
            counter = [0]
            try:
                run_round(strategy, check, seed, counter)
            except Exception as e:  # a finding: keep going, report at the end
                failures.append((name, seed, "".join(traceback.format_exception_only(e)).strip()))
            counts[name] += counter[0]
            seed += 1
            if time.perf_counter() - t0 >= budget:
                break
    wall = time.perf_counter() - t0
    print(f"fuzz profile: {wall / 60:.1f} min, seeds {args.seed}..{seed - 1}")
    print(f"{'target':<32} {'cases':>10}")
    for name, n in counts.items():
        print(f"{name:<32} {n:>10}")
    print(f"{'total':<32} {sum(counts.values()):>10}")
    print(f"failures: {len(failures)}")
    for name, s, msg in failures:
        print(f"  [{name}, seed {s}] {msg[:2000]}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
