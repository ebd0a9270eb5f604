"""Many chips at once: one-wave solves of several chips advanced together as one system.

``solve_batch`` compiles each chip as ``solve_one_wave`` does, puts the arrays side by side
as one circuit of disconnected blocks (``netlist.stack``: the matrix is block-diagonal) and
runs the arming and the wave of every chip in one transient analysis each. The engine and
its step control are unchanged: a step is the smallest any chip asks (each chip is solved at
least as finely as alone) and a Newton iteration ends when every chip's unknowns pass the
test. Each chip's stop tests (``Chip.arming``, ``Chip.flooding``) read its own block at every
accepted point; a chip whose test is met keeps its state and time as of that point (its
arming's end; its wave's crossings up to then, later ones dropped) while the others go on,
and a chip whose timeout passes is cut there as alone. Its path is then read from its own
crossings exactly as alone (``solve.one_wave_results``). The chips with cells that have no
low state (their arming launches a wave, as long as a solve, which the others would wait
through) form a system of their own; one such chip alone is solved alone.

What the results equal: every chip's crossing times lie within the crossing tolerance,
max(0.5 ns, 0.3 % of the crossing time), of solving it alone; its path is read from them as
alone, so it is the same path unless a near tie sits at the tie window's edge (then another
move, as short by the controller's ranks, may win: on the maze, and on the room's pair
76,77 at sigma_j 10 %, 6 of 8 chips took another path of the same length, docs/scale.md). tests/flows/test_batch.py checks chips whose paths
agree; ``benchmarks/batch.py`` measures it.
"""

import time
from dataclasses import replace

import numpy as np

from cnnpath.mna import accel, heap
from cnnpath.netlist.errors import CnnpathError, SimulationError
from cnnpath.netlist.stack import stack_circuits, stacked_name

from .solve import one_wave_chip, one_wave_results, one_wave_watch, solve_one_wave


def solve_batch(problems):
    """Solve the one-wave ``problems`` together: each a dict of ``solve_one_wave``'s
    keywords (``mapdata``, ``starts``, ``target``, ...; reset ideal, resistor gates), all of
    one map shape. Returns, per problem, its list of ``SolveResult`` or the ``CnnpathError``
    that ended it (a chip that fails does not stop the others).

    The chips with cells that have no low state (``Chip.fires``: the arming launches a
    wave, as long as a solve) are advanced together apart from the others, which would wait
    through that wave; such a chip alone in its batch is solved by ``solve_one_wave``. Each
    other result's ``wall_time`` is its share of its system (its own compile, an equal share
    of the rest); ``engine`` holds that system's engine statistics, the chip's own
    ``compile_time``, its share of ``build_time`` and ``batch`` (chips in the system)."""
    t0 = time.perf_counter()
    out, jobs = [None] * len(problems), []
    for i, p in enumerate(problems):
        if p.get("reset", "ideal") != "ideal":
            raise ValueError("a batch runs one-wave solves with the ideal reset")
        try:
            mapdata, target, chip = one_wave_chip(**_chip_keywords(p), build=False)
        except CnnpathError as e:
            out[i] = e
            continue
        jobs.append(_Job(i, p, mapdata, target, chip))
    firing = [j for j in jobs if j.chip.fires is not None]
    if len(firing) == 1:  # nothing to advance beside it: alone
        out[firing[0].i] = solve_one_wave(**firing[0].p)
        firing = []
    calm = [j for j in jobs if j.chip.fires is None]
    # what the compiles left: each chip's share of the loop's own time
    prep = (time.perf_counter() - t0 - sum(j.chip.setup_time["compile_time"] for j in jobs)
            - sum(r[0].wall_time for r in out if isinstance(r, list)))
    for part in (calm, firing):
        if part:
            _solve_system(part, out, prep / len(jobs))
    return out


def _solve_system(jobs, out, prep):
    """Advance the chips ``jobs`` as one system and put each one's results (or error) in
    ``out``; ``prep``: each one's share of the time before."""
    from cnnpath.mna import Simulator

    t1 = time.perf_counter()
    sim = Simulator(stack_circuits([j.chip.circuit for j in jobs]))
    heap.heap_run_arrays()  # the batch's temporaries reused on the heap, in any process
    build = time.perf_counter() - t1
    n = jobs[0].chip.n_nodes
    for k, j in enumerate(jobs):
        j.lo, j.hi, j.k = k * n, (k + 1) * n, k
        j.chip.circuit = None  # the stack holds it now
    for j in jobs:
        _stimulus(sim, j, on=False)
    with accel.using(batch_accel()):
        _arm(sim, jobs)
        _flood(sim, jobs)
    share = prep + (time.perf_counter() - t1) / len(jobs)
    for j in jobs:
        if j.error is not None:
            out[j.i] = j.error
            continue
        res = one_wave_results(j.chip, j.mapdata, j.p["starts"], j.target, j.wave,
                               (j.settle, 0.0, 0.0), j.p.get("max_iterations"),
                               j.p.get("cost"))
        engine = {**sim.totals, "compile_time": j.chip.setup_time["compile_time"],
                  "build_time": build / len(jobs), "batch": len(jobs)}
        for r in res:
            r.engine = engine
            r.wall_time = j.chip.setup_time["compile_time"] + share
        out[j.i] = res


