"""Shared CLI plumbing: one-line errors with exit 2, exit 130 on Ctrl-C, value parsing."""

import functools
import sys

import click

from cnnpath.netlist.errors import CnnpathError
from cnnpath.netlist.units import parse_value


def run_guarded(fn):
    """Decorator for command bodies: user errors -> one stderr line + exit 2; Ctrl-C -> 130."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except CnnpathError as e:
            click.echo(f"cnnpath: error: {e}", err=True)
            sys.exit(2)
        except KeyboardInterrupt:
            click.echo("cnnpath: interrupted", err=True)
            sys.exit(130)

    return wrapper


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
