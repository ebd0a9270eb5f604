"""Regenerate every figure and the table of docs/reproduction.md by running cnnpath's commands.

    python3 docs/make_figures.py            # all runs (several minutes on 2 cores)
    python3 docs/make_figures.py --table    # only re-render the table from figures/results.json

Each number in the table is parsed from the output of the command shown beside it (run here
with ``cnnpath`` on PATH); the raw outputs are kept in docs/figures/results.json. Large
intermediate files (netlists, rawfiles) go to a temporary folder and are removed.
"""

import json
import re
import shlex
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FIG = Path("docs/figures")
RESULTS = ROOT / FIG / "results.json"
REPORT = ROOT / "docs" / "reproduction.md"
BEGIN, END = "<!-- table:begin -->", "<!-- table:end -->"

TABLE1 = {18: 36.06, 19: 27.02, 20: 21.19, 21: 16.92, 22: 13.43, 23: 10.22}
CP1 = {18: 27.7, 19: 37.0, 20: 47.2, 21: 59.1, 22: 74.4, 23: 97.8}
EXAMPLES = {"room": ((5, 5), [(41, 4), (45, 37), (77, 16), (76, 77), (2, 40)]),
            "maze": ((3, 3), [(11, 25), (35, 46), (55, 8), (77, 77), (8, 62)])}
PAPER_P = {"room": (140, 164.63), "maze": (235, 465.21)}


class Runner:
    """Run ``cnnpath`` commands from the repository root; remember each as shown in the docs."""

    def __init__(self, tmp):
        self.tmp = str(tmp)
        self.log = {}

    def __call__(self, key, *args):
        cmd = ["cnnpath", *map(str, args)]
        shown = shlex.join(cmd).replace(self.tmp + "/", "")
        print(f"$ {shown}", flush=True)
        p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        if p.returncode not in (0, 1):
            sys.exit(f"failed ({p.returncode}): {shown}\n{p.stderr}")
        self.log[key] = {"command": shown, "stdout": p.stdout, "stderr": p.stderr}
        return p.stdout + p.stderr


def run_all(tmp):
    run = Runner(tmp)
    t = Path(tmp)
    res = {}
    # cell and speed (Table 1, V_L, V_H, t_p, c_p)
    speed_json = FIG / "speed.json"
    run("speed", "speed", "--json", speed_json)
    res["speed"] = json.loads((ROOT / speed_json).read_text())
    run("fig_cell", "plot", "cell", "-o", FIG / "fig-cell.png")
    run("fig_speed", "plot", "speed", "--json", speed_json, "-o", FIG / "fig-speed.png")
    out = run("fig_transitions", "plot", "transitions", "-o", FIG / "fig-transitions.png")
    # wave completion across an 80x80 array without obstacles
    free = t / "free80.txt"
    free.write_text(("." * 80 + "\n") * 80)
    for key, target, gif in (("free_corner", "0,0", FIG / "wave-free80.gif"),
                             ("free_centre", "40,40", t / "centre.gif")):
        out = run(key, "animate", "wave", free, "--target", target, "-q", "-o", gif)
        res[key] = _last_crossing(out)
    # room and maze: wave frames (Figs. 5, 6), a wave GIF, paths (Figs. 7, 8)
    for name, (target, starts) in EXAMPLES.items():
        m = f"examples/{name}.png"
        tgt = f"{target[0]},{target[1]}"
        run(f"{name}_compile", "compile", m, "--target", tgt, "-o", t / f"{name}.cir")
        run(f"{name}_simulate", "simulate", t / f"{name}.cir", "-q", "-o", t / f"{name}.raw")
        run(f"{name}_frames", "plot", "frames", t / f"{name}.raw", "--map", m,
            "-o", FIG / f"fig-{name}-frames.png")
        out = run(f"{name}_gif", "animate", "wave", t / f"{name}.raw", "--map", m, "-q",
                  "-o", FIG / f"wave-{name}.gif")
        res[f"{name}_complete"] = _last_crossing(out)
        (t / f"{name}.raw").unlink()
        args = [a for s in starts for a in ("--start", f"{s[0]},{s[1]}")]
        out = run(f"{name}_paths", "plot", "paths", m, "--target", tgt, *args, "-q",
                  "-o", FIG / f"fig-{name}-paths.png")
        res[f"{name}_steps"] = {s: int(n) for s, n in
                                re.findall(r"start (\d+,\d+): (\d+) steps", out)}
        p_long = max(res[f"{name}_steps"].values())
        out = run(f"{name}_eq5", "estimate", "--steps", p_long, "--json", "-")
        res[f"{name}_eq5"] = json.loads(run.log[f"{name}_eq5"]["stdout"])
        p_paper = PAPER_P[name][0]
        run(f"{name}_eq5_paper", "estimate", "--steps", p_paper, "--tp", "16.92n",
            "--json", "-")
        res[f"{name}_eq5_paper"] = json.loads(run.log[f"{name}_eq5_paper"]["stdout"])
    out = run("solve_gif", "animate", "solve", "examples/room.png", "--start", "5,13",
              "--target", "5,5", "-q", "-o", FIG / "solve-room.gif")
    res["solve_gif"] = out.strip().splitlines()[-1]
    run("eq6", "estimate", "--array", "80x80", "--json", "-")
    res["eq6"] = json.loads(run.log["eq6"]["stdout"])
    run("eq6_paper", "estimate", "--array", "80x80", "--tp", "16.92n", "--json", "-")
    res["eq6_paper"] = json.loads(run.log["eq6_paper"]["stdout"])
    return {"results": res, "commands": run.log}


