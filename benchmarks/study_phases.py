"""Where a sweep study's CPU goes, per group of ``benchmarks/study_sample.py``'s sample.

    python3 benchmarks/study_phases.py [--spec benchmarks/study-frozen.toml] [--fraction 0.02]

Each group of the sample (the batches a sweep forms: up to 8 chips of one pair and I_B) runs
in this process as a sweep's task runs it (``sweep_run.run_cases``), after one untimed case
(the compiled kernels loaded). CPU seconds per case (``time.process_time``, each phase
without the phases inside it) of: each chip's compile (``solve.one_wave_chip``: the
mismatch draw, the cell arrays, the circuit), the systems' builds (``batch._Stack``), the
arming and the wave (``batch._arm``, ``batch._flood``: the transient analyses), a firing
chip solved alone (its whole solve), reading each chip's path from its crossings
(``solve.one_wave_results``), the rest of the task (the rows), pickling the task's
arguments and rows both ways (what Dask sends) and writing the rows to a results file.
Dask's scheduling is what ``study_sample.py``'s CPU time adds to this.
"""

import argparse
import pickle
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

PHASES = ("compile", "build", "arming", "wave", "alone", "path", "rows", "pickle", "write")


class Phases:
    """CPU seconds per phase, each without the phases timed inside it."""

    def __init__(self):
        self.total, self._open = dict.fromkeys(PHASES, 0.0), []

    def wrap(self, name, fn):
        def timed(*args, **kw):
            self._open.append([time.process_time(), 0.0])
            try:
                return fn(*args, **kw)
            finally:
                t0, inner = self._open.pop()
                spent = time.process_time() - t0
                self.total[name] += spent - inner
                if self._open:
                    self._open[-1][1] += spent
        return timed


def instrument(phases, fired):
    """Time the batch's phases (module globals, as ``flows.batch`` calls them); ``fired``
    collects whether each compiled chip fires as armed."""
    from cnnpath.flows import batch

    compile_chip = batch.one_wave_chip

    def one_wave_chip(*args, **kw):
        out = compile_chip(*args, **kw)
        fired.append(out[2].fires is not None)
        return out

    batch.one_wave_chip = phases.wrap("compile", one_wave_chip)
    batch._Stack.__init__ = phases.wrap("build", batch._Stack.__init__)
    batch._arm = phases.wrap("arming", batch._arm)
    batch._flood = phases.wrap("wave", batch._flood)
    batch.solve_one_wave = phases.wrap("alone", batch.solve_one_wave)
    batch.one_wave_results = phases.wrap("path", batch.one_wave_results)


def main(argv=None):
    from batch_worker import study_cases
    from study_sample import sample

    from cnnpath.flows.sweep_db import ResultsDB
    from cnnpath.flows.sweep_run import case_groups, run_case, run_cases
    from cnnpath.version import __version__

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spec", type=Path, default=ROOT / "benchmarks" / "study-frozen.toml")
    ap.add_argument("--fraction", type=float, default=0.02)
    a = ap.parse_args(argv)
    _keep_originals()
    with tempfile.TemporaryDirectory() as tmp:
        spec, cases, maps = study_cases(a.spec, Path(tmp))
        chosen = [cases[i] for i in sample(cases, a.fraction)]
        groups = case_groups(chosen, spec.mode, spec.batch)
        run_case(groups[0][0], maps[groups[0][0]["map"]], spec.mode)  # kernels loaded
        db = ResultsDB(Path(tmp) / "r.sqlite", spec.digest, spec.text, __version__)
        print(f"{a.spec.name}: {len(chosen)} cases in {len(groups)} groups of up to "
              f"{spec.batch}; CPU s per case\n")
        print("| map | pair | I_B uA | chips | fire | " + " | ".join(PHASES) + " | total |")
        print("|---|---|---|---|---|" + "---|" * (len(PHASES) + 1))
        every, n = dict.fromkeys(PHASES, 0.0), 0
        for g in groups:
            phases, fired = Phases(), []
            instrument(phases, fired)
            args = (g, maps[g[0]["map"]], spec.mode, None)
            c0 = time.process_time()
            rows = phases.wrap("rows", run_cases)(*args)
            phases.wrap("pickle", _both_ways)((run_cases, args), rows)
            phases.wrap("write", db.add)(rows)
            total = time.process_time() - c0
            _restore()
            c = g[0]
            print(f"| {c['map']} | {c['start_row']},{c['start_col']} | {c['ib'] * 1e6:g} | "
                  f"{len(g)} | {sum(fired)} | "
                  + " | ".join(f"{phases.total[p] / len(g):.3f}" for p in PHASES)
                  + f" | {total / len(g):.3f} |", flush=True)
            for p in PHASES:
                every[p] += phases.total[p]
            n += len(g)
        db.close()
    whole = sum(every.values())
    print(f"| all | | | {n} | | " + " | ".join(f"{every[p] / n:.3f}" for p in PHASES)
          + f" | {whole / n:.3f} |")
    print("| share | | | | | " + " | ".join(f"{every[p] / whole:.1%}" for p in PHASES)
          + " | |")


_ORIGINAL = {}


def _restore():
    """Undo ``instrument`` (each group is timed afresh)."""
    from cnnpath.flows import batch

    for name, value in _ORIGINAL.items():
        if name == "_Stack.__init__":
            batch._Stack.__init__ = value
        else:
            setattr(batch, name, value)


def _keep_originals():
    from cnnpath.flows import batch

    for name in ("one_wave_chip", "_arm", "_flood", "solve_one_wave", "one_wave_results"):
        _ORIGINAL[name] = getattr(batch, name)
    _ORIGINAL["_Stack.__init__"] = batch._Stack.__init__


def _both_ways(*what):
    """Each of ``what`` pickled and read back, as Dask sends a task and its result."""
    return [pickle.loads(pickle.dumps(w, protocol=pickle.HIGHEST_PROTOCOL)) for w in what]


if __name__ == "__main__":
    main()
