"""``cnnpath animate ...``: animated GIFs of one wave or of a whole hardware-mode solve."""

import click
import numpy as np

from cnnpath.netlist.errors import CnnpathError
from cnnpath.netlist.maps import load_map

from . import animate, plots
from .cliutil import COORD, SPICE_VALUE, plural, run_guarded
from .progress import Progress, progress_bar

FRAMES = animate.FRAMES


def _common(f):
    for opt in reversed([
            click.option("--frame-ms", type=click.IntRange(20, 5000), default=80,
                         show_default=True, help="Display time of each frame (ms)."),
            click.option("-q", "--quiet", is_flag=True, help="No progress bar."),
            click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
                         help="GIF file to write.")]):
        f = opt(f)
    return f


@click.group("animate")
def animate_group():
    """Animated GIFs of trigger waves, one frame at a time (time stamp on each)."""


@animate_group.command("wave")
@click.argument("source", metavar="RAWFILE|MAP", type=click.Path(dir_okay=False))
@click.option("--map", "map_file", type=click.Path(dir_okay=False),
              help="With a RAWFILE: the run's obstacle map, drawn as an outline.")
@click.option("--target", type=COORD, help="With a MAP: the wave's source cell R,C (required).")
@click.option("--every", type=SPICE_VALUE,
              help=f"Time between frames [default: the run split into {FRAMES} frames]. "
                   "With a RAWFILE the frames end once the picture stops changing (the "
                   "settled wave is shown once, then held).")
@click.option("--tstop", type=SPICE_VALUE,
              help="With a MAP: stop time [default: the compiler's, from the target's "
                   "eccentricity]; the run also stops once the wave has filled its region.")
@click.option("--ib", type=SPICE_VALUE, help="With a MAP: bias current [default: the cell's].")
@click.option("--params", "params_file", type=click.Path(dir_okay=False),
              help="Cell parameter file (the law; with a rawfile only V_W) [default: the shipped one].")
@_common
@run_guarded
def wave_cmd(source, map_file, target, every, tstop, ib, params_file, frame_ms, quiet, output):
    """One trigger wave as an animated GIF, from a rawfile or simulated from a MAP.

    A RAWFILE (from `cnnpath simulate`) is memory-mapped and read frame by frame. A MAP is
    compiled with the wave source at --target and simulated; frames are drawn from the
    engine's accepted points as they come. Prints how many cells the front reached and when
    the last one crossed V_W.
    """
    if every is not None and every <= 0:
        raise CnnpathError("--every must be positive")
    if plots.is_rawfile(source):
        if target or tstop or ib:
            raise CnnpathError("--target/--tstop/--ib need a MAP, not a rawfile")
        raw = plots.GridRaw(source)
        free = load_map(map_file).free if map_file else None
        with progress_bar("animate", animate.FRAMES, quiet=quiet) as bar:
            gif = animate.grid_gif(raw, free, every, frame_ms, progress=bar)
        cross = animate.raw_crossings(raw, _vw(params_file))
    else:
        if target is None:
            raise CnnpathError("animate wave MAP needs --target R,C (the wave's source)")
        mapdata = load_map(source)
        free = mapdata.free
        span = tstop or _tstop(mapdata, target, params_file, ib)
        every = every or float(np.ceil(span / FRAMES / 5e-9) * 5e-9)
        gif = animate.GifFrames(mapdata.shape, free, frame_ms)
        bar = Progress(span, label="animate", quiet=quiet)
        cross, _ = animate.engine_wave(mapdata, target, gif, every, params_file, ib, span,
                                       progress=bar.update)
        bar.close()
    gif.write(output)
    click.echo(animate.completion_summary(cross, free), err=True)
    click.echo(f"wrote {output}: {plural(len(gif.frames), 'frame')}{gif.still_note()}",
               err=True)


@animate_group.command("crossings")
@click.argument("crossings_file", metavar="CROSSINGS.npy", type=click.Path(dir_okay=False))
@click.option("--map", "map_file", type=click.Path(dir_okay=False),
              help="The run's obstacle map, drawn as an outline.")
@click.option("--every", type=SPICE_VALUE,
              help=f"Time between frames [default: up to the last crossing in {FRAMES} frames].")
@_common
@run_guarded
def crossings_cmd(crossings_file, map_file, every, frame_ms, quiet, output):
    """The switched cells over time as an animated GIF, from a `cnnpath simulate --crossings`
    file of a compiled array: a cell turns white at its first crossing. No waveform is read,
    so it suits arrays whose full rawfile would be too large.
    """
    from .crossfile import load_crossings

    if every is not None and every <= 0:
        raise CnnpathError("--every must be positive")
    grid = animate.CrossingGrid(load_crossings(crossings_file, grid=True), crossings_file)
    free = load_map(map_file).free if map_file else None
    with progress_bar("animate", animate.FRAMES, quiet=quiet) as bar:
        gif = animate.grid_gif(grid, free, every, frame_ms, progress=bar)
    gif.write(output)
    click.echo(animate.completion_summary(grid.cross, free), err=True)
    click.echo(f"wrote {output}: {plural(len(gif.frames), 'frame')}{gif.still_note()}",
               err=True)


def _vw(params_file):
    from cnnpath.devices.cell import load_params

    return load_params(params_file).vw


def _tstop(mapdata, target, params_file, ib):
    from cnnpath.netlist.compile_map import make_spec

    return make_spec(mapdata, target, params_file, ib=ib).tstop


@animate_group.command("solve")
@click.argument("map_file", metavar="MAP", type=click.Path(dir_okay=False))
@click.option("--start", required=True, type=COORD, help="Start cell R,C (the robot).")
@click.option("--target", required=True, type=COORD, help="Target cell R,C (the wave source).")
@click.option("--every", type=SPICE_VALUE, default="10n", show_default=True,
              help="Chip time between frames.")
@click.option("--max-iterations", type=click.IntRange(1), default=12, show_default=True,
              help="Stop after this many iterations (keeps the GIF short).")
@click.option("--ib", type=SPICE_VALUE, help="Bias current [default: the cell's].")
@click.option("--params", "params_file", type=click.Path(dir_okay=False),
              help="Cell parameter file [default: the shipped calibrated one].")
@_common
@run_guarded
def solve_cmd(map_file, start, target, every, max_iterations, ib, params_file, frame_ms, quiet,
              output):
    """A hardware-mode solve as an animated GIF: wave, winner, reset, next wave.

    Every phase is simulated (physical bias gating); frames follow the chip's time. The path
    so far is green, the start blue, the winner magenta, the target yellow.
    """
    if every <= 0:
        raise CnnpathError("--every must be positive")
    mapdata = load_map(map_file)
    gif = animate.GifFrames(mapdata.shape, mapdata.free, frame_ms)
    bar = Progress(max_iterations, label="animate", quiet=quiet)
    path, reached = animate.solve_animation(mapdata, start, target, gif, every, params_file, ib,
                                            max_iterations, progress=bar.update)
    bar.close()
    gif.write(output)
    state = "reached the target" if reached else (
        "no path" if len(path) - 1 < max_iterations else "stopped at --max-iterations")
    click.echo(f"{plural(len(path) - 1, 'step')}, {state}; wrote {output}: "
               f"{plural(len(gif.frames), 'frame')}", err=True)
