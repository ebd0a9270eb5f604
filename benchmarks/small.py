"""Small general circuits (250 to 550 elements): ``cnnpath simulate`` beside ``ngspice -b``;
with ``--startup``, the start-up of small jobs.

    python3 benchmarks/small.py [--runs 5] [--cases rc_tree,ring] [--keep DIR] [--markdown FILE]
    python3 benchmarks/small.py --startup [--runs 5] [--tree DIR ...] [--markdown FILE]

Writes a few seeded netlists (an RC tree, a loopy RC mesh, an RC mesh with diodes as B sources
``I=is*(exp(V/vt)-1)``, excitable cells with pwl() B sources, a ring oscillator of B-source
inverters with RC loads, and a mix of all, driven by PULSE and PWL sources), then times both
programs as whole processes writing a binary rawfile, ``--runs`` times each, and prints the
medians. cnnpath's time is split as: imports (a separate process importing what
``cnnpath simulate`` imports, interpreter start included; the floor ``import numpy,
scipy.sparse`` is printed below the table), setup (reading, flattening and the MNA system:
``setup_time`` of ``--stats``) and engine (the transient run with the rawfile streamed:
``wall_time`` of ``--stats``). Accepted points are counted from both rawfiles.

``--startup`` times whole processes of small jobs instead (``STARTUP``): ``cnnpath --help``,
``simulate`` of a 3-element RC netlist (a short run, 67 points, and tests/reference's
rc_pulse_be, 1066 points), ``solve`` on a 5 x 5 map, beside ``ngspice -b`` of the short RC and
the floors (a bare interpreter, ``import numpy``). Each ``--tree`` is a source tree run as
``python -m cnnpath`` from its folder (so it imports that tree; two trees give their ratio),
else the console script; the runs of all trees are interleaved, after one warm-up each (which
writes the bytecode caches an installed package has: the children run without
``PYTHONDONTWRITEBYTECODE``).
"""

import argparse
import json
import os
import random
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cnnpath.mna.rawfile import read_header  # noqa: E402

DIODE = "1e-14*(exp(v({a})/0.02585)-1)"
CELL_LAW = "pwl(v({a}), 0,0, 1.2,23u, 1.5,5u, 2,40u)"


def _rc_tree(rng, out, n, first=1):
    """n nodes t<k>, each tied by a resistor to an earlier one (t<first-1> is the root) and
    by a capacitor to ground."""
    for k in range(first, first + n):
        parent = rng.randrange(first - 1, k)
        out.append(f"rt{k} t{parent} t{k} {rng.uniform(0.2, 5):.3f}k")
        out.append(f"ct{k} t{k} 0 {rng.uniform(20, 500):.1f}f")


def _mesh(rng, out, nx, ny, extra, prefix="m"):
    """An nx x ny resistor mesh with a capacitor at every node and ``extra`` random chords."""
    def node(i, j):
        return f"{prefix}{i}_{j}"
    for i in range(nx):
        for j in range(ny):
            out.append(f"c{node(i, j)} {node(i, j)} 0 {rng.uniform(50, 300):.1f}f")
            if i + 1 < nx:
                out.append(f"rh{node(i, j)} {node(i, j)} {node(i + 1, j)} {rng.uniform(0.5, 3):.3f}k")
            if j + 1 < ny:
                out.append(f"rv{node(i, j)} {node(i, j)} {node(i, j + 1)} {rng.uniform(0.5, 3):.3f}k")
    for k in range(extra):
        a = node(rng.randrange(nx), rng.randrange(ny))
        b = node(rng.randrange(nx), rng.randrange(ny))
        if a != b:
            out.append(f"rx{prefix}{k} {a} {b} {rng.uniform(2, 20):.3f}k")
    return node


def rc_tree(rng):
    out = ["rc tree driven by a pulse", "v1 t0 0 PULSE(0 1 0.2n 0.1n 0.1n 2n 5n)"]
    _rc_tree(rng, out, 250)
    out += [".options method=trap", ".tran 10p 5n"]
    return out


