"""``cnnpath speed``: trigger-wave transition time t_p and speed c_p per bias, or pinning G."""

import json

import click
import numpy as np

from cnnpath.devices.calibrate import IB0, TABLE1_IB, TABLE1_TP
from cnnpath.devices.cell import load_params
from cnnpath.netlist.errors import CnnpathError
from cnnpath.netlist.fileio import check_writable, write_text_atomic

from . import speed
from .cliutil import SPICE_VALUE, SPICE_VALUES, gate_options, run_guarded
from .progress import progress_bar


def _table1(ib):
    hit = np.isclose(TABLE1_IB, ib, rtol=0, atol=1e-12)
    return float(TABLE1_TP[hit][0]) if hit.any() else None


def _emit(doc, lines, json_out):
    if json_out == "-":
        click.echo(json.dumps(doc, indent=2))
        return
    if json_out:
        write_text_atomic(json_out, json.dumps(doc, indent=2) + "\n")
    click.echo("\n".join(lines))


@click.command("speed")
@click.option("--ib", "ibs", type=SPICE_VALUES, default="18u,19u,20u,21u,22u,23u",
              show_default=True, help="Bias currents, comma separated.")
@click.option("--params", "params_file", type=click.Path(dir_okay=False),
              help="Cell parameter file (default: the shipped calibrated one).")
@click.option("--json", "json_out", metavar="FILE|-", help="Write the results as JSON ('-': stdout).")
@click.option("--sweep-g", is_flag=True,
              help="Find the coupling below which the wave fails (pinning) at each bias.")
@click.option("--tp-table", "table_out", metavar="FILE",
              help="Write the 1-D chain's t_p(G) relation at each bias (JSON; the shipped "
                   "one is devices/tp_coupling.json, docs/terrain.md).")
@click.option("--method", type=click.Choice(speed.METHODS), default="trap", show_default=True,
              help="Integration method (gear = backward Euler).")
@click.option("--tstep", type=SPICE_VALUE, default=speed.TSTEP, show_default=True,
              help="Maximum time step TMAX of the engine (s).")
@click.option("--reference", is_flag=True,
              help="Use the vectorised reference integrator instead of the circuit engine.")
@run_guarded
@gate_options
def speed_cmd(ibs, params_file, json_out, sweep_g, table_out, method, tstep, reference, gates):
    """Measure the trigger wave's transition time t_p and speed c_p = 1/t_p along a chain."""
    if not ibs:
        raise CnnpathError("--ib: no bias current given")
    if tstep <= 0:
        raise CnnpathError("--tstep must be positive")
    if gates and (reference or sweep_g):
        raise CnnpathError("--gates mos measures t_p with the circuit engine: not with "
                           "--reference or --sweep-g")
    p = load_params(params_file)
    if table_out:
        if gates:
            raise CnnpathError("--tp-table measures resistor couplings: not with --gates mos")
        _write_table(p, ibs, table_out)
        return
    design = None
    if gates:
        from cnnpath.netlist.mos_gates import gate_design

        design = gate_design(p, gates["vgate"], gates["gate_model"])
    with progress_bar("pinning" if sweep_g else "speed", len(ibs),
                      quiet=reference and not sweep_g) as bar:
        doc = speed.speed_doc(ibs, p, method, tstep, reference, sweep_g, progress=bar,
                              gates=design)
    lines = [f"V_L = {doc['VL']:.4f} V, V_H = {doc['VH']:.4f} V at I_B = {IB0 * 1e6:g} uA"
             + ("  (provisional cell parameters)" if p.provisional else "")
             + ("; MOS pass gates" if design is not None else "")]
    if sweep_g:
        lines.append(" I_B (uA)   G_min (uS)   R_max (kOhm)   G_min/G")
        lines += [f"{r['ib'] * 1e6:8.2f}   {r['g_min'] * 1e6:10.3f}   {r['r_max'] / 1e3:12.1f}"
                  f"   {r['g_min'] / p.g:7.3f}" for r in doc["pinning"]]
    else:
        lines.append(" I_B (uA)   t_p (ns)   c_p (cells/us)   Table 1 (ns)   deviation")
        for pt in doc["points"]:
            ib, tp = pt["ib"], pt["tp"]
            ref = _table1(ib)
            tail = f"   {ref * 1e9:12.2f}   {(tp / ref - 1) * 100:+8.2f} %" if ref else ""
            lines.append(f"{ib * 1e6:8.2f}   {tp * 1e9:8.3f}   {1e-6 / tp:14.2f}{tail}")
    _emit(doc, lines, json_out)


def _write_table(params, ibs, out):
    """``--tp-table``: measure and write the t_p(G) relation, print one line per bias."""
    check_writable(out)
    for ib in ibs:
        if len(params.equilibria(ib)) != 3:
            raise CnnpathError(f"I_B {ib:g}: the cell is not bistable")
    with progress_bar("t_p(G) table", len(ibs) + 1) as bar:
        doc = speed.tp_table(params, ibs, progress=bar)
    doc["note"] = "written by `cnnpath speed --tp-table`; see docs/terrain.md"
    write_text_atomic(out, json.dumps(doc, indent=2) + "\n")
    click.echo(" I_B (uA)   G_min (uS)   points   t_p at G (ns)   t_p at 1.01 G_min (ns)")
    for t in doc["tables"]:
        at_g = np.interp(params.g, t["g"], t["tp"])
        click.echo(f"{t['ib'] * 1e6:8.2f}   {t['g_min'] * 1e6:10.3f}   {len(t['g']):6d}   "
                   f"{at_g * 1e9:13.3f}   {t['tp'][0] * 1e9:22.3f}")
    click.echo(f"wrote {out}")
