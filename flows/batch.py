"""Many chips at once: one-wave solves of several chips advanced together as one system.

``solve_batch`` compiles each chip as ``solve_one_wave`` does, puts the arrays side by side
as one circuit of disconnected blocks (``netlist.stack``: the matrix is block-diagonal) and
runs the arming and the wave of every chip in one transient analysis each (the exact armed
rests of the chips the ideal reset sets at theirs, ``Chip.rests``, in one DC solve before). The engine and
its step control are unchanged: a step is the smallest any chip asks (each chip is solved at
least as finely as alone) and a Newton iteration ends when every chip's unknowns pass the
test. Each chip's stop tests (``Chip.arming``, ``Chip.flooding``) read its own block at every
accepted point; a chip whose test is met keeps its state and time as of that point (its
arming's end; its wave's crossings up to then, later ones dropped) while the others go on,
and a chip whose timeout passes is cut there as alone. Its path is then read from its own
crossings exactly as alone (``solve.one_wave_results``). A batch does not wait through
one slow chip: once at most half the chips of an analysis (arming or wave) run on, at twice
the time that happened the analysis stops and those chips run that phase again, from its
start, in a system of their own (``DEFER``); the others go on without them. The chips with
cells that have no low state (their arming launches a wave, as long as a solve, which the
others would wait through) form a system of their own; one such chip alone is solved alone.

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

from .controller import dc_rest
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
    of the rest); ``engine`` holds the engine statistics of the systems it was advanced in,
    the chip's own ``compile_time``, its share of ``build_time``, ``batch`` (chips in the
    system) and ``deferred`` (how often it ran a phase again apart, ``DEFER``)."""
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
    t1 = time.perf_counter()
    stack = _Stack(jobs)
    for j in jobs:
        j.batch = len(jobs)
    with accel.using(batch_accel()):
        todo = jobs
        while todo:  # the chips whose arming outlasted the others' armed again apart
            stack, todo = _arm(stack, todo)
        todo = [j for j in jobs if j.error is None and j.watch]
        for j in todo:
            j.armed = j.chip.x
        while todo:  # the same for the waves, from each chip's armed state
            stack, todo = _flood(stack, todo)
            for j in todo:
                j.chip.x = j.armed
    stack.retire()
    share = prep + (time.perf_counter() - t1) / len(jobs)
    for j in jobs:
        if j.error is not None:
            out[j.i] = j.error
            continue
        res = one_wave_results(j.chip, j.mapdata, j.p["starts"], j.target, j.wave,
                               (j.settle, 0.0, 0.0), j.p.get("max_iterations"),
                               j.p.get("cost"))
        engine = {**j.totals, "compile_time": j.chip.setup_time["compile_time"],
                  "build_time": j.build, "batch": j.batch,
                  "deferred": j.deferred, **(j.chip.arming_stats if j.chip.rests else {})}
        for r in res:
            r.engine = engine
            r.wall_time = j.chip.setup_time["compile_time"] + share
        out[j.i] = res


class _Stack:
    """The system of the chips ``jobs`` side by side (block k of chip ``jobs[k]``), every
    stimulus off. ``retire`` adds its engine statistics to each of its chips' ``totals``."""

    def __init__(self, jobs):
        from cnnpath.mna import Simulator

        t0 = time.perf_counter()
        self.jobs = list(jobs)
        self.sim = Simulator(stack_circuits([j.circuit for j in self.jobs]))
        heap.heap_run_arrays()  # the batch's temporaries reused on the heap, in any process
        n = self.jobs[0].chip.n_nodes
        for k, j in enumerate(self.jobs):
            j.lo, j.hi, j.k = k * n, (k + 1) * n, k
        for j in self.jobs:
            _stimulus(self.sim, j, on=False)
        build = (time.perf_counter() - t0) / len(self.jobs)
        for j in self.jobs:
            j.build += build

    def retire(self):
        for j in self.jobs:
            for key, val in self.sim.totals.items():
                j.totals[key] = j.totals.get(key, 0) + val
        self.sim = None

    def holding(self, jobs):
        """This stack if it holds exactly ``jobs``, else a new one of them (this one retired)."""
        if [id(j) for j in jobs] == [id(j) for j in self.jobs]:
            return self
        self.retire()
        return _Stack(jobs)


def batch_accel():
    """The engine's switches for a batch: those in force, the latent rows off unless they
    are switched on (their size rule counts the batch's unknowns, but each chip's wave
    moves through its whole small array as alone, where the rule leaves them off: 8
    room chips took 1.183 s of CPU per case with them, 0.674 s without, benchmarks/batch.py)."""
    cur = accel.current()
    return cur if cur.latent is not None else replace(cur, latent=False)


class _Job:
    """One chip of a batch: its problem, compiled chip and circuit, block [lo, hi) in its
    current system, outcome and the engine statistics of the systems it was advanced in."""

    def __init__(self, i, p, mapdata, target, chip):
        self.i, self.p, self.mapdata, self.target, self.chip = i, p, mapdata, target, chip
        self.circuit, chip.circuit = chip.circuit, None  # the stacks hold it now
        self.watch = one_wave_watch(p["starts"], target)
        self.lo = self.hi = self.k = None
        self.settle, self.wave, self.error = 0.0, None, None
        self.totals, self.build, self.batch, self.cross, self.stats = {}, 0.0, None, None, None
        self.armed, self.deferred = None, 0
        self.rest = None  # its exact armed rest (``_find_rests``), False: not found; None: not sought


