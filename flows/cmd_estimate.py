"""``cnnpath estimate``: the paper's solution-time model, eq. (5) or eq. (6)."""

import json
import re

import click

from cnnpath.netlist.errors import CnnpathError
from cnnpath.netlist.fileio import write_text_atomic

from .cliutil import SPICE_VALUE, plural, run_guarded
from .estimate import check_tp, estimate_doc


def parse_array(text):
    """``NxM`` -> (N, M), both positive."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", str(text))
    if not m or int(m[1]) < 1 or int(m[2]) < 1:
        raise CnnpathError(f"malformed --array {text!r} (expected NxM, e.g. 80x80)")
    return int(m[1]), int(m[2])


@click.command("estimate")
@click.option("--steps", type=int, help="Path length P (steps), eq. (5).")
@click.option("--array", "array", metavar="NxM", help="Array size, eq. (6).")
@click.option("--tp", type=SPICE_VALUE,
              help="Transition time per cell (s; default: the cell model's t_p at --ib).")
@click.option("--ib", type=SPICE_VALUE, help="Bias current for the default t_p (A).")
@click.option("--params", "params_file", metavar="FILE", help="Cell parameter file.")
@click.option("--json", "json_out", metavar="FILE|-", help="Write the result as JSON ('-': stdout).")
@run_guarded
def estimate_cmd(steps, array, tp, ib, params_file, json_out):
    """Solution time T_S = P(P-1) t_p/2 (--steps) or T_Smax = NM(NM/2-1) t_p/4 (--array)."""
    if (steps is None) == (array is None):
        raise CnnpathError("give exactly one of --steps P and --array NxM")
    if steps is not None and steps < 0:
        raise CnnpathError(f"--steps must not be negative, got {steps}")
    if tp is not None:
        check_tp(tp, "--tp")
    doc = estimate_doc(steps, None if array is None else parse_array(array), tp, ib,
                       params_file)
    tp = doc["tp"]
    if steps is not None:
        line = (f"T_S = {doc['T_S'] * 1e6:.2f} us for {plural(steps, 'step')} at t_p = "
                f"{tp * 1e9:.2f} ns (eq. 5)")
    else:
        n, m = doc["array"]
        line = (f"T_Smax = {doc['T_S_max'] * 1e3:.2f} ms for a {n}x{m} array at t_p = "
                f"{tp * 1e9:.2f} ns (eq. 6)")
    if json_out == "-":
        click.echo(json.dumps(doc, indent=2))
        return
    if json_out:
        write_text_atomic(json_out, json.dumps(doc, indent=2) + "\n")
    click.echo(line)
