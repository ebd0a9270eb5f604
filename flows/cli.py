"""The ``cnnpath`` command line: a click group; each subcommand lives in its own module."""

import importlib

import click

# (module in flows/, command object name); each module defines one click command.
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
]


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="cnnpath")
def main():
    """Simulate the excitable CNN path-solver chip at circuit level."""


for _module, _name in COMMANDS:
    main.add_command(getattr(importlib.import_module(f"flows.{_module}"), _name))
