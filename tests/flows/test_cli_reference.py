"""docs/cli.md matches the commands' real options and help."""

import importlib
import re
import subprocess
import sys
from pathlib import Path

import click

from cnnpath.flows.cli import main
from scripts import load_script

DOCS = Path(__file__).resolve().parents[2] / "docs"


def _generator():
    return load_script("docs/make_cli_reference.py")


def _sections(text):
    """{command path: help text} from the generated page."""
    return dict(re.findall(r"^## `([^`]+)`\n\n```\n(.*?)\n```", text, re.M | re.S))


def test_every_command_and_option_is_documented():
    gen = _generator()
    sections = _sections((DOCS / "cli.md").read_text())
    ctx = click.Context(main, info_name="cnnpath", **main.context_settings)
    missing = []
    for c, cmd in gen.walk(main, ctx):
        body = sections.get(c.command_path)
        if body is None:
            missing.append(c.command_path)
            continue
        for p in cmd.params:
            if isinstance(p, click.Option):
                for flag in p.opts + p.secondary_opts:
                    if not re.search(rf"(?<![\w-]){re.escape(flag)}(?![\w-])", body):
                        missing.append(f"{c.command_path} {flag}")
    documented = set(sections)
    real = {c.command_path for c, _ in gen.walk(main, ctx)}
    assert not missing, f"not in docs/cli.md: {missing}; run python3 docs/make_cli_reference.py"
    assert documented == real, f"docs/cli.md documents commands that do not exist: " \
                               f"{sorted(documented - real)}"


def test_reference_is_the_generated_text():
    gen = _generator()
    assert (DOCS / "cli.md").read_text() == gen.reference(main), \
        "docs/cli.md is out of date: run python3 docs/make_cli_reference.py"


def test_generator_sees_options_of_a_new_command():
    """The generator reads options from the command objects (not a list kept by hand)."""
    @click.group()
    def root():
        """Root."""

    @root.command("frob")
    @click.option("--knob-level", type=int, help="How far.")
    def frob(knob_level):
        """Frob it."""

    text = _generator().reference(root)
    assert "## `cnnpath frob`" in text and "--knob-level INTEGER" in text


def test_help_summaries_are_the_commands_first_paragraphs():
    """``cnnpath --help`` lists the table's summaries: they must be each command's own."""
    from cnnpath.flows.cli import COMMANDS

    for module, attr, summary in COMMANDS:
        cmd = getattr(importlib.import_module(f"cnnpath.flows.{module}"), attr)
        first = cmd.help.split("\n\n")[0]
        assert " ".join(summary.split()) == " ".join(first.split()), module
        assert cmd.short_help is None and not cmd.hidden, module


def test_top_level_help_imports_no_command():
    code = ("import sys; sys.argv = ['cnnpath', '--help']\n"
            "from cnnpath.flows.cli import main\n"
            "try:\n    main()\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in sys.modules if m.startswith('cnnpath.flows.cmd_')"
            " or m in ('numpy', 'scipy', 'matplotlib')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert "Commands:" in out.stdout
    assert out.stdout.strip().splitlines()[-1] == "[]"
