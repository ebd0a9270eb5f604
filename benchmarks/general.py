"""General circuits (100 to 5000 elements): ``cnnpath simulate`` beside ``ngspice -b``.

    python3 benchmarks/general.py [--cases inv_40,adder_4] [--runs 3] [--keep DIR]
                                  [--markdown FILE] [--json FILE] [--check] [--no-arrays]
                                  [--only-arrays] [--array-tstop 300n] [--baseline DIR]
    python3 benchmarks/general.py --table-from before.json [more.json ...]

Writes a seeded set of netlists in the documented subset (docs/netlist.md): level-1 CMOS
inverter chains, ring oscillators and ripple-carry adders of NAND gates; B-source Roessler
oscillators coupled by resistors, diode meshes and B-source inverter rings; RC trees and
meshes. Each runs ``--runs`` times, interleaved, through ``ngspice -b -r out.raw`` and
``cnnpath simulate --stats`` (both writing binary rawfiles) as whole processes; the table
gives medians of ngspice's wall and CPU time, cnnpath's whole process, its
``engine_cpu_time`` and, apart from it, the CPU time cnnpath spent loading libraries on first
use (``import_cpu_time``: SciPy's modules; ``jit_cpu_time``: numba and its kernels' machine
code), the ratio engine CPU / ngspice CPU per netlist, and the median ratio.
``--check`` compares, for the cases that have one, the first upward crossings of a node
(inverter chains, rings, adders: half the supply; Roessler: x = 0) of both rawfiles, so the
timings compare like with like. A netlist cnnpath fails on is listed as failed and left
out of the medians. ``--baseline`` runs a second cnnpath, a source checkout DIR or a commit
of this repository (unpacked to a temporary folder), in the same interleaved turns, and adds
a table of both engines' CPU and whether their rawfiles are identical bit for bit (a MOS
netlist runs once through each first, untimed, so that a fresh checkout's numba kernels are
compiled into its cache before the timed runs load them from it); there
the engine CPU includes the loading (``loaded``), as a baseline from before the loading was
counted apart reports it.

The second table (skipped with ``--no-arrays``) is the engine CPU of the room example
(``cnnpath compile examples/room.png --target 5,5``) with MOS pass gates (``--gates mos``)
against the default resistor gates, simulated until ``--array-tstop``, without and with the
libraries loaded on first use (``loaded``, as the baseline's is given).
"""

import argparse
import json
import random
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from cnnpath.mna.rawfile import read_header, read_raw  # noqa: E402
from small import _mesh, _rc_tree, cells, cnnpath_command, ring, selected, timed  # noqa: E402

VDD = 1.8
MODELS = [".model nch nmos (level=1 vto=0.45 kp=120u gamma=0.4 phi=0.7 lambda=0.05 ld=0.02u)",
          ".model pch pmos (level=1 vto=-0.45 kp=40u gamma=0.4 phi=0.7 lambda=0.06 ld=0.02u)"]


def _inverter(out, name, a, y, cload):
    out.append(f"mp{name} {y} {a} vdd vdd pch w=2u l=0.18u")
    out.append(f"mn{name} {y} {a} 0 0 nch w=1u l=0.18u")
    out.append(f"c{name} {y} 0 {cload:.1f}f")


def _nand(out, name, a, b, y, rng):
    """A CMOS NAND: two parallel PMOS to vdd, two series NMOS to ground, a load."""
    mid = f"{name}m"
    out.append(f"mpa{name} {y} {a} vdd vdd pch w=2u l=0.18u")
    out.append(f"mpb{name} {y} {b} vdd vdd pch w=2u l=0.18u")
    out.append(f"mna{name} {y} {a} {mid} 0 nch w=2u l=0.18u")
    out.append(f"mnb{name} {mid} {b} 0 0 nch w=2u l=0.18u")
    out.append(f"c{name} {y} 0 {rng.uniform(3, 6):.2f}f")


