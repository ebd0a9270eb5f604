"""``cnnpath solve``: find a path on the simulated chip (Fig. 3), hardware or one-wave mode."""

import glob
import json
import sys
from pathlib import Path

import click

from cnnpath.netlist.errors import MapError
from cnnpath.netlist.fileio import check_writable, write_bytes_atomic, write_text_atomic
from cnnpath.netlist.maps import load_map

from .cliutil import SPICE_VALUE, mismatch_options, run_guarded
from .controller import SCAN_PERIOD, T_ROW, Timing
from .progress import Progress
from .solve import MODES, RESETS, solve


def parse_coord(text, what, file=None, line=None):
    """``R,C`` -> (r, c); MapError naming ``what`` when malformed."""
    parts = str(text).split(",")
    try:
        r, c = (int(p) for p in parts)
    except ValueError:
        raise MapError(f"malformed {what} {str(text).strip()!r} (expected R,C)",
                       file=file, line=line) from None
    return (r, c)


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


def load_frames(map_path, maps_glob):
    """The map of every iteration: MAP alone, or the sorted ``--maps`` matches (MAP's shape)."""
    first = load_map(map_path)
    if not maps_glob:
        return [first]
    names = sorted(glob.glob(maps_glob))
    if not names:
        raise MapError(f"--maps {maps_glob!r} matches no file")
    frames = [load_map(n) for n in names]
    if frames[0].shape != first.shape:
        raise MapError(f"--maps frames are {frames[0].shape[0]}x{frames[0].shape[1]}, MAP is "
                       f"{first.shape[0]}x{first.shape[1]}", file=frames[0].source)
    return frames


def summary(res):
    """Human-readable lines about a SolveResult."""
    hw = res.hardware_time
    status = "reached" if res.reached else f"NOT reached ({res.reason})"
    opt = "unreachable" if res.bfs_optimum is None else f"{res.bfs_optimum} steps"
    lines = [f"{status}: {res.steps} steps in {len(res.iterations)} iterations "
             f"({res.mode} mode, {res.reset} reset); BFS optimum {opt}",
             f"simulated chip time {hw['total'] * 1e6:.3f} us (wave {hw['wave'] * 1e6:.3f}, "
             f"detection {hw['detection'] * 1e6:.3f}, programming "
             f"{hw['programming'] * 1e6:.3f}, settling {hw['settling'] * 1e6:.3f}, reset "
             f"{hw['reset'] * 1e6:.3f} us); eq. (5) at t_p = {res.tp * 1e9:.2f} ns: "
             f"{res.estimate_eq5 * 1e6:.3f} us",
             f"wall time {res.wall_time:.1f} s"]
    return lines


def write_outputs(res, frame, target, json_out, png_out):
    """Write the JSON (``-``: stdout) and the PNG figure atomically."""
    if png_out:
        from .pathplot import path_png

        write_bytes_atomic(png_out, path_png(frame, res.path, target,
                                             f"{res.steps} steps ({res.mode} mode)"))
    if json_out and json_out != "-":
        write_text_atomic(json_out, json.dumps(res.to_json(), indent=2) + "\n")
    elif json_out == "-":
        click.echo(json.dumps(res.to_json(), indent=2))


@click.command("solve")
@click.argument("map_path", metavar="MAP")
@click.option("--start", required=True, metavar="R,C", help="Start (reference) cell, zero-based.")
@click.option("--target", metavar="R,C", help="Target cell (the wave source), zero-based.")
@click.option("--mode", type=click.Choice(MODES), default="hardware", show_default=True,
              help="hardware: one wave per step; one-wave: all steps from one wave.")
@click.option("--json", "json_out", metavar="FILE|-", help="Write the result as JSON ('-': stdout).")
@click.option("--png", "png_out", metavar="FILE", help="Draw the map and the path.")
@click.option("--maps", "maps_glob", metavar="GLOB",
              help="Moving obstacles: sorted matches, frame k for iteration k (the last repeats).")
@click.option("--targets", "targets_file", metavar="FILE",
              help="Moving target: one R,C per line, line k for iteration k (the last repeats).")
@click.option("--ib", type=SPICE_VALUE, help="Bias current I_B (A; default: the cell model's).")
@click.option("--params", "params_file", metavar="FILE", help="Cell parameter file.")
@click.option("--reset", type=click.Choice(RESETS),
              help="Bias reset: physical (simulated, default in hardware mode) or ideal.")
@click.option("--scan-period", type=SPICE_VALUE, default=SCAN_PERIOD, show_default=True,
              help="Winner scan period (s).")
@click.option("--row-time", type=SPICE_VALUE, default=T_ROW, show_default=True,
              help="Time to address one row of pass gates (s).")
@click.option("-q", "--quiet", is_flag=True, help="No progress bar and no summary.")
@click.option("-v", "--verbose", is_flag=True, help="Print the engine's statistics at the end.")
@run_guarded
@mismatch_options
def solve_cmd(map_path, start, target, mode, json_out, png_out, maps_glob, targets_file, ib,
              params_file, reset, scan_period, row_time, quiet, verbose, mismatch):
    """Find a path from START to TARGET with the simulated chip; exit 1 when there is none."""
    start = parse_coord(start, "start")
    if targets_file:
        targets = read_targets(targets_file)
    elif target is not None:
        targets = [parse_coord(target, "target")]
    else:
        raise MapError("give --target R,C or --targets FILE")
    frames = load_frames(map_path, maps_glob)
    for path in (json_out, png_out):
        if path and path != "-":
            check_writable(path)  # fail now, not after the solve with one output written
    bar = Progress(1, label="solve", quiet=quiet or json_out == "-")
    res = solve(frames, start, targets, mode=mode, params=params_file, ib=ib, reset=reset,
                timing=Timing(t_row=row_time, scan_period=scan_period), mismatch=mismatch,
                progress=lambda done, total, k: (setattr(bar, "total", float(total)),
                                                 bar.update(done, f"{k} steps")))
    bar.close()
    last = max(len(res.iterations) - 1, 0)
    write_outputs(res, frames[min(last, len(frames) - 1)],
                  targets[min(last, len(targets) - 1)], json_out, png_out)
    if not quiet and json_out != "-":
        click.echo("\n".join(summary(res)))
    if verbose:
        click.echo("engine: " + " ".join(
            f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
            for k, v in sorted(res.engine.items())), err=True)
    sys.exit(0 if res.reached else 1)
