"""``cnnpath sweep run`` and ``cnnpath sweep report``: Monte-Carlo and parameter sweeps."""

import click

from cnnpath.netlist.errors import MapError
from cnnpath.netlist.fileio import check_writable, write_bytes_atomic, write_text_atomic

from .cliutil import run_guarded
from .progress import Progress


# where the cases run (``cnnpath bench run`` takes the same)
WORKERS_OPTION = click.option("--workers", type=click.IntRange(1),
                              help="Local worker processes [default: one per core].")
SCHEDULER_OPTION = click.option(
    "--scheduler", metavar="ADDRESS",
    help="An existing Dask scheduler (tcp://host:8786, tls://...; TLS settings from Dask's "
         "configuration) instead of a local cluster.")


@click.group("sweep")
def sweep_group():
    """Many independent path solves (maps x pairs x parameter grid x chips) on Dask."""


@sweep_group.command("run")
@click.argument("spec_file", metavar="SPEC.toml", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Results database (SQLite); an existing one for the same spec is resumed.")
@WORKERS_OPTION
@SCHEDULER_OPTION
@click.option("-q", "--quiet", is_flag=True, help="No progress bar and no summary.")
@run_guarded
def run_cmd(spec_file, output, workers, scheduler, quiet):
    """Run every case of SPEC.toml not yet in the results database."""
    from cnnpath.netlist.maps import load_map

    from .sweep_run import run_sweep
    from .sweep_spec import read_spec

    if workers and scheduler:
        raise MapError("give --workers or --scheduler, not both")
    spec = read_spec(spec_file, load_map)
    check_writable(output)
    bar, progress, say = feedback("sweep", "cases", quiet)
    try:
        ran, total = run_sweep(spec, output, load_map, workers=workers, scheduler=scheduler,
                               progress=progress, say=say)
    finally:
        bar.close()
    if not quiet:
        click.echo(f"{output}: {ran} case{'s' if ran != 1 else ''} run, {total} in the spec",
                   err=True)


def feedback(label, unit, quiet):
    """(bar, progress, say) of a run on Dask: a progress bar, its ``progress(done, total)``
    (``unit`` names what is counted) and ``say(text)`` for stderr; silent when ``quiet``."""
    bar = Progress(1, label=label, quiet=quiet)

    def progress(done, total):
        bar.total = float(total)
        bar.update(done, f"{done}/{total} {unit}")

    say = (lambda text: None) if quiet else (lambda text: click.echo(text, err=True))
    return bar, progress, say


@sweep_group.command("report")
@click.argument("results", metavar="RESULTS.sqlite", type=click.Path(dir_okay=False))
@click.option("--csv", "csv_out", metavar="FILE", help="Write the summary as CSV.")
@click.option("--png", "png_out", metavar="FILE",
              help="Plot success and optimality against each varying sigma.")
@click.option("--json", "json_out", metavar="FILE|-", help="Write the summary as JSON ('-': stdout).")
@run_guarded
def report_cmd(results, csv_out, png_out, json_out):
    """Summarise a results database per grid point (success with a 95 % Wilson interval)."""
    from . import sweep_report as rep
    from .sweep_db import read_rows, read_runs

    for path in (csv_out, png_out, json_out):
        if path and path != "-":
            check_writable(path)
    rows = read_rows(results)
    if not rows:
        raise MapError("the results file holds no case yet", file=results)
    summary = rep.summarise(rows)
    if csv_out:
        write_text_atomic(csv_out, rep.to_csv(summary))
    if json_out == "-":
        click.echo(rep.to_json(summary), nl=False)
    elif json_out:
        write_text_atomic(json_out, rep.to_json(summary))
    if png_out:
        import io

        buf = io.BytesIO()
        rep.figure(summary).savefig(buf, format="png", dpi=120)
        write_bytes_atomic(png_out, buf.getvalue())
    wrote = [f"wrote {path}: the summary as {kind}" for path, kind in
             ((csv_out, "CSV"), (json_out, "JSON"), (png_out, "a figure (PNG)"))
             if path and path != "-"]
    for line in wrote:
        click.echo(line, err=True)
    if json_out != "-":
        click.echo(rep.table(summary), nl=False)
        click.echo("\n" + rep.outcome_table(rows), nl=False)
        click.echo("\n" + rep.coverage_table(rows), nl=False)
        runs = read_runs(results)
        if runs:
            click.echo("\n" + rep.runs_table(runs), nl=False)
        click.echo("\n" + rep.overhead_table(rows, runs), nl=False)
