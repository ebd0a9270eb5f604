"""``cnnpath calibrate``: fit the cell law to the paper and write the parameter file."""

import click

from cnnpath.devices.calibrate import MAX_EVALS, calibrate
from cnnpath.netlist.fileio import check_writable, write_text_atomic

from .cliutil import run_guarded
from .progress import progress_bar


@click.command("calibrate")
@click.option("-o", "--output", type=click.Path(dir_okay=False), default="cell_params.json",
              show_default=True,
              help="Parameter file to write (use it with --params; the shipped default is "
                   "devices/cell_params.json).")
@run_guarded
def calibrate_cmd(output):
    """Fit J(v) to V_L, V_H at 21 uA and Table 1's t_p(I_B); print the residuals."""
    check_writable(output)  # before minutes of fitting, not after
    with progress_bar("calibrating", MAX_EVALS) as bar:
        fit = calibrate(progress=bar)
    fit.params.validate()
    write_text_atomic(output, fit.params.to_json())
    click.echo(fit.params.describe())
    click.echo("\n".join(fit.report()))
    click.echo(f"wrote {output}")
