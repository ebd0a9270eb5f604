"""Regenerate every measured number in the docs by running the command that produces it.

    python3 docs/regenerate.py --list            # the generated blocks and their commands
    python3 docs/regenerate.py                   # every block, then docs/make_figures.py
    python3 docs/regenerate.py --only grid-80    # blocks whose name contains "grid-80"
    python3 docs/regenerate.py --only scale --exact   # the block named "scale" only

A generated block in a markdown page (docs/*.md, README.md) is

    <!-- generated NAME: COMMAND -->
    ...
    <!-- end generated -->

COMMAND runs from the repository root; its standard output becomes the block, or, when the
command contains ``{out}``, the file it writes there. The block's first line names the commit
and the machine it was measured on; a dirty work tree is refused (numbers belong to a commit)
unless ``--dirty`` is given, and then the stamp says so. A block is replaced only when its
command succeeded, so an interrupted run leaves every page as it was or fully updated.
"""

import argparse
import os
import platform
import re
import subprocess
import sys
import tempfile
from datetime import date
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PAGES = sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]
BLOCK = re.compile(r"(<!-- generated (?P<name>[\w.-]+): (?P<cmd>.+?) -->\n)(?P<body>.*?)"
                   r"(<!-- end generated -->)", re.S)
STAMP = re.compile(r"^_Measured at commit `(?P<commit>[0-9a-f]{7,40})(?P<dirty>\+dirty)?`")


def blocks(text):
    """The generated blocks of a page: (name, command, body) in order."""
    return [(m["name"], m["cmd"], m["body"]) for m in BLOCK.finditer(text)]


def git(*args):
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True,
                          check=True).stdout.strip()


def machine():
    """One line on where the numbers were measured."""
    ng = subprocess.run(["ngspice", "-v"], capture_output=True, text=True) if _has("ngspice") else None
    ngv = re.search(r"ngspice-(\d+)", ng.stdout) if ng else None
    return (f"{os.cpu_count()} cores, {platform.machine()}, Python {platform.python_version()}"
            + (f", ngspice {ngv[1]}" if ngv else ""))


def _has(cmd):
    return any((Path(p) / cmd).exists() for p in os.environ.get("PATH", "").split(os.pathsep))


def run_block(cmd, stamp):
    """Run one block's command; the new body, stamp first."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "block.md"
        shell_cmd = cmd.replace("{out}", str(out))
        print(f"$ {cmd}", flush=True)
        p = subprocess.run(shell_cmd, shell=True, cwd=ROOT, stdout=subprocess.PIPE, text=True)
        if p.returncode != 0:
            sys.exit(f"failed ({p.returncode}): {cmd}")
        body = out.read_text() if "{out}" in cmd else p.stdout
    shown = cmd.replace("{out}", "-")
    return f"{stamp}: `{shown}`_\n\n{body.strip()}\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--list", action="store_true", help="list the blocks, run nothing")
    ap.add_argument("--only", action="append", default=[], help="blocks whose name contains this")
    ap.add_argument("--exact", action="store_true", help="--only names a block exactly")
    ap.add_argument("--dirty", action="store_true", help="allow uncommitted changes")
    ap.add_argument("--no-figures", action="store_true", help="skip docs/make_figures.py")
    args = ap.parse_args()
    if args.list:
        for page in PAGES:
            for name, cmd, _ in blocks(page.read_text()):
                print(f"{page.relative_to(ROOT)}  {name}: {cmd}")
        return
    dirty = bool(git("status", "--porcelain", "--untracked-files=no"))
    if dirty and not args.dirty:
        sys.exit("the work tree has uncommitted changes: commit first (or give --dirty)")
    stamp = (f"_Measured at commit `{git('rev-parse', '--short', 'HEAD')}"
             f"{'+dirty' if dirty else ''}` on {date.today().isoformat()} ({machine()})")
    for page in PAGES:
        text = page.read_text()

        def fill(m):
            if args.only and not any((s == m["name"]) if args.exact else (s in m["name"])
                                     for s in args.only):
                return m[0]
            return m[1] + run_block(m["cmd"], stamp) + m[5]

        new = BLOCK.sub(fill, text)
        if new != text:
            tmp = page.with_suffix(".md.tmp")
            tmp.write_text(new)
            tmp.replace(page)
    if not args.no_figures and not args.only:
        subprocess.run([sys.executable, "docs/make_figures.py"], cwd=ROOT, check=True)


if __name__ == "__main__":
    main()
