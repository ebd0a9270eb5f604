"""``cnnpath plot ...``: the paper's static figures (frames, paths, transitions, cell, speed)."""

import json

import click
import numpy as np

from cnnpath.devices.calibrate import TABLE1_IB, TABLE1_TP
from cnnpath.devices.cell import load_params
from cnnpath.netlist.errors import CnnpathError
from cnnpath.netlist.maps import load_map

from . import plots, speed
from .plots import DEFAULT_FRAMES, MAX_FRAMES, frame_times  # noqa: F401 (kept importable here)
from .cliutil import COORD, SPICE_VALUE, SPICE_VALUES, plural, run_guarded
from .progress import Progress



PARAMS = click.option("--params", "params_file", type=click.Path(dir_okay=False),
                      help="Cell parameter file [default: the shipped calibrated one].")
QUIET = click.option("-q", "--quiet", is_flag=True, help="No progress bar.")


def _out_option(default_help):
    return click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
                        help=f"Image file to write ({default_help}).")


@click.group("plot")
def plot_group():
    """Draw the paper's figures from cnnpath's own simulations (PNG)."""


def active_interval(raw, level):
    """(first, last) V_W crossing time over the cells of a GridRaw: the wave's active
    interval; None when no cell crosses after the start."""
    from .animate import raw_crossings

    cross = raw_crossings(raw, level)
    cross = cross[np.isfinite(cross)]
    if not cross.size or cross.max() <= 0.0:
        return None
    return float(cross.min()), float(cross.max())


@plot_group.command("frames")
@click.argument("rawfile", type=click.Path(dir_okay=False))
@click.option("--map", "map_file", type=click.Path(dir_okay=False),
              help="Obstacle map of the run: its outline is drawn over the frames.")
@click.option("--times", type=SPICE_VALUES, help="Frame times, comma separated (100n,200n,...).")
@click.option("--every", type=SPICE_VALUE, help="One frame every this long.")
@click.option("--cols", type=click.IntRange(1, 12), help="Frames per row [default: up to 4, fewer for wide arrays].")
@click.option("--title", help="Figure title (the grey-scale note stays below it).")
@click.option("--params", "params_file", type=click.Path(dir_okay=False),
              help="Cell parameter file; its V_W marks the wave's active interval [default: "
                   "the shipped calibrated one].")
@_out_option("PNG, PDF or SVG by suffix")
@run_guarded
def frames_cmd(rawfile, map_file, times, every, cols, title, params_file, output):
    """Wave frames of a `cnnpath simulate` RAWFILE as grey images (Figs. 5, 6).

    0-1.8 V maps linearly to black-white. Without --times/--every, 8 frames span the wave's
    active interval: from the first cell's V_W crossing to the last one's (the run's span
    when no cell crosses).
    """
    raw = plots.GridRaw(rawfile)
    free = load_map(map_file).free if map_file else None
    active = None
    if not times and not every:
        active = active_interval(raw, load_params(params_file).vw)
    ts = frame_times(raw.tstop, times, every, active=active)
    plots.plot_frames(raw, ts, output, free=free, cols=cols, title=title)
    click.echo(f"wrote {output}: {plural(len(ts), 'frame')} of the "
               f"{raw.shape[0]}x{raw.shape[1]} array", err=True)


@plot_group.command("crossings")
@click.argument("crossings_file", metavar="CROSSINGS.npy", type=click.Path(dir_okay=False))
@click.option("--map", "map_file", type=click.Path(dir_okay=False),
              help="The run's obstacle map: its outline is drawn over the image.")
@click.option("--title", help="Figure title.")
@_out_option("PNG, PDF or SVG by suffix")
@run_guarded
def crossings_cmd(crossings_file, map_file, title, output):
    """The wave's arrival-time map from a `cnnpath simulate --crossings` file of a compiled
    array: each cell's first crossing in ns as a colour image (never crossed: white).
    """
    from .api import plot_crossings
    from .crossfile import load_crossings

    cross = load_crossings(crossings_file, grid=True)
    plots.save(plot_crossings(cross, map_file, title=title), output)
    done = np.isfinite(cross)
    click.echo(f"wrote {output}: {int(done.sum())} of {cross.size} cells of the "
               f"{cross.shape[0]}x{cross.shape[1]} array crossed", err=True)


@plot_group.command("cell")
@PARAMS
@click.option("--ib", "ibs", type=SPICE_VALUES, default="18u,19u,20u,21u,22u,23u",
              show_default=True, help="Bias lines to draw.")
@_out_option("PNG")
@run_guarded
def cell_cmd(params_file, ibs, output):
    """The cell's J(v) with the I_B lines and its stable states (Figs. 1, 4)."""
    plots.plot_cell(load_params(params_file), ibs, output)
    click.echo(f"wrote {output}", err=True)


@plot_group.command("speed")
@click.option("--json", "json_in", type=click.Path(dir_okay=False),
              help="Use the points of `cnnpath speed --json FILE` instead of simulating.")
@click.option("--ib", "ibs", type=SPICE_VALUES, default="18u,19u,20u,21u,22u,23u",
              show_default=True, help="Bias currents to measure (without --json).")