def rc_mesh(rng):
    out = ["loopy rc mesh driven by a pwl source and a current pulse"]
    node = _mesh(rng, out, 12, 12, 40)
    out += [f"v1 in 0 PWL(0 0 1n 1 3n 1 3.5n -0.5 6n 0.2)", f"rin in {node(0, 0)} 200",
            f"i1 0 {node(11, 11)} PULSE(0 0.5m 2n 0.2n 0.2n 1n 4n)",
            ".options method=trap", ".tran 10p 5n"]
    return out


def diodes(rng):
    out = ["rc mesh with diodes to ground (B sources)"]
    node = _mesh(rng, out, 10, 10, 20)
    out += ["v1 in 0 PULSE(0 2 0.5n 0.5n 0.5n 3n 8n)", f"rin in {node(0, 0)} 100"]
    for k in range(8):
        a = node(rng.randrange(10), rng.randrange(10))
        out.append(f"bd{k} {a} 0 I={DIODE.format(a=a)}")
    out += [".options method=trap", ".tran 10p 5n"]
    return out


def cells(rng, n=100):
    out = ["excitable cells (pwl B sources) on a random coupling graph",
           ".options method=gear maxord=1"]
    for k in range(n):
        out.append(f"c{k} a{k} 0 500f")
        out.append(f"i{k} 0 a{k} 21u")
        out.append(f"b{k} a{k} 0 I={CELL_LAW.format(a=f'a{k}')}")
    for k in range(1, n):
        out.append(f"r{k} a{rng.randrange(k)} a{k} 40k")
    for k in range(n // 10):
        a, b = rng.randrange(n), rng.randrange(n)
        if a != b:
            out.append(f"rl{k} a{a} a{b} 60k")
    out.append(".ic " + " ".join(f"v(a{k})=1.1" for k in range(1, n)) + " v(a0)=1.75")
    out.append(".tran 1n 300n uic")
    return out


def ring(rng, stages=85):
    out = ["ring oscillator of B-source inverters with RC loads"]
    for k in range(stages):
        prev = f"n{(k - 1) % stages}"
        out.append(f"b{k} d{k} 0 V=1.8/(1+exp((v({prev})-0.9)/0.05))")
        out.append(f"r{k} d{k} n{k} {rng.uniform(0.8, 1.2):.3f}k")
        out.append(f"c{k} n{k} 0 {rng.uniform(80, 120):.1f}f")
    out += [".ic v(n0)=1.8", ".options method=trap", ".tran 10p 10n uic"]
    return out


def mixed(rng):
    out = ["mixed: rc tree, mesh, diodes, cells, pulse and pwl sources",
           "v1 t0 0 PULSE(0 1.5 0.3n 0.2n 0.2n 3n 7n)",
           "v2 m0_0 0 PWL(0 0 2n 0.8 5n 0.8 6n 0)"]
    _rc_tree(rng, out, 150)
    node = _mesh(rng, out, 8, 8, 10)
    out.append(f"rj t{rng.randrange(1, 151)} {node(7, 7)} 2k")
    for k in range(6):
        a = f"t{rng.randrange(1, 151)}"
        out.append(f"bd{k} {a} 0 I={DIODE.format(a=a)}")
    for k in range(10):
        a = node(rng.randrange(8), rng.randrange(8))
        out.append(f"bc{k} {a} 0 I={CELL_LAW.format(a=a).replace('u,', 'm,').replace('40u', '40m')}")
    out += [".options method=trap", ".tran 10p 5n"]
    return out


CASES = {"rc_tree": rc_tree, "rc_mesh": rc_mesh, "diodes": diodes, "cells": cells,
         "ring": ring, "mixed": mixed}


def write_case(name, path, seed=14):
    """The netlist of case ``name`` (seeded); returns its element count."""
    lines = CASES[name](random.Random(f"{name}-{seed}"))
    lines.append(".end")
    path.write_text("\n".join(lines) + "\n")
    return sum(1 for s in lines[1:] if s[:1].isalpha())


def cnnpath_command():
    """The ``cnnpath`` console script run by this interpreter (not a version manager's shim,
    whose own start-up is not cnnpath's)."""
    script = Path(sys.executable).parent / "cnnpath"
    if script.is_file():
        return [sys.executable, str(script)]
    return [shutil.which("cnnpath") or "cnnpath"]


def _children_cpu():
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def timed(cmd, cwd, env=None):
    """(wall seconds, CPU seconds: user + system) of one whole-process run."""
    c0, t0 = _children_cpu(), time.perf_counter()
    p = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, env=env)
    dt, cpu = time.perf_counter() - t0, _children_cpu() - c0
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, cmd))} failed ({p.returncode}):\n"
                           f"{p.stdout[-1500:]}{p.stderr[-1500:]}")
    return dt, cpu


