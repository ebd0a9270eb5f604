"""Every default an option's help states is the one the code uses.

Each mention of "default" in an option's help is matched to a check below that reads the
stated value from the text and compares it with the option's default or with what the code
resolves when the option is left out; a mention no check recognises fails the test, so a new
or reworded default has to be checked too. Custom ``show_default`` texts are compared with the
option's default value.
"""

import math
import re

import click
import pytest

from cnnpath.devices.cell import DEFAULT_PARAMS, load_params
from cnnpath.flows import cmd_animate, plots
from cnnpath.flows.cli import main
from cnnpath.netlist.compile_map import estimate_tp, make_spec
from cnnpath.netlist.couplings import K_OPEN
from cnnpath.netlist.maps import FREE_LEVEL, from_ascii, from_intensity, resolve
from cnnpath.netlist.units import parse_value

CORRIDOR = from_ascii("." * 30 + "\n")  # target 0,0: eccentricity 29


def walk(cmd, path=()):
    yield path, cmd
    if isinstance(cmd, click.Group):
        ctx = click.Context(cmd)
        for name in sorted(cmd.list_commands(ctx)):
            yield from walk(cmd.get_command(ctx, name), path + (name,))


def options():
    return [(" ".join(path), p) for path, cmd in walk(main) for p in cmd.params
            if isinstance(p, click.Option)]


def mentions(text):
    """Each "default" statement: from the word to the next bracket, semicolon or the end."""
    return [m.group(0).strip() for m in re.finditer(r"\bdefault\b[^\[\]();]*", text or "", re.I)]


# ---------------------------------------------------------------- what the code resolves

UNSET = getattr(click.core, "UNSET", None)  # click >= 8.3 marks "no default" so


def default(opt):
    """The option's default as the command receives it (None when it has none)."""
    d = opt.get_default(click.Context(click.Command("x")), call=True)
    return None if d is UNSET else d


def unset(opt):
    d = default(opt)
    assert d is None, f"{opt.name}: help promises a resolved default, the code has {d!r}"


def shipped_params(statement, opt):
    if opt.name == "output":
        assert "the shipped default is devices/cell_params.json" in opt.help
    else:
        unset(opt)
    assert DEFAULT_PARAMS.is_file() and DEFAULT_PARAMS.parent.name == "devices"
    assert DEFAULT_PARAMS.name == "cell_params.json"
    assert load_params(None) == load_params(DEFAULT_PARAMS)


def cell_ib(statement, opt):
    unset(opt)
    assert make_spec(CORRIDOR, (0, 0), ib=None).ib == load_params(None).ib


def tstop_rule(statement, opt):
    m = re.fullmatch(r"default: stimulus end \+ ([\d.]+) t_p per BFS step of the target's "
                     r"eccentricity plus (\d+) steps, t_p the cell model's at I_B, rounded up "
                     r"to ([\d.]+) ns", statement)
    assert m, f"unrecognised TSTOP rule: {statement!r}"
    unset(opt)
    margin, extra, grain = float(m[1]), int(m[2]), float(m[3]) * 1e-9
    spec = make_spec(CORRIDOR, (0, 0))
    q = spec.pulse
    end = q.td + q.tr + q.pw + q.tf
    run = margin * estimate_tp(spec.params, spec.ib) * (29 + extra)
    assert spec.eccentricity == 29
    assert spec.tstop == pytest.approx(math.ceil((end + run) / grain - 1e-9) * grain, rel=1e-12)


def compiler_tstop(statement, opt):
    assert statement == "default: the compiler's, from the target's eccentricity"
    unset(opt)  # the command then asks make_spec, whose rule tstop_rule checks


def threshold_default(statement, opt):
    m = re.fullmatch(r"default: ([\d.]+) for a map with grey levels, with a warning, unless "
                     r"--k is given", statement)
    assert m, statement
    unset(opt)
    assert float(m[1]) == FREE_LEVEL
    grey = from_intensity([[1.0, 0.7, 0.2]])
    with pytest.warns(UserWarning):
        assert resolve(grey).threshold == float(m[1])
    assert resolve(grey, k=1e12) is grey


