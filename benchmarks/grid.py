"""Wall time of ``cnnpath simulate`` and ``ngspice -b`` on open N x N cell grids, side by side.

    python3 benchmarks/grid.py [--sizes 20,40,80] [--tstops 1u,3u] [--runs 3] [--no-ngspice]
                               [--ngspice-timeout 900] [--markdown FILE] [--workdir DIR]

Each netlist comes from the map compiler (all-free map, target at the centre, backward
Euler, TSTEP 1 ns, every cell starting at V_L). Both programs run as whole processes and
write a binary rawfile; cnnpath's time is the median of --runs runs, ngspice runs once.
CPU seconds (user + system of the child process) are given too: on a shared machine they
move far less than wall times. The last column is the worst |t_cnnpath - t_ngspice| of the 1.2 V crossings over all cells,
and in brackets that worst deviation as a fraction of the tolerance max(0.5 ns, 0.3 %).
"""

import argparse
import json
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from cnnpath.netlist.compile_map import write_map_netlist  # noqa: E402
from cnnpath.netlist.maps import from_free  # noqa: E402
from cnnpath.netlist.units import format_value, parse_value  # noqa: E402
from waveforms import Waves, crossing_times, crossing_tolerance  # noqa: E402


def write_grid(path, n, tstop):
    """The open n x n array netlist with the target at the centre."""
    m = from_free(np.ones((n, n), dtype=bool), source=f"open {n}x{n}")
    with open(path, "w") as out:
        write_map_netlist(m, (n // 2, n // 2), out, tstop=tstop)


def _children_cpu():
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def timed(cmd, cwd, timeout=None):
    """(wall seconds, CPU seconds) of one whole-process run."""
    c0, t0 = _children_cpu(), time.perf_counter()
    p = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    dt, cpu = time.perf_counter() - t0, _children_cpu() - c0
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stdout[-1500:]}"
                           f"{p.stderr[-1500:]}")
    return dt, cpu


def cell_crossings(raw, n):
    w = Waves.from_raw(raw)
    nodes = [f"n{r}_{c}" for r in range(n) for c in range(n)]
    return len(w.time), crossing_times(w.time, w.select(nodes))


def bench(n, tstop, runs, ngspice, timeout, work):
    net = work / f"grid{n}_{format_value(tstop)}.cir"
    write_grid(net, n, tstop)
    cnn_raw, ng_raw, stats = work / "cnn.raw", work / "ng.raw", work / "stats.json"
    cmd = ["cnnpath", "simulate"]
    runs = [timed(cmd + [str(net), "-o", str(cnn_raw), "-q", "--stats", str(stats)], work)
            for _ in range(runs)]
    row = {"n": n, "tstop": tstop, "cnn_s": statistics.median(r[0] for r in runs),
           "cnn_cpu": statistics.median(r[1] for r in runs), "cnn_runs": runs,
           "stats": json.loads(stats.read_text())}
    row["cnn_points"], cc = cell_crossings(cnn_raw, n)
    row["cells_crossed"] = int(np.isfinite(cc).sum())
    cnn_raw.unlink()
    if ngspice:
        try:
            row["ng_s"], row["ng_cpu"] = timed([ngspice, "-b", "-r", str(ng_raw), str(net)],
                                               work, timeout)
        except subprocess.TimeoutExpired:
            row["ng_s"] = None
            row["ng_note"] = f"> {timeout:g} s (timeout)"
        if row.get("ng_s") is not None:
            row["ng_points"], cn = cell_crossings(ng_raw, n)
            both = np.isfinite(cn) & np.isfinite(cc)
            dev = np.abs(cc - cn)[both]
            row["mismatch"] = int((np.isfinite(cn) != np.isfinite(cc)).sum())
            row["worst"] = float(dev.max()) if dev.size else 0.0
            row["worst_ratio"] = float((dev / crossing_tolerance(cn[both])).max()) if dev.size else 0.0
            ng_raw.unlink()
    net.unlink()
    return row


HEAD = ["N", "tstop", "points cnnpath", "points ngspice", "cnnpath s (median)", "ngspice s",
        "ratio", "CPU s cnnpath / ngspice", "worst crossing dev"]


def cells(row):
    ng = row.get("ng_s")
    worst = ("-" if "worst" not in row else
             f"{row['worst'] * 1e9:.3g} ns ({row['worst_ratio']:.2g} tol)"
             + (f", {row['mismatch']} unmatched" if row["mismatch"] else ""))
    return [str(row["n"]), f"{row['tstop'] * 1e6:g} us", str(row["cnn_points"]),
            str(row.get("ng_points", "-")), f"{row['cnn_s']:.2f}",
            f"{ng:.1f}" if ng else row.get("ng_note", "-"),
            f"{ng / row['cnn_s']:.3g}x" if ng else "-",
            f"{row['cnn_cpu']:.3g} / " + (f"{row['ng_cpu']:.3g}" if ng else "-"), worst]


def markdown(rows):
    lines = ["| " + " | ".join(HEAD) + " |", "|" + "---|" * len(HEAD)]
    lines += ["| " + " | ".join(cells(r)) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="20,40,80", help="grid sides, comma list")
    ap.add_argument("--tstops", default="1u,3u", help="TSTOP values, comma list")
    ap.add_argument("--runs", type=int, default=3, help="cnnpath runs per case (median)")
    ap.add_argument("--no-ngspice", action="store_true", help="time cnnpath only")
    ap.add_argument("--ngspice", default="ngspice", help="ngspice executable")
    ap.add_argument("--ngspice-timeout", type=float, default=900.0, help="seconds per ngspice run")
    ap.add_argument("--markdown", help="also write the table to this markdown file")
    ap.add_argument("--json", help="also write every measurement to this JSON file")
    ap.add_argument("--workdir", help="folder for netlists and rawfiles (default: a temp dir)")
    ap.add_argument("--table-from", metavar="JSON",
                    help="print the markdown table of a --json file of an earlier run, run nothing")
    args = ap.parse_args(argv)
    if args.table_from:
        print(markdown(json.loads(Path(args.table_from).read_text())), end="")
        return
    sizes = [int(s) for s in args.sizes.split(",")]
    tstops = [parse_value(s) for s in args.tstops.split(",")]
    ngspice = None if args.no_ngspice else args.ngspice
    rows = []
    if args.workdir:
        Path(args.workdir).mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=args.workdir) as tmp:
        print(" | ".join(HEAD), flush=True)
        for n in sizes:
            for tstop in tstops:
                rows.append(bench(n, tstop, args.runs, ngspice, args.ngspice_timeout, Path(tmp)))
                print(" | ".join(cells(rows[-1])), flush=True)
    stamp = (f"{time.strftime('%Y-%m-%d')}, {platform.node()}, {platform.processor() or platform.machine()}"
             f", Python {platform.python_version()}")
    print(stamp)
    if args.markdown:
        Path(args.markdown).write_text(markdown(rows) + f"\n{stamp}\n")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
