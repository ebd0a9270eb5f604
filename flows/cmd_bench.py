"""``cnnpath bench run`` and ``cnnpath bench report``: Moving AI scenario files on the chip."""

import dataclasses

import click
from click.core import ParameterSource

from cnnpath.netlist.errors import MapError
from cnnpath.netlist.fileio import check_writable, write_bytes_atomic, write_text_atomic

from .cliutil import gate_options, mismatch_options, neighbour_options, plural, run_guarded
from .cmd_solve import IB_OPTION, PARAMS_OPTION, controller_options
from .cmd_sweep import SCHEDULER_OPTION, WORKERS_OPTION, feedback
from .controller import DIAG_DELAY_4, default_tie_window
from .solve import MODES


@click.group("bench")
def bench_group():
    """Moving AI benchmark scenarios on the chip, against a software planner (docs/bench.md)."""


@bench_group.command("run")
@click.argument("scen_files", metavar="SCEN...", nargs=-1, required=True,
                type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Results database (SQLite); an existing one for the same chip options is "
                   "resumed.")
@click.option("--every", type=click.IntRange(1), metavar="K",
              help="Every K-th instance of each file (the first, the K+1-th, ...).")
@click.option("--instances", "count", type=click.IntRange(1), metavar="K",
              help="K instances of each file, spread evenly over its buckets.")
@click.option("--mode", type=click.Choice(MODES), default="one-wave", show_default=True,
              help="hardware: one wave per step; one-wave: all steps from one wave.")
@click.option("--maps-dir", type=click.Path(file_okay=False),
              help="Where the maps are when not beside the scenario file.")
@click.option("--max-side", type=click.IntRange(1), metavar="N",
              help="Do not run instances on maps with a side longer than N (outcome "
                   "too-large; maps are never cropped) [default: no limit].")
@WORKERS_OPTION
@SCHEDULER_OPTION
@IB_OPTION
@PARAMS_OPTION
@controller_options
@click.option("-q", "--quiet", is_flag=True, help="No progress bar and no summary.")
@neighbour_options
@run_guarded
@mismatch_options
@gate_options
def run_cmd(scen_files, output, every, count, mode, maps_dir, max_side, workers, scheduler, ib,
            params_file, reset, scan_period, row_time, diag_delay, tie_window, quiet, neighbours,
            diag_ron, mismatch, gates):
    """Run the instances of the scenario files not yet in the results database."""
    from cnnpath.netlist.compile_map import default_corner_bias, default_door_gain, default_ib

    from .bench_run import run_bench

    if every and count:
        raise MapError("give --every or --instances, not both")
    if workers and scheduler:
        raise MapError("give --workers or --scheduler, not both")
    check_writable(output)
    if ib is None:  # named in the options: a file of another default is not resumed
        ib = default_ib(params_file, neighbours)
    if tie_window is None:  # the same (4-neighbour files keep the 6 ns they recorded)
        tie_window = default_tie_window(neighbours)
    options = dict(mode=mode, neighbours=neighbours, ib=ib, params=params_file, reset=reset,
                   timing=dict(t_row=row_time, scan_period=scan_period, diag_delay=diag_delay,
                               tie_window=tie_window),
                   mismatch=None if mismatch is None else dataclasses.asdict(mismatch),
                   diag_ron=diag_ron, gates=gates)
    kind = (gates or {}).get("gates", "resistor")
    if neighbours == 8:  # the resolved door gain named too
        options["door_gain"] = default_door_gain(8, kind)
    else:  # and the corner bias: a 4-neighbour file of the chip before it is not resumed
        options["corner_bias"] = default_corner_bias(4, kind, params_file, ib)
    source = click.get_current_context().get_parameter_source("diag_delay")
    if neighbours == 4 and source == ParameterSource.DEFAULT:
        # the delay acts with 8 neighbours only; 4-neighbour runs keep recording the default
        # they had before 8 neighbours got their own, so their results files resume
        options["timing"]["diag_delay"] = DIAG_DELAY_4
    bar, progress, say = feedback("bench", "instances", quiet)
    try:
        ran, total, large = run_bench(scen_files, output, options, every, count, maps_dir,
                                      max_side, workers, scheduler, progress=progress, say=say)
    finally:
        bar.close()
    if not quiet:
        skipped = f", {large} too large" if large else ""
        click.echo(f"{output}: {plural(ran, 'instance')} run, {total} selected{skipped}",
                   err=True)


@bench_group.command("report")
@click.argument("results", metavar="RESULTS.sqlite", type=click.Path(dir_okay=False))
@click.option("--csv", "csv_out", metavar="FILE", help="Write the per-map, per-bucket summary "
              "as CSV.")
@click.option("--json", "json_out", metavar="FILE|-", help="Write the report as JSON ('-': "
              "stdout).")
@click.option("--png", "png_out", metavar="FILE",
              help="Picture the worst instance's path beside an optimal one.")
@run_guarded
def report_cmd(results, csv_out, json_out, png_out):
    """Summarise bench results per map and bucket: success, optimality, excess, chip time
    against the software planner's."""
    from . import bench_report as rep
    from .bench_db import read_instances, read_meta
    from .sweep_db import read_runs
    from .sweep_report import runs_table

    for path in {csv_out, png_out, json_out} - {None, "-"}:
        check_writable(path)
    rows = read_instances(results)
    if not rows:
        raise MapError("the results file holds no instance yet", file=results)
    meta = read_meta(results)
    summary = rep.summarise(rows)
    if png_out:
        write_bytes_atomic(png_out, _worst_png(rows, meta))
    if csv_out:
        write_text_atomic(csv_out, rep.to_csv(summary))
    planner = meta.get("planner", "")
    if json_out == "-":
        click.echo(rep.to_json(summary, rows, planner), nl=False)
        _say_wrote(csv_out, None, png_out)
        return
    if json_out:
        write_text_atomic(json_out, rep.to_json(summary, rows, planner))
    if summary:
        click.echo(rep.table(summary), nl=False)
        click.echo("\n" + rep.size_table(rep.by_size(rows)), nl=False)
    click.echo("\n" + rep.outcome_line(rows) + rep.too_large_line(rows)
               + f"planner: {planner}\n", nl=False)
    runs = read_runs(results, "bench")
    if runs:
        click.echo("\n" + runs_table(runs), nl=False)
    _say_wrote(csv_out, json_out, png_out)


def _say_wrote(csv_out, json_out, png_out):
    """One stderr line per file written, as ``sweep report`` says them."""
    for path, kind in ((csv_out, "the summary as CSV"), (json_out, "the report as JSON"),
                       (png_out, "the worst instance beside an optimal path (PNG)")):
        if path and path != "-":
            click.echo(f"wrote {path}: {kind}", err=True)


def _worst_png(rows, meta):
    """PNG bytes of the worst instance beside an optimal path (its map read again)."""
    import io

    from cnnpath.netlist.maps import load_map

    from . import bench_report as rep
    from .bench_run import plan

    row = rep.worst(rows)
    if row is None:
        raise MapError("no instance ran: nothing to picture (every one is too large?)")
    path = meta.get(f"map:{row['map']}")
    if path is None:
        raise MapError(f"the results file does not say where the map {row['map']} is")
    mapdata = load_map(path)
    n = meta.get("options", {}).get("neighbours", 4)
    cells = plan(mapdata.free, (row["start_row"], row["start_col"]),
                 (row["target_row"], row["target_col"]), n, path=True)[0]
    buf = io.BytesIO()
    rep.path_figure(row, mapdata, cells).savefig(buf, format="png")
    return buf.getvalue()