def k_default(statement, opt):
    m = re.fullmatch(r"default: (\S+)", statement)
    assert m, statement
    unset(opt)
    assert parse_value(m[1]) == K_OPEN == make_spec(CORRIDOR, (0, 0), k=None).k


def animate_every(statement, opt):
    m = re.fullmatch(r"default: the run split into (\d+) frames", statement)
    assert m, statement
    unset(opt)
    assert int(m[1]) == cmd_animate.FRAMES


def cols_default(statement, opt):
    assert statement == "default: up to 4, fewer for wide arrays", statement
    unset(opt)
    assert plots.frame_grid(10) == (3, 4) and plots.frame_grid(3) == (1, 3)
    assert plots.frame_grid(10, shape=(3, 40))[1] < 4


def estimate_tp_default(statement, opt):
    # --tp: "default: the cell model's t_p at --ib"; --ib: "... for the default t_p"
    assert statement in ("default: the cell model's t_p at --ib", "default t_p"), statement
    unset(opt)


def reset_default(statement, opt):
    assert statement in ("default in hardware mode", "default in one-wave mode"), statement
    unset(opt)
    from cnnpath.flows.solve import solve

    m = from_ascii("..\n")
    assert solve([m], (0, 0), [(0, 0)], mode="hardware").reset == "physical"
    assert solve([m], (0, 0), [(0, 0)], mode="one-wave").reset == "ideal"


def mode_default(statement, opt):
    # "[default: one-wave; hardware with moving maps or targets ...]"
    assert statement == "default: one-wave", statement
    assert "hardware with moving maps or targets" in opt.help
    unset(opt)
    from cnnpath.flows.solve import solve

    m = from_ascii("...\n")
    assert solve([m], (0, 0), [(0, 2)]).mode == "one-wave"
    assert solve([m, m], (0, 0), [(0, 2)]).mode == "hardware"
    assert solve([m], (0, 0), [(0, 1), (0, 2)]).mode == "hardware"


def workers_default(statement, opt):
    assert statement == "default: one per core", statement
    unset(opt)
    import os

    from cnnpath.flows.sweep_run import local_workers

    assert local_workers(None) == os.cpu_count() and local_workers(3) == 3


def no_side_limit(statement, opt):
    assert statement == "default: no limit", statement
    unset(opt)
    from cnnpath.flows.bench_run import too_large

    assert not too_large({"height": 10 ** 6, "width": 1}, None)


def crossing_level(statement, opt):
    assert statement == "default: V_W of the shipped cell model", statement
    unset(opt)
    import tempfile
    from pathlib import Path

    import numpy as np
    from click.testing import CliRunner

    with tempfile.TemporaryDirectory() as d:  # a node ramping 1 V/ns crosses V_W at V_W ns
        cir, out = Path(d) / "ramp.cir", Path(d) / "c.npy"
        cir.write_text("ramp\nv1 a 0 pwl(0 0 2n 2)\nr1 a 0 1k\n.tran 0.1n 2n\n.end\n")
        r = CliRunner().invoke(main, ["simulate", str(cir), "--crossings", str(out), "-q"])
        assert r.exit_code == 0, r.output
        assert np.load(out)[0] == pytest.approx(load_params(None).vw * 1e-9, rel=1e-9)


def crossings_every(statement, opt):
    m = re.fullmatch(r"default: up to the last crossing in (\d+) frames", statement)
    assert m, statement
    unset(opt)
    import numpy as np

    from cnnpath.flows import animate

    grid = animate.CrossingGrid(np.array([[0.0, 3e-9], [np.nan, 6e-9]]))
    assert grid.tstop == 6e-9 and int(m[1]) == cmd_animate.FRAMES
    assert len(animate.grid_gif(grid).frames) == cmd_animate.FRAMES + 1  # t = 0 .. tstop


def vgate_default(statement, opt):
    m = re.fullmatch(r"default: (\S+)", statement)
    assert m, statement
    unset(opt)  # resolved by the command, not the option
    from cnnpath.netlist.mos_gates import DEFAULT_VGATE

    assert parse_value(m[1]) == DEFAULT_VGATE
    assert make_spec(CORRIDOR, (0, 0), gates="mos").vgate == DEFAULT_VGATE


