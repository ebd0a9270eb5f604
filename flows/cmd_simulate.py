"""``cnnpath simulate``: run a netlist's transient analysis and write an ngspice rawfile."""

import json
import os
import time

import click

from cnnpath.mna import RawWriter, Simulator
from cnnpath.netlist.errors import NetlistError
from cnnpath.netlist.fileio import check_writable, write_text_atomic
from cnnpath.netlist.limits import check_memory, netlist_bytes
from cnnpath.netlist.reader import read_file

from .cliutil import SPICE_VALUE, plural, run_guarded
from .progress import Progress


def raw_variables(sim):
    """Rawfile variable names and types: time, then every unknown in the engine's order:
    v(node) for every node, i(branch) for every voltage source (V, and B with V=)."""
    s = sim.system
    names = ["time"] + [f"v({n})" for n in s.nodes] + [f"i({b})" for b in s.branch_names]
    types = ["time"] + ["voltage"] * len(s.nodes) + ["current"] * len(s.branch_names)
    return names, types


@click.command("simulate")
@click.argument("netlist", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Rawfile to write (ngspice format).")
@click.option("--ascii", "ascii_", is_flag=True, help="Write the ASCII rawfile form instead of binary.")
@click.option("--stats", "stats_file", type=click.Path(dir_okay=False),
              help="Write run statistics as JSON (points, Newton iterations computed and reused, "
                   "factorizations, relaxation sweeps, wall time).")
@click.option("--partial", is_flag=True,
              help="On Ctrl-C or a failed run, keep the points computed so far (title marked PARTIAL).")
@click.option("--max-steps", type=int, default=None, help="Refuse to go past this many time points.")
@click.option("--max-wall", type=SPICE_VALUE, default=None, help="Refuse to run longer than this many seconds.")
@click.option("-q", "--quiet", is_flag=True, help="No progress bar.")
@click.option("-v", "--verbose", is_flag=True, help="Print engine statistics at the end.")
@run_guarded
def simulate_cmd(netlist, output, ascii_, stats_file, partial, max_steps, max_wall, quiet, verbose):
    """Run the transient analysis (.tran) of NETLIST and write OUT.raw."""
    t_setup, cpu_setup = time.perf_counter(), time.process_time()
    for path in (output, stats_file):
        if path:
            check_writable(path)  # fail now, not after the run with the rawfile written
    if os.path.isfile(netlist):
        size = os.path.getsize(netlist)
        check_memory(netlist_bytes(size), f"the netlist ({size} bytes)")
    circuit = read_file(netlist)
    if circuit.tran is None:
        raise NetlistError("no .tran analysis in the netlist", file=netlist)
    tr = circuit.tran
    sim = Simulator(circuit)
    names, types = raw_variables(sim)
    writer = RawWriter(output, circuit.title or netlist, names, types, ascii=ascii_)
    bar = Progress(tr.tstop, label="simulate", quiet=quiet)
    t_setup, cpu_setup = time.perf_counter() - t_setup, time.process_time() - cpu_setup
    cpu_engine = time.process_time()
    buf = []

    def on_point(t, x):  # the engine never changes a point's vector after handing it over
        buf.append((t, x))
        if len(buf) >= 256:
            flush()

    def flush():
        if buf:
            points = list(buf)
            buf.clear()  # before writing: a block cut by Ctrl-C is lost, never written twice
            writer.add_points(points)

    try:
        res = sim.tran(tr.tstep, tr.tstop, tstart=tr.tstart, tmax=tr.tmax, uic=tr.uic,
                       record=False, on_point=on_point,
                       progress=lambda t, tstop: bar.update(t), max_points=max_steps,
                       max_wall=max_wall)
    except BaseException as e:
        bar.close()
        if partial:
            flush()
            writer.close(partial="interrupted" if isinstance(e, KeyboardInterrupt) else "failed")
            click.echo(f"cnnpath: partial result ({plural(writer.count, 'point')}) written to "
                       f"{output}", err=True)
        else:
            writer.abort()
        raise
    cpu_engine = time.process_time() - cpu_engine
    flush()
    writer.close()
    bar.close()
    st = dict(res.stats, setup_time=t_setup, setup_cpu_time=cpu_setup, engine_cpu_time=cpu_engine)
    if stats_file:
        write_text_atomic(stats_file, json.dumps(st, indent=2, sort_keys=True) + "\n")
    if verbose:
        click.echo(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                            for k, v in sorted(st.items())), err=True)