IMPORTS = "import cnnpath.flows.cli, cnnpath.flows.cmd_simulate"
FLOOR = "import numpy, scipy.sparse"


def measure(name, work, runs):
    """Medians over ``runs`` interleaved runs of both programs on case ``name``."""
    net = work / f"{name}.cir"
    elements = write_case(name, net)
    ng_raw, cnn_raw, stats = work / f"{name}.ng.raw", work / f"{name}.cnn.raw", work / f"{name}.json"
    cnn = cnnpath_command() + ["simulate", str(net), "-o", str(cnn_raw), "-q",
                               "--stats", str(stats)]
    cols = {k: [] for k in ("ngspice", "cnnpath", "setup", "engine")}
    for _ in range(runs):  # interleaved: both see the same load
        cols["ngspice"].append(timed(["ngspice", "-b", "-r", str(ng_raw), str(net)], work))
        cols["cnnpath"].append(timed(cnn, work))
        st = json.loads(stats.read_text())
        cols["setup"].append((st["setup_time"], st["setup_cpu_time"]))
        cols["engine"].append((st["wall_time"], st["engine_cpu_time"]))
    row = {k: _medians(v) for k, v in cols.items()}
    row.update(case=name, elements=elements, points_ng=read_header(str(ng_raw))[3],
               points_cnn=read_header(str(cnn_raw))[3])
    return row


def _medians(pairs):
    return tuple(statistics.median(p[i] for p in pairs) for i in (0, 1))


def python_time(code, runs):
    """(wall, CPU) medians of ``python3 -c code`` as a whole process."""
    return _medians([timed([sys.executable, "-c", code], None) for _ in range(runs)])


def _pair(p):
    return f"{p[0]:.3f} / {p[1]:.3f}"


