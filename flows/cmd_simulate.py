"""``cnnpath simulate``: run a netlist's transient analysis; write an ngspice rawfile of the
vectors ``.save`` cards or ``--save`` patterns select, and each node's first crossing."""

import json
import time

import click
import numpy as np

from cnnpath.mna import RawWriter, Simulator
from cnnpath.mna.vectors import all_vectors, matching, saved
from cnnpath.netlist import loadclock
from cnnpath.netlist.errors import NetlistError
from cnnpath.netlist.fileio import check_writable, write_text_atomic
from cnnpath.netlist.reader import read_file

from . import crossfile
from .cliutil import SPICE_VALUE, plural, run_guarded
from .progress import Progress


def raw_variables(sim):
    """Variable names and types of the whole state vector as it is: time, then every unknown
    in the engine's order: v(node) for every node, i(branch) for every voltage source (V,
    and B with V=). ``simulate`` writes ngspice's order instead (``mna.vectors``)."""
    s = sim.system
    names = ["time"] + [f"v({n})" for n in s.nodes] + [f"i({b})" for b in s.branch_names]
    types = ["time"] + ["voltage"] * len(s.nodes) + ["current"] * len(s.branch_names)
    return names, types


SAVE_HELP = ("Write only the vectors whose names match PATTERN (a glob, case ignored, e.g. "
             "'v(n500_*)', 'i(*)'); repeatable. Given, it replaces the netlist's .save cards: "
             "the command line decides what is written without editing a large netlist.")
CROSSINGS_HELP = ("Write each node's first upward crossing time of --level (s, NaN when none) "
                  "as a .npy array, tracked while the run goes (no waveform kept): map-shaped "
                  "for a netlist from `cnnpath compile`, else flat with FILE.names.txt beside "
                  "it. Not written for a partial run.")


def wrote_lines(output, writer, crossings_file, cross, names, stats_file):
    """One ``wrote FILE: ...`` line per file a finished run wrote."""
    lines = []
    if writer is not None:
        lines.append(f"wrote {output}: {plural(writer.count, 'point')} of "
                     f"{plural(len(writer.names), 'vector')}")
    if crossings_file:
        crossed = int(np.isfinite(cross).sum())
        if names is None:
            shape = "x".join(str(n) for n in np.shape(cross))
            what = f"the map's {shape} crossing times"
        else:
            what = (f"{plural(len(names), 'crossing time')}, flat (node names in "
                    f"{crossfile.names_path(crossings_file)})")
        lines.append(f"wrote {crossings_file}: {what}; {crossed} crossed")
    if stats_file:
        lines.append(f"wrote {stats_file}: run statistics")
    return lines


def cpu_stats(cpu_setup, cpu_engine, setup_loads, engine_loads):
    """The CPU keys of ``--stats`` (docs/engine.md, "Start-up"): setup and engine without the
    libraries they loaded on first use, that loading by kind over both (``import_cpu_time``,
    ``jit_cpu_time``), and the process's CPU so far. ``*_loads``: ``loadclock.since`` from the
    start of the setup (so the setup's and the engine's together) and of the engine."""
    setup_only = {k: v - engine_loads[k] for k, v in setup_loads.items()}
    return dict(setup_cpu_time=cpu_setup - sum(setup_only.values()),
                engine_cpu_time=cpu_engine - sum(engine_loads.values()),
                import_cpu_time=setup_loads["import"], jit_cpu_time=setup_loads["jit"],
                process_cpu_time=time.process_time())


@click.command("simulate")
@click.argument("netlist", type=click.Path(dir_okay=False))
@click.option("-o", "--output", type=click.Path(dir_okay=False),
              help="Rawfile to write (ngspice format); may be left out with --crossings.")
@click.option("--save", "patterns", multiple=True, metavar="PATTERN", help=SAVE_HELP)
@click.option("--crossings", "crossings_file", type=click.Path(dir_okay=False),
              metavar="FILE.npy", help=CROSSINGS_HELP)
@click.option("--level", type=SPICE_VALUE, default=None,
              help="Crossing level of --crossings in V [default: V_W of the shipped cell "
                   "model].")
@click.option("--ascii", "ascii_", is_flag=True, help="Write the ASCII rawfile form instead of binary.")
@click.option("--stats", "stats_file", type=click.Path(dir_okay=False),
              help="Write run statistics as JSON (points, Newton iterations computed and reused, "
                   "factorizations, relaxation sweeps, wall and CPU time, the CPU of loading "
                   "libraries on first use apart).")
@click.option("--partial", is_flag=True,
              help="On Ctrl-C or a failed run, keep the points computed so far (title marked PARTIAL).")
