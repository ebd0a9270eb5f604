"""``cnnpath solve``: find a path on the simulated chip (Fig. 3), hardware or one-wave mode."""

import glob
import json
import sys
from pathlib import Path

import click

from cnnpath.netlist.errors import MapError
from cnnpath.netlist.fileio import check_writable, write_bytes_atomic, write_text_atomic
from cnnpath.netlist.maps import load_map
from cnnpath.netlist.terrain import load_cost

from .cliutil import (COST_OPTION, K_OPTION, SPICE_VALUE, THRESHOLD_OPTION, gate_options,
                      mismatch_options, neighbour_options, plural, run_guarded)
from .controller import DIAG_DELAY, SCAN_PERIOD, T_ROW, TIE_WINDOW, TIE_WINDOW_8, Timing
from .progress import Progress
from .solve import MODE_HELP, MODES, RESETS, parse_coord, solve


def read_targets(path):
    """Targets file: one ``R,C`` per iteration; blank lines and ``#`` comments are skipped."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise MapError(f"cannot read targets: {getattr(e, 'strerror', None) or e}",
                       file=str(path)) from None
    out = []
    for n, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if line:
            out.append(parse_coord(line, "target", str(path), n))
    if not out:
        raise MapError("targets file holds no target", file=str(path))
    return out


def load_frames(map_path, maps_glob, threshold=None, k=None):
    """The map of every iteration: MAP alone, or the sorted ``--maps`` matches; MAP is then
    optional and, when given, only fixes the shape the frames must have."""
    if map_path is None and not maps_glob:
        raise MapError("give MAP or --maps GLOB")
    first = None if map_path is None else load_map(map_path, threshold, k)
    if not maps_glob:
        return [first]
    names = sorted(glob.glob(maps_glob))
    if not names:
        raise MapError(f"--maps {maps_glob!r} matches no file")
    frames = [load_map(n, threshold, k) for n in names]
    if first is not None and frames[0].shape != first.shape:
        raise MapError(f"--maps frames are {frames[0].shape[0]}x{frames[0].shape[1]}, MAP is "
                       f"{first.shape[0]}x{first.shape[1]}", file=frames[0].source)
    return frames


def summary(res):
    """Human-readable lines about a SolveResult."""
    hw = res.hardware_time
    status = "reached" if res.reached else f"NOT reached ({res.reason})"
    if res.neighbours == 8:  # compared with the optimum on the same 8-neighbour graph
        opt = "unreachable" if res.optimum_8 is None else f"length {res.optimum_8:.2f}"
        moved = f"{plural(res.steps, 'step')} of length {res.length:.2f}"
        optimum = f"8-neighbour optimum {opt}"
    else:
        opt = "unreachable" if res.bfs_optimum is None else plural(res.bfs_optimum, "step")
        moved, optimum = plural(res.steps, "step"), f"BFS optimum {opt}"
    lines = [f"{status}: {moved} in {plural(res.iterations, 'iteration')} "
             f"({res.mode} mode, {res.reset} reset); {optimum}; outcome {res.outcome}",
             f"simulated chip time {hw['total'] * 1e6:.3f} us (wave {hw['wave'] * 1e6:.3f}, "
             f"detection {hw['detection'] * 1e6:.3f}, programming "
             f"{hw['programming'] * 1e6:.3f}, settling {hw['settling'] * 1e6:.3f}, reset "
             f"{hw['reset'] * 1e6:.3f} us); eq. (5) at t_p = {res.tp * 1e9:.2f} ns: "
             f"{res.estimate_eq5 * 1e6:.3f} us",
             f"wall time {res.wall_time:.1f} s"]
    if res.neighbours == 8:
        four = "unreachable" if res.bfs_optimum is None else plural(res.bfs_optimum, "step")
        lines.insert(1, f"8 neighbours: length counts diagonal steps sqrt(2); the 4-neighbour "
                        f"BFS optimum is {four}")
    if res.closed_gates is not None:
        lines.insert(1, closed_note(res.closed_gates))
    if res.loop is not None:
        (r, c), first, again = res.loop["cell"], res.loop["first"], res.loop["again"]
        lines.insert(1, f"the robot came back to {r},{c} (path steps {first} and {again}) in "
                        "the same controller state: the walk repeats a cycle, stopped there")
    if res.cost is not None and res.cost_optimum:
        c, opt = res.cost, res.cost_optimum
        lines.insert(1, f"path cost {c:.3f} (travel time in t_p), Dijkstra optimum {opt:.3f} "
                        f"({(c / opt - 1) * 100:+.1f} %)")
    return lines


SHOW_GATES = 4


def closed_note(gates):
    """One line on why the chip found no path where BFS does (``solve.closed_gates``)."""
    if not gates:
        return ("BFS on the map finds a path and no gate on it is raised by grey levels: the "
                "wave did not travel (try another --ib)")
    shown = ", ".join(f"{g['gate']} {tuple(g['cells'][0])}-{tuple(g['cells'][1])} "
                      f"{g['ohms']:.3g} Ohm" for g in gates[:SHOW_GATES])
    more = f" and {len(gates) - SHOW_GATES} more" if len(gates) > SHOW_GATES else ""
    return (f"BFS on the map finds a path, but grey-level differences raised "
            f"{plural(len(gates), 'pass gate')} on it: {shown}{more} "
            f"(binarise with --threshold, or lower --k)")


def write_outputs(res, json_out, png_out, cost=None):
    """Write the JSON (``-``: stdout) and the PNG figure (the last iteration's map and
    target, over the ``cost`` map when given) atomically."""
    if png_out:
        from .pathplot import path_png

        write_bytes_atomic(png_out, path_png(res.mapdata, res.path, res.target,
                                             f"{plural(res.steps, 'step')} ({res.mode} mode)",
                                             None if cost is None else cost.values))
    if json_out and json_out != "-":
        write_text_atomic(json_out, json.dumps(res.to_json(), indent=2) + "\n")
    elif json_out == "-":
        click.echo(json.dumps(res.to_json(), indent=2))


# the options that shape the chip and its controller (``cnnpath bench run`` takes them too)
IB_OPTION = click.option("--ib", type=SPICE_VALUE,
                         help="Bias current I_B (A; default: the cell model's; 22u with --neighbours "
                              "8 and the default cell model, docs/path-quality.md).")
PARAMS_OPTION = click.option("--params", "params_file", metavar="FILE",
                             help="Cell parameter file.")
RESET_OPTION = click.option(
    "--reset", type=click.Choice(RESETS),
    help="Bias reset: physical (simulated, default in hardware mode) or ideal "
         "(default in one-wave mode).")
SCAN_PERIOD_OPTION = click.option("--scan-period", type=SPICE_VALUE, default=SCAN_PERIOD,
                                  show_default=True, help="Winner scan period (s).")
ROW_TIME_OPTION = click.option("--row-time", type=SPICE_VALUE, default=T_ROW, show_default=True,
                               help="Time to address one row of pass gates (s).")
DIAG_DELAY_OPTION = click.option(
    "--diag-delay", type=SPICE_VALUE, default=DIAG_DELAY, show_default=f"{DIAG_DELAY * 1e9:g}n",
    help="With --neighbours 8: a diagonal neighbour's crossing is seen this much later than "
         "an axis neighbour's (s).")
TIE_WINDOW_OPTION = click.option(
    "--tie-window", type=SPICE_VALUE, default=None,
    help="Near ties: the neighbours seen within this time (s) of the first are ranked by move "
         "length plus distance left to the target (0: the first seen wins; default: "
         f"{TIE_WINDOW * 1e9:g}n, {TIE_WINDOW_8 * 1e9:g}n with --neighbours 8).")


def controller_options(fn):
    """``--reset``, ``--scan-period``, ``--row-time``, ``--diag-delay`` and ``--tie-window``:
    the controller's options, each passed to the command under its own name."""
    for option in (TIE_WINDOW_OPTION, DIAG_DELAY_OPTION, ROW_TIME_OPTION, SCAN_PERIOD_OPTION,
                   RESET_OPTION):
        fn = option(fn)
    return fn


