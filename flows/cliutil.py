"""Shared CLI plumbing: one-line errors with exit 2, exit 130 on Ctrl-C, value parsing."""

import functools
import sys
import warnings

import click

from cnnpath.netlist.couplings import DIAG_RON
from cnnpath.netlist.errors import CnnpathError, CnnpathWarning
from cnnpath.netlist.units import parse_value


def run_guarded(fn):
    """Decorator for command bodies: user errors -> one stderr line + exit 2; Ctrl-C -> 130;
    CnnpathWarning -> one stderr line."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("always", CnnpathWarning)
                warnings.showwarning = _show_warning
                return fn(*args, **kwargs)
        except CnnpathError as e:
            click.echo(f"cnnpath: error: {e}", err=True)
            sys.exit(2)
        except KeyboardInterrupt:
            click.echo("cnnpath: interrupted", err=True)
            sys.exit(130)

    return wrapper


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """Our warnings as one stderr line (``cnnpath: warning: ...``); others as Python shows them."""
    if issubclass(category, CnnpathWarning):
        click.echo(f"cnnpath: warning: {message}", err=True)
    else:
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


def plural(n, word, words=None):
    """``1 step``, ``2 steps`` (``words``: the plural when not ``word + "s"``)."""
    return f"{n} {word if n == 1 else (words or word + 's')}"


class SpiceValue(click.ParamType):
    """A number with an optional SPICE suffix (``16.92n``, ``21u``)."""

    name = "value"

    def convert(self, value, param, ctx):
        if isinstance(value, (int, float)):
            return float(value)
        try:
            return parse_value(value)
        except ValueError:
            self.fail(f"malformed number {value!r}", param, ctx)


class SpiceValueList(click.ParamType):
    """Comma-separated SPICE numbers (``18u,19u,20u``)."""

    name = "values"

    def convert(self, value, param, ctx):
        if isinstance(value, (list, tuple)):
            return list(value)
        try:
            return [parse_value(v) for v in str(value).split(",") if v.strip()]
        except ValueError as e:
            self.fail(str(e), param, ctx)


class Coord(click.ParamType):
    """A cell coordinate ``R,C`` (zero-based row, column)."""

    name = "R,C"

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        parts = str(value).split(",")
        try:
            r, c = (int(p) for p in parts)
        except ValueError:
            self.fail(f"malformed coordinate {value!r} (expected R,C)", param, ctx)
        return (r, c)


SPICE_VALUE = SpiceValue()
SPICE_VALUES = SpiceValueList()
COORD = Coord()

THRESHOLD_HELP = ("Binarise the map first: free where intensity >= T (0 < T <= 1; intensity is "
                  "0 black .. 1 white, an 8-bit grey g is g/255) [default: 0.5 for a map "
                  "with grey levels, with a warning, unless --k is given].")
K_HELP = ("Ohm per unit of |intensity difference| in the pass-gate law R = R_on + k*|dI| "
          "(template image method). Given without --threshold, grey levels are kept for the "
          "couplings [default: 1e12].")
THRESHOLD_OPTION = click.option("--threshold", type=click.FloatRange(0.0, 1.0, min_open=True),
                                metavar="T", help=THRESHOLD_HELP)
K_OPTION = click.option("--k", "k", type=SPICE_VALUE, metavar="K", help=K_HELP)
COST_OPTION = click.option(
    "--cost", "cost_file", metavar="COSTMAP",
    help="Weighted terrain: an image or .npy of the map's shape, 0 = free .. 1 = costliest "
         "(an 8-bit grey g is g/255); each cell's capacitance is C_I (1 + cost), so the "
         "wave's travel time there is 1 + cost times the nominal, with 4 or 8 neighbours. "
         "Obstacles still come from MAP. See docs/terrain.md.")

def mismatch_options(fn):
    """``--mismatch sigma_j=..,sigma_v=..,sigma_g=..,sigma_ib=..`` and ``--seed N``, passed
    to the command as one ``mismatch`` argument (a ``Mismatch``, or None when not given)."""

    @click.option("--mismatch", "mismatch_text", metavar="K=V,...",
                  help="Device mismatch: sigma_j (relative J scale), sigma_v (kink shift, V), "
                       "sigma_g (gate on-conductance), sigma_ib (bias), e.g. "
                       "sigma_j=0.02,sigma_v=5m. See docs/mismatch.md.")
    @click.option("--seed", type=int, default=0, show_default=True,
                  help="Seed of the mismatch draws (one chip per seed).")
    @functools.wraps(fn)
    def wrapper(*args, mismatch_text=None, seed=0, **kwargs):
        from cnnpath.netlist.mismatch import parse_mismatch

        kwargs["mismatch"] = parse_mismatch(mismatch_text, seed) if mismatch_text else None
        return fn(*args, **kwargs)

    return wrapper


def neighbour_options(fn):
    """``--neighbours 4|8`` and ``--diag-ron R``, passed to the command as ``neighbours``
    (an int) and ``diag_ron`` (Ohm)."""
    fn = click.option("--diag-ron", type=SPICE_VALUE, default=DIAG_RON,
                      show_default=f"{DIAG_RON / 1e3:g}k",
                      help="On-resistance of a diagonal pass gate, with --neighbours 8 "
                           "(docs/diagonal.md).")(fn)
    return click.option("--neighbours", type=click.Choice(("4", "8")), default="4",
                        show_default=True, callback=lambda ctx, p, v: int(v),
                        help="Cells coupled to each cell: 4 (axis) or 8 (axis and diagonal, "
                             "no corner cutting).")(fn)

def gate_options(fn):
    """``--gates resistor|mos``, ``--vgate V`` and ``--model FILE``, passed to the command as
    one ``gates`` argument: the ``CompileSpec`` keywords of the MOS gates ({} for resistors)."""
    from cnnpath.netlist.mos_gates import DEFAULT_VGATE, GATE_KINDS

    @click.option("--gates", "gate_kind", type=click.Choice(GATE_KINDS), default="resistor",
                  show_default=True,
                  help="Pass gates as template resistors or as NMOS switches driven by the "
                       "program lines (docs/mos-gates.md).")
    @click.option("--vgate", type=SPICE_VALUE,
                  help=f"Program-line voltage of an open MOS gate [default: {DEFAULT_VGATE:g}].")
    @click.option("--model", "model_file", type=click.Path(dir_okay=False),
                  help="File holding the MOS gates' .model card (NMOS, level 1) [default: the "
                       "built-in card, docs/mos-gates.md].")
    @functools.wraps(fn)
    def wrapper(*args, gate_kind="resistor", vgate=None, model_file=None, **kwargs):
        from cnnpath.netlist.mos_gates import gate_keywords

        kwargs["gates"] = gate_keywords(gate_kind, vgate, model_file)
        return fn(*args, **kwargs)

    return wrapper