def inv_chain(stages):
    def make(rng):
        out = [f"cmos inverter chain of {stages} stages", f"vdd vdd 0 {VDD}",
               f"vin i0 0 PULSE(0 {VDD} 0.2n 0.1n 0.1n 2n 4n)"]
        for k in range(stages):
            _inverter(out, f"i{k}", f"i{k}", f"i{k + 1}", rng.uniform(3, 8))
        tstop = max(6e-9, stages * 40e-12 + 4e-9)
        # past about 100 stages the engine's operating point fails (gmin and source
        # stepping) where ngspice's converges: those chains start from zero (UIC)
        uic = " uic" if stages > 100 else ""
        return out + MODELS + [f".tran 10p {tstop * 1e9:.0f}n{uic}"], f"i{stages}"
    return make


def ring_mos(stages):
    def make(rng):
        out = [f"cmos ring oscillator of {stages} stages", f"vdd vdd 0 {VDD}"]
        for k in range(stages):
            _inverter(out, f"r{k}", f"r{k}", f"r{(k + 1) % stages}", rng.uniform(3, 8))
        tstop = max(5e-9, stages * 150e-12)
        return out + MODELS + [".ic v(r0)=0", f".tran 10p {tstop * 1e9:.0f}n uic"], "r1"
    return make


def adder(bits):
    """Ripple-carry adder of NAND full adders (9 NANDs each), A and B pulse trains."""
    def make(rng):
        out = [f"{bits}-bit ripple-carry adder of cmos nand gates", f"vdd vdd 0 {VDD}",
               "vc c0 0 0"]
        for k in range(bits):
            per = 2 ** (k % 3 + 1) * 2
            out.append(f"va{k} a{k} 0 PULSE(0 {VDD} {0.3 + 0.1 * k:.1f}n 0.1n 0.1n "
                       f"{per / 2 - 0.1:.1f}n {per}n)")
            out.append(f"vb{k} b{k} 0 PULSE({VDD} 0 {0.5 + 0.1 * k:.1f}n 0.1n 0.1n 1.9n 4n)")
            a, b, c = f"a{k}", f"b{k}", f"c{k}"
            g = [f"g{k}_{j}" for j in range(9)]
            n = [f"n{k}_{j}" for j in range(9)]
            _nand(out, g[0], a, b, n[0], rng)
            _nand(out, g[1], a, n[0], n[1], rng)
            _nand(out, g[2], b, n[0], n[2], rng)
            _nand(out, g[3], n[1], n[2], n[3], rng)  # a xor b
            _nand(out, g[4], n[3], c, n[4], rng)
            _nand(out, g[5], n[3], n[4], n[5], rng)
            _nand(out, g[6], c, n[4], n[6], rng)
            _nand(out, g[7], n[5], n[6], f"s{k}", rng)  # sum
            _nand(out, g[8], n[4], n[0], f"c{k + 1}", rng)  # carry
        return out + MODELS + [".tran 10p 12n"], f"c{bits}"
    return make


def roessler(count):
    """``count`` Roessler oscillators (a = b = 0.2, c = 3: a limit cycle), state on 1 F
    capacitors fed by B current sources, each x coupled to the next by a resistor."""
    def make(rng):
        out = [f"{count} roessler oscillators coupled by resistors"]
        for k in range(count):
            x, y, z = f"x{k}", f"y{k}", f"z{k}"
            for v in (x, y, z):
                out.append(f"c{v} {v} 0 1")
            out.append(f"bx{k} 0 {x} I=-v({y})-v({z})")
            out.append(f"by{k} 0 {y} I=v({x})+0.2*v({y})")
            out.append(f"bz{k} 0 {z} I=0.2+v({z})*(v({x})-3)")
            out.append(f"rc{k} {x} x{(k + 1) % count} {rng.uniform(20, 40):.2f}")
        ic = " ".join(f"v(x{k})={rng.uniform(0.5, 1.5):.3f} v(y{k})=0 v(z{k})=0"
                      for k in range(count))
        return out + [".ic " + ic, ".options method=trap", ".tran 0.01 60 uic"], "x0"
    return make


