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

# (module in flows/, command object name); each module ``cmd_<name>`` defines the click
# command ``<name>``. Modules are imported only when their command runs (or for --help), so a
# command does not pay for the others' imports (matplotlib, scipy.optimize).
COMMANDS = [
    ("cmd_simulate", "simulate_cmd"),
    ("cmd_compile", "compile_cmd"),
    ("cmd_speed", "speed_cmd"),
    ("cmd_calibrate", "calibrate_cmd"),
    ("cmd_solve", "solve_cmd"),
    ("cmd_estimate", "estimate_cmd"),
    ("cmd_demo", "demo_cmd"),
    ("cmd_plot", "plot_group"),
    ("cmd_animate", "animate_group"),
    ("cmd_sweep", "sweep_group"),
    ("cmd_bench", "bench_group"),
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
        self._spec = {module[len("cmd_"):]: (module, attr) for module, attr in spec}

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


@click.group(cls=OneLineErrors, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="cnnpath")
def main():
    """Simulate the excitable CNN path-solver chip at circuit level."""


main.commands = LazyCommands(COMMANDS)
