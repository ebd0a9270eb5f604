"""One batch of chips in a plain process, in a Dask worker and under a worker's environment;
and which of a sweep spec's chips fire as they are armed.

    python3 benchmarks/batch_worker.py [--size 8] [--pair 41,4,5,5] [--ib 21e-6]
                                       [--sigma-j 0.03] [--sigma-g 0.05]
    python3 benchmarks/batch_worker.py --fires [--spec benchmarks/study-frozen.toml]
    python3 benchmarks/batch_worker.py --groups 0.02 [--spec benchmarks/study-frozen.toml]

The first form solves the room's chips 0 .. size - 1 of the mismatch study's draws (as
``benchmarks/batch.py``) alone and then as one batch, in three places: this process, a
``LocalCluster`` worker (1 worker, 1 thread: the task runs in the worker's thread, with the
environment Dask gives its workers) and a fresh process with that environment
(``distributed.nanny.pre-spawn-environ``: ``MALLOC_TRIM_THRESHOLD_`` and one thread for
OpenMP, MKL and OpenBLAS). Printed per place: CPU seconds per case (``time.process_time``)
alone and batched, their ratio, minor page faults per case and the accepted points.

``--fires`` counts, per I_B, sigma_j and sigma_g of the spec, the chips with cells that have
no low state (``Chip.fires``: their arming launches a wave; a batch advances them apart
from the others).

``--groups FRACTION`` takes ``benchmarks/study_sample.py``'s sample of the spec (the same
groups of up to 8 chips) and runs each group in this process alone (``sweep_run.run_case``
per chip) and then as one batch (``sweep_run.run_cases``): CPU seconds per case of each,
their ratio, how many of its chips fire, and whether every chip's steps and outcome agree.
"""

import argparse
import collections
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))


def measure(size, pair, ib, sigma_j, sigma_g):
    """(CPU s per case alone, batched; faults per case alone, batched; points alone (mean),
    batched) of the room's chips 0 .. size - 1, after one untimed solve."""
    from batch import problems

    from cnnpath.flows.batch import solve_batch
    from cnnpath.flows.solve import solve_one_wave
    from cnnpath.netlist.maps import load_map

    room = load_map(ROOT / "examples" / "room.png")
    probs = problems(room, "room.png", pair, ib, dict(sigma_j=sigma_j, sigma_g=sigma_g,
                                                      sigma_v=0.0), size)
    solve_one_wave(**probs[0])  # the compiled kernels loaded

    def now():
        return time.process_time(), resource.getrusage(resource.RUSAGE_SELF).ru_minflt

    c0, f0 = now()
    alone = [solve_one_wave(**p)[0].engine.get("points", 0) for p in probs]
    c1, f1 = now()
    got = solve_batch(probs)
    c2, f2 = now()
    return ((c1 - c0) / size, (c2 - c1) / size, (f1 - f0) / size, (f2 - f1) / size,
            sum(alone) / size, got[0][0].engine.get("points", 0))


def in_worker(args):
    import logging

    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None, silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        return client.submit(measure, *args, pure=False).result()


def worker_environment():
    import dask

    import distributed  # noqa: F401 - its configuration holds the workers' environment

    env = dask.config.get("distributed.nanny.pre-spawn-environ", {})
    return {k: str(v) for k, v in env.items() if v is not None}


