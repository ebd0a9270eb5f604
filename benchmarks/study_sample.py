"""A sweep study's throughput from a fixed sample of its cases, and the whole study's expected
wall time.

    python3 benchmarks/study_sample.py [--spec benchmarks/study-frozen.toml] [--fraction 0.1]
                                       [--workers 2] [--batch K] [--keep FILE]

``benchmarks/study-frozen.toml`` is the mismatch study's spec as it was before every drawn
chip was simulated (2700 cases), kept unchanged so that speed work is measured on the same
cases before and after. The spec is copied with its maps (from ``examples/``, where the
study's maps live) into a temporary folder, so its map names, and with them the chips'
seeds, are the study's. A fixed share of its cases (``--fraction``, drawn with a fixed seed:
the same cases every time, as whole groups of up to ``GROUP`` cases, ``sweep_run.case_groups``:
the batches a sweep forms, for any batch size dividing ``GROUP``) runs on a local Dask
cluster of ``--workers`` processes, as ``cnnpath sweep run`` runs them: ``--batch K``
one-wave chips together (the spec's ``batch``, by default ``sweep_spec.BATCH``; 1: one at a
time). Printed: cases, wall time, cases per second, the median and mean case time, the whole
study's expected wall time at that rate, the CPU time of this process and its workers (and
of this process alone: the client and the scheduler), the cluster's start and the time
spent inside the cases (the runs table's ``startup_time`` and ``busy_time``), the wall time
after the start over the busy time per worker (1: no worker waited for the others at the
end), the study's wall time these give (the start plus the cases' time scaled to the study,
over the workers: the study's hundreds of tasks, dearest first, keep every worker busy to
near its end, which a sample of a few groups cannot), and the sweep report's outcome and
overhead tables of the sample (process start, import, compile, system build, JIT).
``--keep FILE`` keeps the sample's results file.
"""

import argparse
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from cnnpath.flows import sweep_report as rep
from cnnpath.flows.sweep_db import ResultsDB, read_rows, read_runs
from cnnpath.flows.sweep_run import case_groups, case_tasks, run_tasks
from cnnpath.flows.sweep_spec import read_spec, tomllib
from cnnpath.netlist.maps import load_map
from cnnpath.version import __version__

ROOT = Path(__file__).resolve().parents[1]
SAMPLE_SEED = 2026  # the sample's cases are the same on every run
GROUP = 8  # cases drawn together (a sweep batches consecutive cases of one map and mode)


def sample(cases, fraction, group=GROUP):
    """The indices (sorted) of a fixed ``fraction`` of ``cases``, drawn as whole groups
    (``case_groups`` of up to ``group`` cases)."""
    numbered = [dict(c, index=i) for i, c in enumerate(cases)]
    groups = case_groups(numbered, None, group)
    n = max(1, round(fraction * len(cases) / statistics.fmean(len(g) for g in groups)))
    rng = np.random.default_rng(SAMPLE_SEED)
    return sorted(c["index"] for g in rng.choice(len(groups), size=n, replace=False)
                  for c in groups[g])


def _cpu():
    """CPU seconds of this process (the client and the local cluster's scheduler) and of its
    ended children (the workers, once the cluster has closed)."""
    t = os.times()
    return np.array([t.user + t.system, t.children_user + t.children_system])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spec", type=Path, default=ROOT / "benchmarks" / "study-frozen.toml")
    ap.add_argument("--maps-dir", type=Path, default=ROOT / "examples")
    ap.add_argument("--fraction", type=float, default=0.1)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--batch", type=int, help="chips solved together (default: the spec's)")
    ap.add_argument("--keep", type=Path, help="keep the sample's results file here")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        spec_path = tmp / a.spec.name
        shutil.copyfile(a.spec, spec_path)
        for m in tomllib.loads(spec_path.read_text())["maps"]:
            shutil.copyfile(a.maps_dir / m["path"], tmp / m["path"])
        spec = read_spec(spec_path, load_map)
        cases = spec.cases()
        chosen = [cases[i] for i in sample(cases, a.fraction)]
        maps = {m.name: load_map(m.path) for m in spec.maps}
        db_path = tmp / "sample.sqlite"
        db = ResultsDB(db_path, spec.digest + "-sample", spec.text, __version__)
        batch = spec.batch if a.batch is None else a.batch
        task, jobs = case_tasks(chosen, maps, spec.mode, batch)
        t0, c0 = time.perf_counter(), _cpu()
        try:
            run_tasks(task, jobs, db, workers=a.workers, say=lambda text: None,
                      cases=len(chosen))
        finally:
            db.close()
        wall, (own, cpu) = time.perf_counter() - t0, _cpu() - c0
        cpu += own
        rows, runs = read_rows(db_path), read_runs(db_path)
        if a.keep:
            shutil.copyfile(db_path, a.keep)
    times = [r["wall_time"] for r in rows]
    rate = len(rows) / wall
    run = runs[-1]
    # the study's tasks, hundreds, share the workers out evenly: its cases' time over the
    # workers, after the cluster's start (paid once)
    balanced = run["startup_time"] + run["busy_time"] * len(cases) / len(rows) / a.workers
    # how far the workers' ends lie apart: the wall time after the start over the busy time
    # per worker (1: every worker busy to the end)
    spread = (run["wall_time"] - run["startup_time"]) / (run["busy_time"] / a.workers)
    print(f"{a.spec.name}: {len(rows)} of {len(cases)} cases ({a.fraction * 100:g} % in groups "
          f"of {GROUP}, sample seed {SAMPLE_SEED}), {a.workers} workers, batch {batch}\n")
    print("| cases | wall s | cases / s | median case s | mean case s | "
          "expected study wall h | CPU s | of it this process | CPU s per case | startup s | "
          "busy s | wall after startup / (busy / workers) | study wall h, busy / workers |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    print(f"| {len(rows)} | {wall:.1f} | {rate:.3f} | {statistics.median(times):.2f} | "
          f"{statistics.fmean(times):.2f} | {len(cases) / rate / 3600:.2f} | {cpu:.1f} | "
          f"{own:.1f} | {cpu / len(rows):.2f} | {run['startup_time']:.1f} | "
          f"{run['busy_time']:.1f} | {spread:.3f} | {balanced / 3600:.2f} |\n")
    print(rep.outcome_table(rows))
    print(rep.overhead_table(rows, runs), end="")


if __name__ == "__main__":
    main()
