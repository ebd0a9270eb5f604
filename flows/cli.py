"""The ``cnnpath`` command line: a click group; each subcommand lives in its own module."""

import os

# The engine's sparse solves are small: OpenBLAS threads cost more than they bring (measured on
# the room example: 0.86x wall, 0.75x CPU single-threaded). Set before numpy is imported; an
# explicit setting of the user's wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import importlib  # noqa: E402
import signal  # noqa: E402
import sys  # noqa: E402
import threading  # noqa: E402

import click  # noqa: E402

# (module in flows/, command object name, summary); each module ``cmd_<name>`` defines the
# click command ``<name>``, and the summary is the first paragraph of its help (a test keeps
# them equal). Modules are imported only when their command runs, so neither a command nor
# ``cnnpath --help`` (which lists the summaries) pays for the others' imports (matplotlib,
# scipy.optimize).
COMMANDS = [
    ("cmd_simulate", "simulate_cmd",
     "Run the transient analysis (.tran) of NETLIST; write OUT.raw and/or the crossings."),
    ("cmd_compile", "compile_cmd",
     "Compile the obstacle MAP into the chip's array circuit (SPICE netlist)."),
    ("cmd_speed", "speed_cmd",
     "Measure the trigger wave's transition time t_p and speed c_p = 1/t_p along a chain."),
    ("cmd_calibrate", "calibrate_cmd",
     "Fit J(v) to V_L, V_H at 21 uA and Table 1's t_p(I_B); print the residuals."),
    ("cmd_solve", "solve_cmd",
     "Find a path from START to TARGET on the obstacle MAP with the simulated chip; exit 1 "
     "when there is none."),
    ("cmd_estimate", "estimate_cmd",
     "Solution time T_S = P(P-1) t_p/2 (--steps) or T_Smax = NM(NM/2-1) t_p/4 (--array)."),
    ("cmd_demo", "demo_cmd",
     "Solve the built-in room example; write demo-path.png and demo.json here."),
    ("cmd_plot", "plot_group", "Draw the paper's figures from cnnpath's own simulations (PNG)."),
    ("cmd_animate", "animate_group",
     "Animated GIFs of trigger waves, one frame at a time (time stamp on each)."),
    ("cmd_sweep", "sweep_group",
     "Many independent path solves (maps x pairs x parameter grid x chips) on Dask."),
    ("cmd_bench", "bench_group",
     "Moving AI benchmark scenarios on the chip, against a software planner (docs/bench.md)."),
]


def one_line_error(e):
    """Click's usage error ``e`` as ``cnnpath: error: [SUBCOMMAND: ]message (try ... --help)``."""
    msg = " ".join(e.format_message().split())
    ctx = getattr(e, "ctx", None)
    path = ctx.command_path.split(" ", 1) if ctx is not None else []
    where = f"{path[1]}: " if len(path) > 1 else ""
    hint = f" (try 'cnnpath {where[:-2]} --help')" if where else " (try 'cnnpath --help')"
    return f"cnnpath: error: {where}{msg}{hint if isinstance(e, click.UsageError) else ''}"


class LazyCommands(dict):
    """The group's command table: names are known up front, modules imported on first use."""

    def __init__(self, spec):
        super().__init__()
        self._spec = {module[len("cmd_"):]: (module, attr) for module, attr, _ in spec}
        self.summaries = {module[len("cmd_"):]: text for module, _, text in spec}

    def _load(self, name):
        module, attr = self._spec[name]
        cmd = getattr(importlib.import_module(f"cnnpath.flows.{module}"), attr)
        dict.__setitem__(self, name, cmd)
        return cmd

    def __missing__(self, name):
        if name in self._spec:
            return self._load(name)
        raise KeyError(name)

    def __contains__(self, name):
        return name in self._spec or dict.__contains__(self, name)

    def get(self, name, default=None):
        try:
            return self[name]
        except KeyError:
            return default

    def __iter__(self):
        return iter(sorted(set(self._spec) | set(dict.keys(self))))

    def __len__(self):
        return len(set(self._spec) | set(dict.keys(self)))

    def keys(self):
        return list(self)

    def values(self):
        return [self[n] for n in self]

    def items(self):
        return [(n, self[n]) for n in self]


_NO_ARGS_IS_HELP = getattr(click.exceptions, "NoArgsIsHelpError", ())  # click >= 8.2


def _terminate(signum, frame):
    """SIGTERM ends a command like Ctrl-C: outputs are cleaned up (or kept with --partial)."""
    raise KeyboardInterrupt


class OneLineErrors(click.Group):
    """A click group whose own errors (usage, bad option value) are one stderr line, exit 2.

    Help, ``--version`` and a bare ``cnnpath`` (which shows help) behave as in click;
    Ctrl-C outside a command body exits 130 like the commands' own handler; SIGTERM is
    handled as Ctrl-C, so no temporary file is left behind.
    """

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode, **extra)
        main_thread = threading.current_thread() is threading.main_thread()
        previous = signal.signal(signal.SIGTERM, _terminate) if main_thread else None
        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except _NO_ARGS_IS_HELP as e:
            e.show()
            sys.exit(e.exit_code)
        except click.ClickException as e:
            click.echo(one_line_error(e), err=True)
            sys.exit(e.exit_code)
        except click.Abort:
            click.echo("cnnpath: interrupted", err=True)
            sys.exit(130)
        finally:
            if main_thread:
                signal.signal(signal.SIGTERM, previous)
        sys.exit(rv if isinstance(rv, int) else 0)  # an int here is ctx.exit()'s code

    def format_commands(self, ctx, formatter):
        """The command list of ``--help`` from the table's summaries, importing no command."""
        summaries = getattr(self.commands, "summaries", {})
        names = [n for n in self.list_commands(ctx)
                 if n in summaries or not self.get_command(ctx, n).hidden]
        if not names:
            return
        limit = formatter.width - 6 - max(len(n) for n in names)
        rows = []
        for name in names:
            if name in summaries and not dict.__contains__(self.commands, name):
                text = click.utils.make_default_short_help(summaries[name], limit)
            else:
                text = self.get_command(ctx, name).get_short_help_str(limit)
            rows.append((name, text))
        with formatter.section("Commands"):
            formatter.write_dl(rows)


@click.group(cls=OneLineErrors, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="cnnpath")
def main():
    """Simulate the excitable CNN path-solver chip at circuit level."""


main.commands = LazyCommands(COMMANDS)