def sigmoid_mesh(nx):
    """An RC mesh whose nodes feed B-source sigmoid neurons driving their neighbours."""
    def make(rng):
        out = ["rc mesh of b-source sigmoid neurons"]
        node = _mesh(rng, out, nx, nx, nx)
        out += [f"v1 in 0 PULSE(0 1 0.5n 0.5n 0.5n 3n 8n)", f"rin in {node(0, 0)} 500"]
        for i in range(nx):
            for j in range(nx):
                a, b = node(i, j), node((i + 1) % nx, (j + 2) % nx)
                out.append(f"bs{i}_{j} 0 {b} I=1e-4/(1+exp(-(v({a})-0.4)/0.05))")
        return out + [".options method=trap", ".tran 10p 10n"], None
    return make


def diode_mesh(nx):
    def make(rng):
        out = ["rc mesh with b-source diodes to ground"]
        node = _mesh(rng, out, nx, nx, nx * 2)
        out += ["v1 in 0 PULSE(0 2 0.5n 0.5n 0.5n 3n 8n)", f"rin in {node(0, 0)} 100"]
        for k in range(nx * nx // 6):
            a = node(rng.randrange(nx), rng.randrange(nx))
            out.append(f"bd{k} {a} 0 I=1e-14*(exp(v({a})/0.02585)-1)")
        return out + [".options method=trap", ".tran 10p 5n"], None
    return make


def rc_tree(n):
    def make(rng):
        out = [f"rc tree of {n} nodes", "v1 t0 0 PULSE(0 1 0.2n 0.1n 0.1n 2n 5n)"]
        _rc_tree(rng, out, n)
        return out + [".options method=trap", ".tran 10p 5n"], None
    return make


def rc_mesh(nx):
    def make(rng):
        out = [f"rc mesh {nx} x {nx}"]
        node = _mesh(rng, out, nx, nx, nx)
        out += [f"v1 in 0 PWL(0 0 1n 1 3n 1 3.5n -0.5 6n 0.2)", f"rin in {node(0, 0)} 200",
                f"i1 0 {node(nx - 1, nx - 1)} PULSE(0 0.5m 2n 0.2n 0.2n 1n 4n)",
                ".options method=trap", ".tran 10p 5n"]
        return out, None
    return make


def _bring(stages):
    return lambda rng: (ring(rng, stages), "n1")


def _cells(n):
    return lambda rng: (cells(rng, n), None)


CASES = {
    "inv_40": inv_chain(40), "inv_150": inv_chain(150), "inv_500": inv_chain(500),
    "ringmos_35": ring_mos(35), "ringmos_101": ring_mos(101), "ringmos_301": ring_mos(301),
    "adder_2": adder(2), "adder_4": adder(4), "adder_8": adder(8), "adder_16": adder(16),
    "roessler_17": roessler(17), "roessler_50": roessler(50), "roessler_200": roessler(200),
    "sigmoid_8": sigmoid_mesh(8), "sigmoid_20": sigmoid_mesh(20),
    "diodes_10": diode_mesh(10), "diodes_25": diode_mesh(25),
    "bring_85": _bring(85), "cells_100": _cells(100),
    "rctree_250": rc_tree(250), "rctree_2400": rc_tree(2400),
    "rcmesh_12": rc_mesh(12), "rcmesh_40": rc_mesh(40),
}


def write_case(name, path, seed=28):
    """Write case ``name`` (seeded); (element count, node whose crossings are checked)."""
    lines, probe = CASES[name](random.Random(f"{name}-{seed}"))
    lines.append(".end")
    path.write_text("\n".join(lines) + "\n")
    return sum(1 for s in lines[1:] if s[:1].isalpha()), probe


def crossings(raw, node, level):
    """Upward crossing times of v(node) through ``level``, linearly interpolated."""
    names, data, _ = read_raw(str(raw))
    low = [n.lower() for n in names]
    t, v = data[:, low.index("time")], data[:, low.index(f"v({node})")]
    k = np.flatnonzero((v[:-1] < level) & (v[1:] >= level))
    return t[k] + (level - v[k]) * (t[k + 1] - t[k]) / (v[k + 1] - v[k])


def loaded(st):
    """Engine CPU with the libraries loaded on first use (a stats file of any version)."""
    return st["engine_cpu_time"] + st.get("import_cpu_time", 0.0) + st.get("jit_cpu_time", 0.0)


def measure(name, work, runs, check, baseline=None):
    net = work / f"{name}.cir"
    elements, probe = write_case(name, net)
    ng_raw, cnn_raw, stats = (work / f"{name}.{s}" for s in ("ng.raw", "cnn.raw", "json"))
    base_raw, base_stats = work / f"{name}.base.raw", work / f"{name}.base.json"

    def cnn(raw, st):
        return cnnpath_command() + ["simulate", str(net), "-o", str(raw), "-q", "--stats",
                                    str(st)]
    ng, whole, eng, loads, base = [], [], [], [], []
    for _ in range(runs):  # interleaved: all see the same load
        ng.append(timed(["ngspice", "-b", "-r", str(ng_raw), str(net)], work))
        try:
            if baseline is not None:
                cpu = timed(["env", f"PYTHONPATH={baseline}"] + cnn(base_raw, base_stats),
                            work)[1]
                base.append((loaded(json.loads(base_stats.read_text())), cpu))
            whole.append(timed(cnn(cnn_raw, stats), work))
        except RuntimeError as e:  # reported in the table, left out of the medians
            return dict(case=name, elements=elements, failed=str(e).splitlines()[-1])
        st = json.loads(stats.read_text())
        eng.append(st["engine_cpu_time"])
        loads.append((st.get("import_cpu_time", 0.0), st.get("jit_cpu_time", 0.0), loaded(st)))
    row = dict(case=name, elements=elements, ng_wall=statistics.median(p[0] for p in ng),
               ng_cpu=statistics.median(p[1] for p in ng),
               cnn_wall=statistics.median(p[0] for p in whole),
               cnn_cpu=statistics.median(p[1] for p in whole), engine=statistics.median(eng),
               imports=statistics.median(p[0] for p in loads),
               jit=statistics.median(p[1] for p in loads),
               loaded=statistics.median(p[2] for p in loads),
               points_ng=read_header(str(ng_raw))[3], points_cnn=read_header(str(cnn_raw))[3])
    if base:
        a, b = read_raw(str(base_raw))[1], read_raw(str(cnn_raw))[1]
        row.update(base_engine=statistics.median(b[0] for b in base),
                   base_cpu=statistics.median(b[1] for b in base),
                   base_same=bool(a.shape == b.shape and np.array_equal(a, b)))
    if check and probe is not None:
        level = 0.0 if name.startswith("roessler") else VDD / 2
        a, b = crossings(ng_raw, probe, level), crossings(cnn_raw, probe, level)
        m = min(len(a), len(b), 5)
        row["check"] = (len(a), len(b), float(np.max(np.abs(a[:m] - b[:m]))) if m else None)
    return row


def table(rows):
    head = ("| case | elements | points ngspice / cnnpath | ngspice wall / CPU | cnnpath wall / CPU "
            "| engine CPU | import / JIT CPU | engine / ngspice CPU | whole / ngspice wall |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    failed = [r for r in rows if "failed" in r]
    rows = [r for r in rows if "failed" not in r]
    for r in rows:
        lines.append(f"| {r['case']} | {r['elements']} | {r['points_ng']} / {r['points_cnn']} | "
                     f"{r['ng_wall']:.3f} / {r['ng_cpu']:.3f} | {r['cnn_wall']:.3f} / "
                     f"{r['cnn_cpu']:.3f} | {r['engine']:.3f} | {_loads(r)} | "
                     f"{r['engine'] / r['ng_cpu']:.1f} | "
                     f"{r['cnn_wall'] / r['ng_wall']:.1f} |")
    for r in failed:
        lines.append(f"| {r['case']} | {r['elements']} | cnnpath failed: {r['failed']} |")
    e = statistics.median(r["engine"] / r["ng_cpu"] for r in rows)
    w = statistics.median(r["cnn_wall"] / r["ng_wall"] for r in rows)
    el = statistics.median(r.get("loaded", r["engine"]) / r["ng_cpu"] for r in rows)
    lines += ["", f"Median ratio over {len(rows)} netlists: engine CPU / ngspice CPU {e:.1f} "
              f"({el:.1f} with the libraries loaded on first use), "
              f"cnnpath / ngspice whole-process wall {w:.1f}. Times in seconds, medians; "
              "engine CPU without the import / JIT CPU (libraries loaded on first use)."]
    based = [r for r in rows if "base_engine" in r]
    if based:
        lines += ["", "| case | baseline engine CPU, loaded | engine CPU, loaded | baseline / now "
                  "| baseline "
                  "whole CPU | whole CPU | rawfile identical |", "|---|---|---|---|---|---|---|"]
        for r in based:
            now = r.get("loaded", r["engine"])
            lines.append(f"| {r['case']} | {r['base_engine']:.3f} | {now:.3f} | "
                         f"{r['base_engine'] / now:.2f} | "
                         + (f"{r['base_cpu']:.3f} | " if "base_cpu" in r else "- | ")
                         + f"{r['cnn_cpu']:.3f} | "
                         f"{'yes' if r['base_same'] else 'NO'} |")
        gain = statistics.median(r["base_engine"] / r.get("loaded", r["engine"]) for r in based)
        lines += ["", f"Median baseline / now: {gain:.2f} (engine CPU with the libraries "
                  "loaded on first use); baseline loaded engine CPU / ngspice CPU median "
                  f"{statistics.median(r['base_engine'] / r['ng_cpu'] for r in based):.1f}."]
    checks = [r for r in rows if "check" in r]
    if checks:
        lines += ["", "| case | crossings ngspice / cnnpath | max |dt| of the first 5 |",
                  "|---|---|---|"]
        for r in checks:
            na, nb, d = r["check"]
            lines.append(f"| {r['case']} | {na} / {nb} | {'-' if d is None else f'{d:.3g} s'} |")
    return "\n".join(lines)


def _loads(row):
    """The import / JIT CPU cell of a row ("-" for rows kept before they were measured)."""
    if "imports" not in row:
        return "-"
    return f"{row['imports']:.3f} / {row['jit']:.3f}"


def arrays(work, runs, tstop, baseline=None):
    """Engine CPU of the room with resistor and MOS pass gates (and of the baseline's)."""
    rows = []
    for gates in ("resistor", "mos"):
        net = work / f"room_{gates}.cir"
        cmd = cnnpath_command() + ["compile", str(ROOT / "examples" / "room.png"), "--target",
                                   "5,5", "-o", str(net)]
        if gates == "mos":
            cmd += ["--gates", "mos"]
        subprocess.run(cmd, check=True, capture_output=True)
        text = net.read_text()
        lines = [f".tran 1n {tstop}" if s.lower().startswith(".tran") else s
                 for s in text.splitlines()]
        net.write_text("\n".join(lines) + "\n")
        stats = work / f"room_{gates}.json"
        sim = cnnpath_command() + ["simulate", str(net), "-q", "--stats", str(stats),
                                   "--crossings", str(work / f"room_{gates}.npy")]
        eng, eng_loaded, base = [], [], []
        for _ in range(runs):
            for prefix, out in ((["env", f"PYTHONPATH={baseline}"], base), ([], eng)):
                if prefix and baseline is None:
                    continue
                timed(prefix + sim, work)
                st = json.loads(stats.read_text())
                out.append(loaded(st) if prefix else st["engine_cpu_time"])
                if not prefix:
                    eng_loaded.append(loaded(st))
        rows.append((gates, statistics.median(eng), statistics.median(eng_loaded),
                     st.get("points"), statistics.median(base) if base else None))
    out = ["| gates | engine CPU (s) | engine CPU, loaded (s) | points "
           "| baseline engine CPU, loaded (s) |", "|---|---|---|---|---|"]
    out += [f"| {g} | {e:.2f} | {e2:.2f} | {p} | {'-' if b is None else f'{b:.2f}'} |"
            for g, e, e2, p, b in rows]
    out.append("")
    out.append(f"MOS / resistor engine CPU: {rows[1][1] / rows[0][1]:.1f}, with the libraries "
               f"loaded on first use {rows[1][2] / rows[0][2]:.1f}"
               + ("" if baseline is None else
                  f" (baseline {rows[1][4] / rows[0][4]:.1f})") + f"; TSTOP {tstop}")
    return "\n".join(out)


def warm(work, baseline=None):
    """Run a MOS netlist once through cnnpath (and the baseline) with every kernel on
    (``CNNPATH_JIT=1``): a fresh checkout compiles numba's kernels into its cache at their
    first use, which no timed run should pay (later processes load them from the cache)."""
    net, raw = work / "warm.cir", work / "warm.raw"
    write_case("inv_40", net)
    for prefix in ([], ["env", f"PYTHONPATH={baseline}"]) if baseline else ([],):
        timed(prefix + ["env", "CNNPATH_JIT=1"] + cnnpath_command()
              + ["simulate", str(net), "-o", str(raw), "-q"], work)


def checkout(commit, folder):
    """The files of ``commit`` of this repository in ``folder`` (created): a source tree
    that ``PYTHONPATH`` makes the imported cnnpath."""
    folder.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", commit], check=True,
                             capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    return folder


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(CASES), help="comma-separated: " + ", ".join(CASES))
    ap.add_argument("--runs", type=int, default=3, help="runs of each program per case (medians)")
    ap.add_argument("--keep", type=Path, help="write netlists and rawfiles here (kept)")
    ap.add_argument("--markdown", type=Path, help="also write the tables to this file")
    ap.add_argument("--check", action="store_true", help="compare crossings with ngspice's")
    ap.add_argument("--no-arrays", action="store_true", help="skip the room's MOS/resistor table")
    ap.add_argument("--only-arrays", action="store_true", help="only the room's table")
    ap.add_argument("--array-tstop", default="300n", help="TSTOP of the room runs")
    ap.add_argument("--baseline", metavar="DIR|COMMIT",
                    help="also run the cnnpath of this source checkout (PYTHONPATH=DIR) or "
                         "commit of this repository, interleaved; compare engine CPU and "
                         "rawfiles")
    ap.add_argument("--json", type=Path, help="also keep the rows of the first table here")
    ap.add_argument("--table-from", type=Path, nargs="+", metavar="JSON",
                    help="print the first table of rows kept by --json (one or more files)")
    args = ap.parse_args()
    names = selected(ap, args.cases, CASES)
    if args.table_from:
        print(table([r for f in args.table_from for r in json.loads(f.read_text())]))
        return
    with tempfile.TemporaryDirectory() as tmp:
        work = args.keep or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        if args.baseline is not None and not Path(args.baseline).is_dir():
            args.baseline = checkout(args.baseline, Path(tmp) / "baseline")
        warm(work, args.baseline)
        parts = []
        if not args.only_arrays:
            rows = []
            for name in names:
                rows.append(measure(name, work, args.runs, args.check, args.baseline))
                print(f"{name}: {rows[-1].get('engine', 'failed')}", file=sys.stderr)
                if args.json:
                    args.json.write_text(json.dumps(rows, indent=1) + "\n")
            parts.append(table(rows))
        if not args.no_arrays:
            parts.append(arrays(work, args.runs, args.array_tstop, args.baseline))
    text = "\n\n".join(parts)
    print(text)
    if args.markdown:
        args.markdown.write_text(text + "\n")


if __name__ == "__main__":
    main()
