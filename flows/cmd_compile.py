"""``cnnpath compile MAP --target R,C -o OUT.cir``: write a map's array circuit as SPICE text."""

import click

from cnnpath.netlist.compile_map import (STIM_AMP, STIM_WIDTH, TSTOP_EXTRA, TSTOP_GRAIN,
                                         TSTOP_MARGIN, make_spec, write_netlist)
from cnnpath.netlist.errors import CnnpathError
from cnnpath.netlist.fileio import atomic_output
from cnnpath.netlist.maps import load_map
from cnnpath.netlist.terrain import load_cost

from .cliutil import (COST_OPTION, K_OPTION, SPICE_VALUE, THRESHOLD_OPTION, gate_options,
                      mismatch_options, neighbour_options, run_guarded)


def parse_coord(text, what="target"):
    """``"R,C"`` -> (r, c); raise CnnpathError (one line) when malformed."""
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return int(parts[0]), int(parts[1])
    except ValueError:
        raise CnnpathError(f"{what}: malformed coordinate {text!r} (expected R,C)") from None


@click.command("compile")
@click.argument("map_file", metavar="MAP", type=click.Path(dir_okay=False))
@click.option("--target", required=True, metavar="R,C",
              help="Target cell (zero-based row,column) where the wave starts.")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Netlist file to write.")
@click.option("--tstop", type=SPICE_VALUE,
              help=f"Transient stop time [default: stimulus end + {TSTOP_MARGIN:g} t_p per BFS "
                   f"step of the target's eccentricity plus {TSTOP_EXTRA} steps, t_p the cell "
                   f"model's at I_B, rounded up to {TSTOP_GRAIN * 1e9:g} ns].")
@click.option("--tstep", type=SPICE_VALUE, default="1n", show_default=True,
              help="Transient print step (also the engine's TMAX rule input).")
@click.option("--ib", type=SPICE_VALUE, help="Bias current I_B [default: the cell model's; 22u with --neighbours 8 and the default "
           "cell model].")
@click.option("--params", "params_file", type=click.Path(dir_okay=False),
              help="Cell parameter JSON [default: devices/cell_params.json].")
@click.option("--ron", type=SPICE_VALUE, default="40k", show_default=True,
              help="Pass-gate resistance between equal intensities (1/G).")
@THRESHOLD_OPTION
@K_OPTION
@COST_OPTION
@click.option("--stim-amp", type=SPICE_VALUE, default=STIM_AMP,
              show_default=f"{STIM_AMP * 1e6:g}u",
              help="Stimulus current pulse amplitude.")
@click.option("--stim-width", type=SPICE_VALUE, default=STIM_WIDTH,
              show_default=f"{STIM_WIDTH * 1e9:g}n",
              help="Stimulus pulse width (top of the pulse).")
@click.option("--clamp", is_flag=True,
              help="Hold the target at V_H (voltage source through 1 kOhm) instead of a pulse.")
@click.option("--op", is_flag=True,
              help="Start from the DC operating point (no .ic, no uic).")
@neighbour_options
@run_guarded
@mismatch_options
@gate_options
def compile_cmd(map_file, target, output, tstop, tstep, ib, params_file, ron, threshold, k,
                cost_file, stim_amp, stim_width, clamp, op, neighbours, diag_ron, mismatch,
                gates):
    """Compile the obstacle MAP into the chip's array circuit (SPICE netlist)."""
    tgt = parse_coord(target)
    mapdata = load_map(map_file, threshold, k)
    cost = load_cost(cost_file, mapdata.shape) if cost_file else None
    spec = make_spec(mapdata, tgt, params_file, ib=ib, tstop=tstop, tstep=tstep, ron=ron, k=k,
                     stim_amp=stim_amp, stim_width=stim_width, clamp=clamp, op=op,
                     mismatch=mismatch, cost=cost, neighbours=neighbours, diag_ron=diag_ron,
                     **gates)
    try:
        with atomic_output(output) as out:
            write_netlist(mapdata, spec, out)
    except OSError as e:
        raise CnnpathError(f"cannot write netlist: {e.strerror or e}", file=output) from None
    h, w = mapdata.shape
    click.echo(f"wrote {output}: {h}x{w} cells, target {tgt[0]},{tgt[1]}, "
               f"tstop {spec.tstop:g} s", err=True)