@click.option("--max-steps", type=int, default=None, help="Refuse to go past this many time points.")
@click.option("--max-wall", type=SPICE_VALUE, default=None, help="Refuse to run longer than this many seconds.")
@click.option("-q", "--quiet", is_flag=True,
              help="No progress bar and no lines saying what was written.")
@click.option("-v", "--verbose", is_flag=True, help="Print engine statistics at the end.")
@run_guarded
def simulate_cmd(netlist, output, patterns, crossings_file, level, ascii_, stats_file, partial,
                 max_steps, max_wall, quiet, verbose):
    """Run the transient analysis (.tran) of NETLIST; write OUT.raw and/or the crossings.

    The rawfile holds what ngspice 39 writes for the netlist: every vector, or those its
    .save cards list (in their order), or those --save selects.
    """
    t_setup, cpu_setup, loads0 = time.perf_counter(), time.process_time(), loadclock.snapshot()
    if output is None and crossings_file is None:
        raise NetlistError("give --output OUT.raw, --crossings FILE.npy or both")
    if level is not None and crossings_file is None:
        raise NetlistError("--level needs --crossings FILE.npy")
    if patterns and output is None:
        raise NetlistError("--save selects the rawfile's vectors: give --output OUT.raw")
    shape = crossfile.netlist_shape(netlist) if crossings_file else None
    for path in (output, stats_file):
        if path:
            check_writable(path)  # fail now, not after the run with the rawfile written
    if crossings_file:
        crossfile.check_writable_pair(crossings_file, flat=shape is None)
    circuit = read_file(netlist)  # refuses a rawfile and what would not fit in memory
    if circuit.tran is None:
        raise NetlistError("no .tran analysis in the netlist", file=netlist)
    tr = circuit.tran
    sim = Simulator(circuit)
    cells = names = None
    if crossings_file:
        cells, names = crossfile.layout(sim, shape)
        if level is None:
            from cnnpath.devices.cell import load_params

            level = load_params(None).vw
    writer = cols = None
    if output:  # .save cards and --save patterns matter only for the rawfile
        vectors = all_vectors(sim)
        vectors = (matching(vectors, patterns) if patterns
                   else saved(vectors, circuit.saves, netlist))
        cols = None if vectors.identity else vectors.columns
        raw_names, raw_types = vectors.raw_names()
        writer = RawWriter(output, circuit.title or netlist, raw_names, raw_types, ascii=ascii_)
    bar = Progress(tr.tstop, label="simulate", quiet=quiet)
    t_setup, cpu_setup = time.perf_counter() - t_setup, time.process_time() - cpu_setup
    cpu_engine, loads1 = time.process_time(), loadclock.snapshot()
    buf = []

    def on_point(t, x):  # the engine never changes a point's vector after handing it over
        buf.append((t, x if cols is None else x[cols]))
        if len(buf) >= 256:
            flush()

    def flush():
        if buf:
            points = list(buf)
            buf.clear()  # before writing: a block cut by Ctrl-C is lost, never written twice
            writer.add_points(points)

    try:
        res = sim.tran(tr.tstep, tr.tstop, tstart=tr.tstart, tmax=tr.tmax, uic=tr.uic,
                       record=False, on_point=on_point if writer else None,
                       crossing_level=level, progress=lambda t, tstop: bar.update(t),
                       max_points=max_steps, max_wall=max_wall)
    except BaseException as e:
        bar.close()
        if writer is not None and partial:
            flush()
            writer.close(partial="interrupted" if isinstance(e, KeyboardInterrupt) else "failed")
            click.echo(f"cnnpath: partial result ({plural(writer.count, 'point')}) written to "
                       f"{output}", err=True)
        elif writer is not None:
            writer.abort()
        raise
    cpu_engine = time.process_time() - cpu_engine
    setup_loads, engine_loads = loadclock.since(loads0), loadclock.since(loads1)
    try:
        if writer is not None:
            flush()
        if crossings_file:
            crossfile.write_crossings(crossings_file, res.crossings[cells], names)
    except BaseException:
        if writer is not None:
            writer.abort()  # no rawfile without the crossings asked for beside it
        raise
    if writer is not None:
        writer.close()
    bar.close()
    st = dict(res.stats, setup_time=t_setup, **cpu_stats(cpu_setup, cpu_engine, setup_loads,
                                                         engine_loads))
    if stats_file:
        write_text_atomic(stats_file, json.dumps(st, indent=2, sort_keys=True) + "\n")
    if not quiet:
        cross = res.crossings[cells] if crossings_file else None
        for line in wrote_lines(output, writer, crossings_file, cross, names, stats_file):
            click.echo(line, err=True)
    if verbose:
        click.echo(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                            for k, v in sorted(st.items())), err=True)