def gate_model_default(statement, opt):
    assert statement == "default: the built-in card, docs/mos-gates.md", statement
    unset(opt)
    from cnnpath.netlist.compile_map import compile_circuit
    from cnnpath.netlist.mos_gates import DEFAULT_CARD, default_model

    spec = make_spec(CORRIDOR, (0, 0), gates="mos")
    assert spec.gate_model is None
    assert compile_circuit(CORRIDOR, spec).models == {default_model().name: default_model()}
    assert DEFAULT_CARD.split()[1] == default_model().name


def tie_window_default(statement, opt):
    m = re.fullmatch(r"default: (\S+), (\S+) with --neighbours 8", statement)
    assert m, statement
    unset(opt)  # resolved by the controller for the chip's neighbour count
    from cnnpath.flows.controller import Timing

    assert parse_value(m[1]) == pytest.approx(Timing().for_neighbours(4).tie_window, rel=1e-12)
    assert parse_value(m[2]) == pytest.approx(Timing().for_neighbours(8).tie_window, rel=1e-12)


CHECKS = {
    ("compile", "vgate"): vgate_default, ("solve", "vgate"): vgate_default,
    ("speed", "vgate"): vgate_default, ("speed", "model_file"): gate_model_default,
    ("compile", "model_file"): gate_model_default, ("solve", "model_file"): gate_model_default,
    ("simulate", "level"): crossing_level, ("animate crossings", "every"): crossings_every,
    ("sweep run", "workers"): workers_default, ("bench run", "workers"): workers_default,
    ("bench run", "max_side"): no_side_limit, ("bench run", "ib"): cell_ib,
    ("bench run", "reset"): reset_default, ("bench run", "vgate"): vgate_default,
    ("bench run", "model_file"): gate_model_default,
    ("animate solve", "ib"): cell_ib, ("animate wave", "ib"): cell_ib,
    ("compile", "ib"): cell_ib, ("solve", "ib"): cell_ib,
    ("compile", "tstop"): tstop_rule, ("animate wave", "tstop"): compiler_tstop,
    ("compile", "threshold"): threshold_default, ("solve", "threshold"): threshold_default,
    ("compile", "k"): k_default, ("solve", "k"): k_default,
    ("animate wave", "every"): animate_every, ("plot frames", "cols"): cols_default,
    ("estimate", "tp"): estimate_tp_default, ("estimate", "ib"): estimate_tp_default,
    ("solve", "reset"): reset_default, ("calibrate", "output"): shipped_params,
    ("solve", "mode"): mode_default,
    ("solve", "tie_window"): tie_window_default, ("bench run", "tie_window"): tie_window_default,
}
SHIPPED = re.compile(r"default(:| is) (the shipped( calibrated)? one|devices/cell_params\.json)")


def cases():
    out = []
    for cmd, opt in options():
        for statement in mentions(opt.help):
            out.append(pytest.param(cmd, opt, statement, id=f"{cmd} --{opt.name}: {statement}"))
    return out


def test_every_stated_default_is_found():
    found = {(cmd, opt.name) for cmd, opt, _ in (c.values for c in cases())}
    assert set(CHECKS) <= found, f"checks for options whose help no longer states a default: " \
                                 f"{sorted(set(CHECKS) - found)}"


@pytest.mark.parametrize("cmd, opt, statement", cases())
def test_stated_default_matches_the_code(cmd, opt, statement):
    if SHIPPED.fullmatch(statement) or (opt.name == "params_file" and SHIPPED.match(statement)):
        return shipped_params(statement, opt)
    check = CHECKS.get((cmd, opt.name))
    assert check is not None, f"{cmd} --{opt.name}: no check for the stated {statement!r}"
    check(statement, opt)


@pytest.mark.parametrize("cmd, opt", [pytest.param(c, o, id=f"{c} --{o.name}") for c, o in
                                      options() if isinstance(o.show_default, str)])
def test_custom_show_default_is_the_default(cmd, opt):
    shown = opt.show_default.strip("()")
    assert opt.type.convert(shown, opt, None) == pytest.approx(
        opt.type.convert(default(opt), opt, None), rel=1e-12)