_NOT_CHIP = ("max_iterations",)  # solve_one_wave keywords the results use, not the chip


def _chip_keywords(p):
    return {key: v for key, v in p.items() if key not in _NOT_CHIP}


DEFER = 2.0  # a chip still running at DEFER x the time half its system stopped goes apart


def _run(stack, tests, tstep, tmax, tstop, crossing_level=None):
    """One transient analysis of the chips ``tests`` holds (``tests[job]`` = (test, limit):
    test(t, v) True at an accepted point ends that chip, its state ``x`` and that time kept,
    as does a time at or past ``limit``, time None) from every chip's state ``x``, in a
    system of those chips. Once at most half of them run on, at ``DEFER`` times the time
    that happened, the analysis stops: those chips are deferred (run again, from the start,
    apart: the others no longer wait through them). A chip's crossings
    (``crossing_level``) are kept in its ``cross``. Returns ({job: time or None}, the
    deferred chips, the stack)."""
    pending = list(tests)
    stack = stack.holding(pending)
    size, half, ended = len(pending), [None], {}

    def stop(t, v):
        for j in list(pending):
            test, limit = tests[j]
            vk = v[j.lo:j.hi]
            if t >= limit:
                ended[j] = None
            elif test(t, vk):
                ended[j] = t
            else:
                continue
            j.chip.x = vk.copy()
            pending.remove(j)
        if not pending:
            return True
        if half[0] is None and 2 * len(pending) <= size:
            half[0] = t
        return half[0] is not None and t >= DEFER * half[0]

    res = stack.sim.tran(tstep, tstop, tmax=tmax, uic=True, record=False,
                         x0=np.concatenate([j.chip.x for j in stack.jobs]), stop=stop,
                         crossing_level=crossing_level)
    for j in stack.jobs:
        j.stats = res.stats  # the analysis that advanced it
        if crossing_level is not None:
            j.cross = np.asarray(res.crossings)[j.lo:j.hi]
    deferred = pending if pending and res.stopped_at is not None else []
    for j in deferred:
        j.deferred += 1
    for j in pending:
        if not deferred:  # ran to the end
            j.chip.x = res.final[j.lo:j.hi].copy()
            ended[j] = None
    return ended, deferred, stack


def _arm(stack, jobs):
    """Arm every chip (``Chip.arming``) in one analysis; a chip whose arming does not end
    within its time limit fails with the error it would raise alone. Returns (the stack it
    ends in, the chips deferred: to be armed again, from the start)."""
    stack = _find_rests(stack, [j for j in jobs if j.chip.rests and j.rest is None])
    plans = {j: j.chip.arming(j.rest) for j in jobs}
    live = {j: p for j, p in plans.items() if p is not None}
    if not live:
        return stack, []
    ended, deferred, stack = _run(stack,
                                  {j: (p[0], p[3]) for j, p in live.items()},
                                  min(j.chip.spec.tstep for j in live),
                                  min(p[2] for p in live.values()),
                                  max(p[3] for p in live.values()))
    for j, t in ended.items():
        if t is None:
            j.error = SimulationError(f"arming did not finish within {live[j][3]:g} s")
        else:
            j.settle = float(t)
    return stack, deferred


def _find_rests(stack, jobs):
    """Find the exact armed rest (``Chip.rest_state``) of the chips ``jobs`` together, the DC
    rest of a system of them (block-diagonal: each block its chip's own rest; the stack's
    other chips, their blocks started at their own, are left as they are), and keep each in
    its ``rest`` (False where it is not found: that chip's arming is simulated). Returns the
    stack it was found in."""
    if not jobs:
        return stack
    if not set(jobs) <= set(stack.jobs):
        stack = stack.holding(jobs)
    start = np.concatenate([j.chip.start_state() for j in stack.jobs])
    x, stats, wall = dc_rest(stack.sim, start)
    for j in jobs:
        j.rest = j.chip.take_rest(None if x is None else x[j.lo:j.hi].copy(), stats,
                                  wall / len(jobs))
    return stack


def _flood(stack, live):
    """The wave of every chip of ``live`` (``Chip.flooding``: chips with cells to watch and
    no error), in one analysis. Returns (the stack it ends in, the chips deferred: their
    waves to be run again from their armed state)."""
    levels = {float(j.chip.vw) for j in live}
    if len(levels) != 1:
        raise ValueError("the chips of a batch share one detection level V_W")
    plans = {j: j.chip.flooding(j.target, j.watch) for j in live}
    stack = stack.holding(live)
    for j in live:
        _stimulus(stack.sim, j, on=True)
    try:
        ended, deferred, stack = _run(stack, {j: (plans[j][0], j.chip.timeout) for j in live},
                                      *(min(j.chip.spec.tstep for j in live),) * 2,
                                      max(j.chip.timeout for j in live),
                                      crossing_level=levels.pop())
    finally:
        for j in stack.jobs:
            _stimulus(stack.sim, j, on=False)
    for j in ended:
        c = j.cross[j.chip.nodes]
        c[c > (ended[j] if ended[j] is not None else j.chip.timeout)] = np.nan
        j.wave = plans[j][1](c, ended[j], j.stats)
    return stack, deferred


def _stimulus(sim, job, on):
    """Chip ``job``'s stimulus at its target on (its pulse) or every stimulus of it off."""
    for name, wave in job.chip.stimulus(job.target if on else None):
        sim.set_source(stacked_name(name, job.k), dc=0.0, wave=wave)