def batch_accel():
    """The engine's switches for a batch: those in force, the latent rows off unless they
    are switched on (their size rule counts the batch's unknowns, but each chip's wave
    moves through its whole small array as alone, where the rule leaves them off: 8
    room chips took 1.183 s of CPU per case with them, 0.674 s without, benchmarks/batch.py)."""
    cur = accel.current()
    return cur if cur.latent is not None else replace(cur, latent=False)


class _Job:
    """One chip of a batch: its problem, compiled chip, block [lo, hi) and outcome."""

    def __init__(self, i, p, mapdata, target, chip):
        self.i, self.p, self.mapdata, self.target, self.chip = i, p, mapdata, target, chip
        self.watch = one_wave_watch(p["starts"], target)
        self.lo = self.hi = self.k = None
        self.settle, self.wave, self.error = 0.0, None, None


_NOT_CHIP = ("max_iterations",)  # solve_one_wave keywords the results use, not the chip


def _chip_keywords(p):
    return {key: v for key, v in p.items() if key not in _NOT_CHIP}


def _run(sim, jobs, tests, tstep, tmax, tstop, crossing_level=None):
    """One transient analysis of the batch from every chip's state ``x``: ``tests[k]`` =
    (test, limit) of chip ``jobs[k]``: test(t, v) True at an accepted point ends it (its
    state ``x`` and that time kept), as does a time at or past ``limit`` (time None). Returns
    ({k: time or None}, the engine's result)."""
    pending = set(tests)
    ended = {}
    x0 = np.concatenate([j.chip.x for j in jobs])

    def stop(t, v):
        for k in sorted(pending):
            test, limit = tests[k]
            j = jobs[k]
            vk = v[j.lo:j.hi]
            if t >= limit:
                ended[k] = None
            elif test(t, vk):
                ended[k] = t
            else:
                continue
            j.chip.x = vk.copy()
            pending.discard(k)
        return not pending

    res = sim.tran(tstep, tstop, tmax=tmax, uic=True, record=False, x0=x0, stop=stop,
                   crossing_level=crossing_level)
    for k in pending:  # ran to the batch's end
        jobs[k].chip.x = res.final[jobs[k].lo:jobs[k].hi].copy()
        ended[k] = None
    return ended, res


def _arm(sim, jobs):
    """Arm every chip (``Chip.arming``) in one analysis; a chip whose arming does not end
    within its time limit fails with the error it would raise alone."""
    plans = {k: j.chip.arming() for k, j in enumerate(jobs)}
    live = {k: p for k, p in plans.items() if p is not None}
    if not live:
        return
    ended, _ = _run(sim, jobs, {k: (p[0], p[3]) for k, p in live.items()},
                    min(jobs[k].chip.spec.tstep for k in live),
                    min(p[2] for p in live.values()), max(p[3] for p in live.values()))
    for k, t in ended.items():
        if t is None:
            jobs[k].error = SimulationError(f"arming did not finish within {live[k][3]:g} s")
        else:
            jobs[k].settle = float(t)


def _flood(sim, jobs):
    """The wave of every chip of ``jobs`` that has cells to watch and no error
    (``Chip.flooding``), in one analysis; the others rest where their arming left them."""
    live = [k for k, j in enumerate(jobs) if j.error is None and j.watch]
    if not live:
        return
    levels = {float(jobs[k].chip.vw) for k in live}
    if len(levels) != 1:
        raise ValueError("the chips of a batch share one detection level V_W")
    plans = {k: jobs[k].chip.flooding(jobs[k].target, jobs[k].watch) for k in live}
    for k in live:
        _stimulus(sim, jobs[k], on=True)
    try:
        ended, res = _run(sim, jobs, {k: (plans[k][0], jobs[k].chip.timeout) for k in live},
                          *(min(jobs[k].chip.spec.tstep for k in live),) * 2,
                          max(jobs[k].chip.timeout for k in live), crossing_level=levels.pop())
    finally:
        for k in live:
            _stimulus(sim, jobs[k], on=False)
    cross = np.asarray(res.crossings)
    for k in live:
        j = jobs[k]
        c = cross[j.lo:j.hi][j.chip.nodes]
        c[c > (ended[k] if ended[k] is not None else j.chip.timeout)] = np.nan
        j.wave = plans[k][1](c, ended[k], res.stats)


def _stimulus(sim, job, on):
    """Chip ``job``'s stimulus at its target on (its pulse) or every stimulus of it off."""
    for name, wave in job.chip.stimulus(job.target if on else None):
        sim.set_source(stacked_name(name, job.k), dc=0.0, wave=wave)