@PARAMS
@QUIET
@_out_option("PNG")
@run_guarded
def speed_cmd(json_in, ibs, params_file, quiet, output):
    """t_p and c_p against I_B beside Table 1's values."""
    if json_in:
        points = load_speed_points(json_in)
    else:
        p = load_params(params_file)
        bar = Progress(len(ibs), label="speed", quiet=quiet)
        points = []
        for k, ib in enumerate(ibs):
            points.append({"ib": ib, "tp": speed.measure_tp(p, ib)})
            bar.update(k + 1)
        bar.close()
    bad = [pt["ib"] for pt in points if not np.isfinite(pt["tp"])]
    if bad:
        raise CnnpathError("the wave failed at " + ", ".join(f"{b:g} A" for b in bad))
    plots.plot_speed(points, output, table=(TABLE1_IB, TABLE1_TP))
    click.echo(f"wrote {output}", err=True)


def load_speed_points(path):
    """[{ib, tp}] from a `cnnpath speed --json` file; CnnpathError when malformed."""
    try:
        with open(path) as f:
            doc = json.load(f)
        points = [{"ib": float(p["ib"]), "tp": float(p["tp"])} for p in doc["points"]]
    except OSError as e:
        raise CnnpathError(f"cannot read: {e.strerror}", file=path) from None
    except json.JSONDecodeError as e:
        raise CnnpathError(f"not valid JSON: {e.msg}", file=path, line=e.lineno) from None
    except (KeyError, TypeError, ValueError):
        raise CnnpathError("expected `cnnpath speed --json` output (a 'points' list of "
                           "{ib, tp})", file=path) from None
    if not points:
        raise CnnpathError("no points", file=path)
    return points


@plot_group.command("transitions")
@click.option("--ib", type=SPICE_VALUE, default="21u", show_default=True, help="Bias current.")
@PARAMS
@click.option("--cells", "n_show", type=click.IntRange(2, 12), default=6, show_default=True,
              help="How many successive cells to draw.")
@_out_option("PNG")
@run_guarded
def transitions_cmd(ib, params_file, n_show, output):
    """v(t) of successive cells along a straight front with V_W and t_p marked (Fig. 9).

    Simulates the speed measurement's strip (a chain of cells) with the circuit engine.
    """
    p = load_params(params_file)
    time, volts, cells = strip_transitions(p, ib, n_show)
    plots.plot_transitions(time, volts, cells, p.vw, output,
                           title=f"Successive transitions along a front, I_B = {ib * 1e6:g} uA")
    click.echo(f"wrote {output}", err=True)


def strip_transitions(params, ib, n_show):
    """(time, volts (P, n_show), labels) of cells FIRST.. of the t_p strip, engine run."""
    from cnnpath.devices.chain import FIRST, N_CELLS
    from cnnpath.mna import Simulator

    sim = Simulator(speed.strip_circuit(params, ib))
    last = FIRST + n_show
    k_stop = sim.node_index(f"n0_{min(last + 2, N_CELLS - 1)}")
    res = sim.tran(speed.TSTEP, speed.T_PER_CELL * N_CELLS, tmax=speed.TSTEP, uic=True,
                   options={"method": "trap", "maxord": 2},
                   stop=lambda t, v: v[k_stop] > params.vw)
    cols = [sim.node_index(f"n0_{c}") for c in range(FIRST, last)]
    time, volts = np.asarray(res.time), res.voltages[:, cols]
    cross = plots.crossings(time, volts, params.vw)
    if not np.all(np.isfinite(cross)):
        raise CnnpathError(f"the front did not travel at I_B = {ib:g} A")
    tp = np.mean(np.diff(cross))
    keep = (time >= cross[0] - 3 * tp) & (time <= cross[-1] + 3 * tp)
    return time[keep], volts[keep], [f"cell {c}" for c in range(FIRST, last)]


@plot_group.command("paths")
@click.argument("map_file", metavar="MAP", type=click.Path(dir_okay=False))
@click.option("--target", required=True, type=COORD, help="Target cell R,C (the wave source).")
@click.option("--start", "starts", required=True, multiple=True, type=COORD,
              help="Start cell R,C; repeat for several paths.")
@click.option("--mode", type=click.Choice(["one-wave", "hardware"]), default="one-wave",
              show_default=True, help="Solve mode of `cnnpath solve`.")
@PARAMS
@QUIET
@_out_option("PNG")
@run_guarded
def paths_cmd(map_file, target, starts, mode, params_file, quiet, output):
    """Paths from several starts to one target, with arrows and step counts (Figs. 7, 8)."""
    mapdata = load_map(map_file)
    paths = solve_paths(mapdata, target, starts, mode, params_file, quiet)
    plots.plot_paths(mapdata.intensity, target, paths, output)
    for start, cells, steps in paths:
        click.echo(f"start {start[0]},{start[1]}: " + (plural(steps, "step") if cells
                                                        else "no path"), err=True)
    click.echo(f"wrote {output}", err=True)


def solve_paths(mapdata, target, starts, mode, params_file, quiet):
    """[(start, path cells or [] when not reached, steps)] for each start, via flows.solve.

    One-wave mode reads every start's path from one simulated wave; hardware mode runs the
    iterative algorithm once per start.
    """
    from .solve import solve, solve_one_wave

    if mode == "one-wave":
        results = solve_one_wave(mapdata, list(starts), target, params_file)
    else:
        bar = Progress(len(starts), label="solve", quiet=quiet)
        results = []
        for k, s in enumerate(starts):
            results.append(solve([mapdata], s, [target], mode="hardware", params=params_file,
                                 progress=lambda i, n, steps, k=k:
                                 bar.update(k + min(i / n, 1.0))))
        bar.close()
    return [(tuple(s), list(r.path) if r.reached else [], r.steps)
            for s, r in zip(starts, results)]