def _last_crossing(text):
    m = re.search(r"reached (\d+) of (\d+) .*?last crossed V_W at ([\d.]+) ns", text)
    if not m:
        sys.exit(f"no completion line in:\n{text}")
    return {"reached": int(m.group(1)), "cells": int(m.group(2)), "t_ns": float(m.group(3))}


def table(doc):
    """The reproduction table (markdown) from a results document."""
    r, c = doc["results"], doc["commands"]
    rows = []

    def row(what, paper, ours, key):
        rows.append(f"| {what} | {paper} | {ours} | `{c[key]['command']}` |")

    sp = r["speed"]
    row("V_L at 21 uA", "0.97 V", f"{sp['VL']:.4f} V", "speed")
    row("V_H at 21 uA", "1.75 V", f"{sp['VH']:.4f} V", "speed")
    pts = {round(p["ib"] * 1e6): p for p in sp["points"]}
    for ib, tp in TABLE1.items():
        if ib in pts:
            row(f"Table 1: t_p at {ib} uA", f"{tp:.2f} ns",
                f"{pts[ib]['tp'] * 1e9:.2f} ns ({(pts[ib]['tp'] * 1e9 / tp - 1) * 100:+.1f} %)",
                "speed")
    for ib, cp in CP1.items():
        if ib in pts:
            row(f"Table 1: c_p at {ib} uA", f"{cp:.1f} cells/us",
                f"{pts[ib]['cp'] * 1e-6:.1f} cells/us", "speed")
    fc, fm = r["free_corner"], r["free_centre"]
    row("wave completion, 80x80 without obstacles, source at a corner", "around 2 us",
        f"{fc['t_ns'] / 1e3:.3f} us ({fc['reached']} of {fc['cells']} cells)", "free_corner")
    row("wave completion, 80x80 without obstacles, source at the centre", "around 2 us",
        f"{fm['t_ns'] / 1e3:.3f} us ({fm['reached']} of {fm['cells']} cells)", "free_centre")
    for name in EXAMPLES:
        pp, ts = PAPER_P[name]
        steps = r[f"{name}_steps"]
        row(f"{name}: path lengths (start: steps)", f"longest {pp} steps (Fig. "
            f"{7 if name == 'room' else 8})",
            ", ".join(f"{s}: {n}" for s, n in steps.items()), f"{name}_paths")
        e = r[f"{name}_eq5"]
        row(f"{name}: T_S of the longest path, eq. (5)", f"{ts} us ({pp} steps)",
            f"{e['T_S'] * 1e6:.2f} us ({max(steps.values())} steps, t_p = "
            f"{e.get('tp', float('nan')) * 1e9:.2f} ns)", f"{name}_eq5")
        e = r[f"{name}_eq5_paper"]
        row(f"eq. (5) at P = {pp}, t_p = 16.92 ns", f"{ts} us", f"{e['T_S'] * 1e6:.2f} us",
            f"{name}_eq5_paper")
        x = r[f"{name}_complete"]
        row(f"{name}: one wave fills its region (Fig. {5 if name == 'room' else 6})",
            "(figure only)", f"{x['t_ns'] / 1e3:.3f} us ({x['reached']} of {x['cells']} free "
            "cells)", f"{name}_gif")
    row("eq. (6), 80x80, t_p = 16.92 ns", "86.60 ms",
        f"{r['eq6_paper']['T_S_max'] * 1e3:.2f} ms", "eq6_paper")
    row("eq. (6), 80x80, cnnpath's t_p", "86.60 ms", f"{r['eq6']['T_S_max'] * 1e3:.2f} ms",
        "eq6")
    head = ["| quantity | paper | cnnpath | command |", "|---|---|---|---|"]
    return "\n".join(head + rows) + "\n"


def write_report(doc):
    text = REPORT.read_text()
    a, b = text.index(BEGIN) + len(BEGIN), text.index(END)
    REPORT.write_text(text[:a] + "\n" + table(doc) + text[b:])
    print(f"wrote the table into {REPORT}")


def main(argv):
    if "--table" not in argv:
        (ROOT / FIG).mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory() as tmp:
            doc = run_all(tmp)
        RESULTS.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    doc = json.loads(RESULTS.read_text())
    write_report(doc)


if __name__ == "__main__":
    main(sys.argv[1:])