def table(rows, imports, floor, bare):
    """The markdown table; every time is wall / CPU seconds (medians)."""
    head = ("| case | elements | ngspice | cnnpath | cnnpath / ngspice | imports | setup | engine "
            "| engine / ngspice | points ngspice | points cnnpath |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        ng, cn, en = r["ngspice"], r["cnnpath"], r["engine"]
        lines.append(f"| {r['case']} | {r['elements']} | {_pair(ng)} | {_pair(cn)} | "
                     f"{cn[0] / ng[0]:.1f} / {cn[1] / ng[1]:.1f} | {_pair(imports)} | "
                     f"{_pair(r['setup'])} | {_pair(en)} | {en[0] / ng[0]:.2f} / "
                     f"{en[1] / ng[1]:.2f} | {r['points_ng']} | {r['points_cnn']} |")
    lines.append("")
    lines.append("Times in seconds, wall / CPU (user + system), medians. imports: "
                 f"`python3 -c \"{IMPORTS}\"` as a whole process; its floor `python3 -c "
                 f"\"{FLOOR}\"` {_pair(floor)}; `python3 -c pass` {_pair(bare)}.")
    return "\n".join(lines)


SHORT_RC = """rc low-pass, a short run
v1 in 0 PULSE(0 1 1n 1n 1n 20n 50n)
r1 in out 1k
c1 out 0 10p
.tran 1n 20n
.end
"""
SMALL_MAP = ".....\n.#.#.\n.....\n.#.#.\n.....\n"
STARTUP = [  # (job, cnnpath's arguments; {w}: the work folder)
    ("--help", ["--help"]),
    ("simulate rc (67 points)", ["simulate", "{w}/rc.cir", "-o", "{w}/rc.raw", "-q"]),
    ("simulate rc_pulse_be (1066 points)",
     ["simulate", str(ROOT / "tests" / "reference" / "rc_pulse_be.cir"), "-o",
      "{w}/pulse.raw", "-q"]),
    ("solve 5x5 map", ["solve", "{w}/map.txt", "--start", "0,0", "--target", "4,4",
                       "--json", "{w}/solve.json"]),
]


def startup(runs, trees, work):
    """{job: [(wall, CPU) medians per tree]} of the ``STARTUP`` jobs and the floors."""
    (work / "rc.cir").write_text(SHORT_RC)
    (work / "map.txt").write_text(SMALL_MAP)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    commands = [(None, [sys.executable, "-m", "cnnpath"], t) for t in trees] if trees else \
        [(None, cnnpath_command(), None)]
    jobs = [(name, [[*cmd, *(a.format(w=work) for a in args)] for _, cmd, _ in commands])
            for name, args in STARTUP]
    jobs += [("ngspice -b, short rc", [["ngspice", "-b", "-r", str(work / "ng.raw"),
                                        str(work / "rc.cir")]]),
             ("python3 -c pass", [[sys.executable, "-c", "pass"]]),
             ("python3 -c 'import numpy'", [[sys.executable, "-c", "import numpy"]])]
    cwds = [t for _, _, t in commands]
    times = {name: [[] for _ in cmds] for name, cmds in jobs}
    for r in range(runs + 1):  # the first round is the warm-up
        for name, cmds in jobs:
            for k, cmd in enumerate(cmds):
                got = timed(cmd, cwds[k] if len(cmds) == len(cwds) else work, env)
                if r:
                    times[name][k].append(got)
    return {name: [_medians(t) for t in ts] for name, ts in times.items()}


def startup_table(results, trees):
    """The markdown table of ``startup``: wall / CPU medians per tree (and their ratio)."""
    heads = [f"`{t}`" for t in trees] if trees else ["cnnpath"]
    ratio = len(heads) == 2
    head = "| job | " + " | ".join(heads) + (" | CPU second / first |" if ratio else " |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for name, meds in results.items():
        cells = [_pair(m) for m in meds] + [""] * (len(heads) - len(meds))
        row = f"| {name} | " + " | ".join(cells) + " |"
        if ratio:
            row += f" {meds[1][1] / meds[0][1]:.2f} |" if len(meds) == 2 else " |"
        lines.append(row)
    lines.append("")
    lines.append("Whole processes, seconds, wall / CPU (user + system), medians after one "
                 "warm-up; the jobs without a tree column run once per round.")
    return "\n".join(lines)


def selected(ap, text, cases):
    """The case names of a comma-separated ``--cases`` value (an argparse error if unknown)."""
    names = [c.strip() for c in text.split(",") if c.strip()]
    unknown = [c for c in names if c not in cases]
    if unknown:
        ap.error(f"unknown case(s): {', '.join(unknown)}")
    return names


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="runs of each program per case (medians)")
    ap.add_argument("--cases", default=",".join(CASES), help="comma-separated: " + ", ".join(CASES))
    ap.add_argument("--keep", type=Path, help="write netlists and rawfiles here (kept)")
    ap.add_argument("--markdown", type=Path, help="also write the table to this file")
    ap.add_argument("--startup", action="store_true",
                    help="time the start-up of small jobs instead (STARTUP)")
    ap.add_argument("--tree", action="append", type=Path, default=[],
                    help="with --startup: a source tree to run as python -m cnnpath "
                         "(repeatable)")
    args = ap.parse_args()
    if args.startup:
        with tempfile.TemporaryDirectory() as tmp:
            work = args.keep or Path(tmp)
            work.mkdir(parents=True, exist_ok=True)
            trees = [t.resolve() for t in args.tree]
            text = startup_table(startup(args.runs, trees, work.resolve()), trees)
        print(text)
        if args.markdown:
            args.markdown.write_text(text + "\n")
        return
    names = selected(ap, args.cases, CASES)
    with tempfile.TemporaryDirectory() as tmp:
        work = args.keep or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        rows = [measure(name, work, args.runs) for name in names]
    imports = python_time(IMPORTS, args.runs)
    floor = python_time(FLOOR, args.runs)
    bare = python_time("pass", args.runs)
    text = table(rows, imports, floor, bare)
    print(text)
    if args.markdown:
        args.markdown.write_text(text + "\n")


if __name__ == "__main__":
    main()
