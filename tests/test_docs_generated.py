"""The docs' measured numbers are generated blocks that name the commit they were measured at."""

import importlib.util
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
spec = importlib.util.spec_from_file_location("regenerate", ROOT / "docs" / "regenerate.py")
regenerate = importlib.util.module_from_spec(spec)
spec.loader.exec_module(regenerate)


def all_blocks():
    return [(page.relative_to(ROOT), *b) for page in regenerate.PAGES
            for b in regenerate.blocks(page.read_text())]


def test_the_speed_pages_have_generated_blocks():
    pages = {str(p) for p, *_ in all_blocks()}
    assert {"docs/engine.md", "docs/controller.md", "docs/compiler.md"} <= pages


@pytest.mark.parametrize("page,name,cmd,body", all_blocks(), ids=lambda v: str(v)[:40])
def test_block_names_its_commit_and_runs_a_script_of_the_repository(page, name, cmd, body):
    words = cmd.split()
    # a script of the repository, or the project's own command line (python3 -m cnnpath ...)
    ours = words[1:3] == ["-m", "cnnpath"] or (ROOT / words[1]).is_file()
    assert words[0] == "python3" and ours, cmd
    stamp = regenerate.STAMP.match(body)
    assert stamp, f"{page} block {name} has no measurement stamp (run docs/regenerate.py)"
    assert not stamp["dirty"], f"{page} block {name} was measured on an uncommitted tree"
    git = subprocess.run(["git", "cat-file", "-t", stamp["commit"]], cwd=ROOT,
                         capture_output=True, text=True)
    if git.returncode != 0 and "not a git repository" in git.stderr:
        pytest.skip("not a git checkout")
    assert git.stdout.strip() == "commit", f"{page} block {name}: unknown commit {stamp['commit']}"
    assert len(body.strip().splitlines()) > 2, f"{page} block {name} is empty"


def test_block_parser_reads_name_command_and_body():
    text = ("x\n<!-- generated a-1: python3 b.py --n {out} -->\n_Measured at commit `abc1234` "
            "on d (m): `c`_\n\n| t |\n<!-- end generated -->\ny\n")
    [(name, cmd, body)] = regenerate.blocks(text)
    assert (name, cmd) == ("a-1", "python3 b.py --n {out}")
    assert regenerate.STAMP.match(body)["commit"] == "abc1234"