def in_environment(args):
    env = {**os.environ, **worker_environment()}
    out = subprocess.run([sys.executable, __file__, "--child", json.dumps(args)], env=env,
                         check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def fires(spec_path):
    import tempfile

    chips, firing = collections.Counter(), collections.Counter()
    with tempfile.TemporaryDirectory() as tmp:
        _, cases, maps = study_cases(spec_path, Path(tmp))
        for c in cases:
            key = (c["ib"], c["sigma_j"], c["sigma_g"])
            chips[key] += 1
            firing[key] += chip_of(c, maps).fires is not None
    print(f"{spec_path.name}: {sum(firing.values())} of {sum(chips.values())} chips fire as "
          "they are armed\n")
    print("| I_B uA | sigma_j | sigma_g | chips | that fire |")
    print("|---|---|---|---|---|")
    for k in sorted(chips):
        print(f"| {k[0] * 1e6:g} | {k[1]:g} | {k[2]:g} | {chips[k]} | {firing[k]} |")


def study_cases(spec_path, tmp):
    """(spec, its cases, maps by name) of the spec copied with its maps into ``tmp`` (the
    study's map names: its chips' seeds)."""
    import shutil

    from cnnpath.flows.sweep_spec import read_spec, tomllib
    from cnnpath.netlist.maps import load_map

    shutil.copyfile(spec_path, tmp / spec_path.name)
    for m in tomllib.loads(spec_path.read_text())["maps"]:
        shutil.copyfile(ROOT / "examples" / m["path"], tmp / m["path"])
    spec = read_spec(tmp / spec_path.name, load_map)
    return spec, spec.cases(), {m.name: load_map(m.path) for m in spec.maps}


def chip_of(case, maps):
    """The compiled (unbuilt) ``Chip`` of a sweep case."""
    from cnnpath.flows.controller import Timing
    from cnnpath.flows.solve import one_wave_chip
    from cnnpath.flows.sweep_run import _mismatch

    return one_wave_chip(maps[case["map"]], [(case["start_row"], case["start_col"])],
                         (case["target_row"], case["target_col"]), ib=case["ib"],
                         timing=Timing(scan_period=case["scan_period"]),
                         mismatch=_mismatch(case), build=False)[2]


def groups(spec_path, fraction):
    import tempfile

    from study_sample import sample

    from cnnpath.flows.sweep_run import case_groups, run_case, run_cases

    with tempfile.TemporaryDirectory() as tmp:
        spec, cases, maps = study_cases(spec_path, Path(tmp))
        chosen = [cases[i] for i in sample(cases, fraction)]
        parts = case_groups(chosen, spec.mode, 8)
        run_case(parts[0][0], maps[parts[0][0]["map"]], spec.mode)  # kernels loaded
        print(f"{spec_path.name}: {len(chosen)} cases in {len(parts)} groups\n")
        print("| map | pair | I_B uA | chips | fire | CPU s per case alone | batch | ratio "
              "| same steps, outcomes |")
        print("|---|---|---|---|---|---|---|---|---|")
        total = [0.0, 0.0]
        for g in parts:
            m = maps[g[0]["map"]]
            c0 = time.process_time()
            alone = [run_case(c, m, spec.mode) for c in g]
            c1 = time.process_time()
            batch = run_cases(g, m, spec.mode)
            c2 = time.process_time()
            total[0] += c1 - c0
            total[1] += c2 - c1
            same = all((a["steps"], a["outcome"]) == (b["steps"], b["outcome"])
                       for a, b in zip(alone, batch))
            c = g[0]
            print(f"| {c['map']} | {c['start_row']},{c['start_col']} | {c['ib'] * 1e6:g} | "
                  f"{len(g)} | {sum(chip_of(x, maps).fires is not None for x in g)} | "
                  f"{(c1 - c0) / len(g):.3f} | {(c2 - c1) / len(g):.3f} | "
                  f"{(c1 - c0) / (c2 - c1):.2f}x | {'yes' if same else 'NO'} |", flush=True)
        print(f"\nall: {total[0]:.1f} s of CPU alone, {total[1]:.1f} s in batches "
              f"({total[0] / total[1]:.2f}x)")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", type=int, default=8)
    ap.add_argument("--pair", default="41,4,5,5")
    ap.add_argument("--ib", type=float, default=21e-6)
    ap.add_argument("--sigma-j", type=float, default=0.03)
    ap.add_argument("--sigma-g", type=float, default=0.05)
    ap.add_argument("--fires", action="store_true")
    ap.add_argument("--groups", type=float, metavar="FRACTION")
    ap.add_argument("--spec", type=Path, default=ROOT / "benchmarks" / "study-frozen.toml")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        print(json.dumps(measure(*json.loads(a.child))))
        return
    if a.fires:
        fires(a.spec)
        return
    if a.groups:
        groups(a.spec, a.groups)
        return
    args = [a.size, [int(x) for x in a.pair.split(",")], a.ib, a.sigma_j, a.sigma_g]
    print(f"room.png, pair {a.pair}, I_B {a.ib * 1e6:g} uA, sigma_j {a.sigma_j:g}, sigma_g "
          f"{a.sigma_g:g}: chips 0 .. {a.size - 1} alone, then as one batch\n")
    print("| where | CPU s per case alone | batch | ratio | faults per case alone | batch "
          "| points alone (mean) | batch |")
    print("|---|---|---|---|---|---|---|---|")
    for where, run in (("this process", lambda: measure(*args)),
                       ("Dask worker (1 thread)", lambda: in_worker(args)),
                       ("a process with the worker's environment", lambda: in_environment(args))):
        ca, cb, fa, fb, pa, pb = run()
        print(f"| {where} | {ca:.3f} | {cb:.3f} | {ca / cb:.2f}x | {fa:.0f} | {fb:.0f} | "
              f"{pa:.0f} | {pb} |", flush=True)


if __name__ == "__main__":
    main()