@click.command("solve")
@click.argument("map_path", metavar="[MAP]", required=False)
@click.option("--start", required=True, metavar="R,C", help="Start (reference) cell, zero-based.")
@click.option("--target", metavar="R,C", help="Target cell (the wave source), zero-based.")
@click.option("--mode", type=click.Choice(MODES), help=MODE_HELP)
@click.option("--json", "json_out", metavar="FILE|-", help="Write the result as JSON ('-': stdout).")
@click.option("--png", "png_out", metavar="FILE", help="Draw the map and the path.")
@click.option("--maps", "maps_glob", metavar="GLOB",
              help="Moving obstacles: sorted matches, frame k for iteration k (the last "
                   "repeats); MAP may then be omitted (given, the frames must have its shape).")
@click.option("--targets", "targets_file", metavar="FILE",
              help="Moving target: one R,C per line, line k for iteration k (the last repeats).")
@IB_OPTION
@PARAMS_OPTION
@THRESHOLD_OPTION
@K_OPTION
@COST_OPTION
@controller_options
@click.option("-q", "--quiet", is_flag=True, help="No progress bar and no summary.")
@click.option("-v", "--verbose", is_flag=True, help="Print the engine's statistics at the end.")
@neighbour_options
@run_guarded
@mismatch_options
@gate_options
def solve_cmd(map_path, start, target, mode, json_out, png_out, maps_glob, targets_file, ib,
              params_file, threshold, k, cost_file, reset, scan_period, row_time, diag_delay,
              tie_window, quiet, verbose, neighbours, diag_ron, mismatch, gates):
    """Find a path from START to TARGET on the obstacle MAP with the simulated chip; exit 1
    when there is none."""
    start = parse_coord(start, "start")
    if targets_file:
        targets = read_targets(targets_file)
    elif target is not None:
        targets = [parse_coord(target, "target")]
    else:
        raise MapError("give --target R,C or --targets FILE")
    frames = load_frames(map_path, maps_glob, threshold, k)
    cost = load_cost(cost_file, frames[0].shape) if cost_file else None
    for path in (json_out, png_out):
        if path and path != "-":
            check_writable(path)  # fail now, not after the solve with one output written
    bar = Progress(1, label="solve", quiet=quiet or json_out == "-")
    res = solve(frames, start, targets, mode=mode, params=params_file, ib=ib, reset=reset,
                threshold=threshold, k=k, mismatch=mismatch, cost=cost, neighbours=neighbours,
                diag_ron=diag_ron, gates=gates or None,
                timing=Timing(t_row=row_time, scan_period=scan_period, diag_delay=diag_delay,
                              tie_window=tie_window),
                progress=lambda done, total, n: (setattr(bar, "total", float(total)),
                                                 bar.update(done, plural(n, "step"))))
    bar.close()
    write_outputs(res, json_out, png_out, cost)
    if not quiet and json_out != "-":
        click.echo("\n".join(summary(res)))
    if verbose:
        click.echo("engine: " + " ".join(
            f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
            for k, v in sorted(res.engine.items())), err=True)
    sys.exit(0 if res.reached else 1)
