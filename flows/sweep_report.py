"""Summaries of sweep results per grid point: success with a Wilson interval, optimality, excess.

``summarise(rows)`` gives one dict per grid point (the ``GRID_KEYS`` values and the ``mode``,
then ``cases``,
``reached``, ``success``, ``success_lo``, ``success_hi`` (95 % Wilson interval),
``optimal`` (share of all cases whose outcome is ``optimal``: reached on a BFS-optimal path,
led by the target's wave),
``mean_excess`` and ``worst_excess`` (over reached cases), ``chip_time_median`` (s, reached
cases) and ``errors`` (cases that failed with an error, not one of the controller's
reasons for stopping short: ``outcomes.REASONS``).
``outcome_table(rows)`` counts each grid point's outcomes (flows/outcomes.py).
"""

import csv
import io
import json
import math

import numpy as np

from .outcomes import OUTCOMES, REASONS
from .sweep_spec import GRID_KEYS

POINT = (*GRID_KEYS, "mode")  # what a grid point is: its parameters and its solve mode

SIGMAS = ("sigma_j", "sigma_v", "sigma_g", "sigma_ib")
Z95 = 1.959963984540054
FIELDS = (*POINT, "cases", "reached", "success", "success_lo", "success_hi", "optimal",
          "mean_excess", "worst_excess", "chip_time_median", "errors")


def wilson(k, n, z=Z95):
    """(low, high) of the Wilson score interval for k successes in n trials."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    # the ends exactly when every or no trial succeeded (rounding would leave 1 - 1e-16)
    return (0.0 if k == 0 else max(0.0, mid - half), 1.0 if k == n else min(1.0, mid + half))


def summarise(rows):
    """One summary dict per grid point, in grid order."""
    groups = group(rows)
    out = []
    for point in groups:
        rs = groups[point]
        ok = [r for r in rs if r["reached"]]
        n, k = len(rs), len(ok)
        lo, hi = wilson(k, n)
        exc = [r["excess"] for r in ok if r["excess"] is not None]
        out.append(dict(zip(POINT, point), cases=n, reached=k, success=k / n,
                        success_lo=lo, success_hi=hi,
                        optimal=sum(1 for r in ok if is_optimal(r)) / n,
                        mean_excess=float(np.mean(exc)) if exc else math.nan,
                        worst_excess=max(exc) if exc else None,
                        chip_time_median=float(np.median([r["chip_time"] for r in ok]))
                        if ok else math.nan,
                        errors=sum(1 for r in rs if r["error"] and not r["reached"]
                                   and r["error"] not in REASONS)))
    return out


def is_optimal(row):
    """A reached case on a BFS-optimal path led by the target's wave: outcome ``optimal``
    (a file without outcomes: excess 0)."""
    if row["outcome"] is not None:
        return row["outcome"] == "optimal"
    return row["excess"] == 0


def group(rows):
    """Rows by grid point (``POINT`` values), in grid order."""
    groups = {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in POINT), []).append(r)
    return {k: groups[k] for k in sorted(groups, key=lambda p: (*p[:-1], str(p[-1])))}


POINT_HEAD = ("I_B (uA)", "sigma_j", "sigma_v (mV)", "sigma_g", "sigma_ib", "scan (ns)", "mode")


def point_cells(s):
    """The ``POINT_HEAD`` cells of a grid point (a dict with the ``POINT`` keys)."""
    return (f"{s['ib'] * 1e6:g} | {s['sigma_j']:g} | {s['sigma_v'] * 1e3:g} | {s['sigma_g']:g} | "
            f"{s['sigma_ib']:g} | {s['scan_period'] * 1e9:g} | {s['mode']}")


def table(summary):
    """A markdown table of the summary."""
    head = (*POINT_HEAD, "cases", "success (95 % CI)", "optimal", "mean / worst excess",
            "chip time median (us)")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in summary:
        worst = "-" if s["worst_excess"] is None else s["worst_excess"]
        lines.append(
            f"| {point_cells(s)} | {s['cases']} | "
            f"{s['success']:.3f} ({s['success_lo']:.3f}-{s['success_hi']:.3f}) | "
            f"{s['optimal']:.3f} | {s['mean_excess']:.2f} / {worst} | "
            f"{s['chip_time_median'] * 1e6:.2f} |")
    return "\n".join(lines) + "\n"


UNRECORDED = "not recorded"  # rows of a file written before outcomes were


def outcome_table(rows):
    """A markdown table of the outcome counts per grid point: one column per outcome that
    occurs (in ``OUTCOMES`` order), and ``UNRECORDED`` for rows without one."""
    groups = group(rows)
    seen = {r["outcome"] for r in rows}
    cols = [k for k in OUTCOMES if k in seen] + [k for k in sorted(seen - set(OUTCOMES) - {None})]
    if None in seen:
        cols.append(UNRECORDED)
    lines = ["| " + " | ".join((*POINT_HEAD, "cases", *cols)) + " |",
             "|" + "---|" * (len(POINT_HEAD) + 1 + len(cols))]
    for point, rs in groups.items():
        counts = [sum(1 for r in rs if (r["outcome"] or UNRECORDED) == c) for c in cols]
        lines.append(f"| {point_cells(dict(zip(POINT, point)))} | {len(rs)} | "
                     + " | ".join(map(str, counts)) + " |")
    return "\n".join(lines) + "\n"


def coverage_table(rows):
    """A markdown table of what the results hold: per map, its start/target pairs and cases."""
    maps = {}
    for r in rows:
        pairs, n = maps.setdefault(r["map"], (set(), [0]))
        pairs.add((r["start_row"], r["start_col"], r["target_row"], r["target_col"]))
        n[0] += 1
    lines = ["| map | start/target pairs | cases |", "|---|---|---|"]
    for name, (pairs, n) in maps.items():
        lines.append(f"| {name} | {len(pairs)} | {n[0]} |")
    return "\n".join(lines) + "\n"


def runs_table(runs):
    """A markdown table of the ``sweep run`` records: wall time, workers, cases and the
    overhead (the share of wall x workers not spent inside cases)."""
    lines = ["| run started (UTC) | version | workers | cases | wall s | cases / s | overhead |",
             "|---|---|---|---|---|---|---|"]
    for r in runs:
        cap = r["wall_time"] * max(r["workers"], 1)
        note = " (interrupted)" if r["interrupted"] else ""
        lines.append(f"| {r['started']}{note} | {r['version']} | {r['workers']} | {r['cases']} | "
                     f"{r['wall_time']:.1f} | {r['cases'] / r['wall_time']:.3f} | "
                     f"{1 - r['busy_time'] / cap:.1%} |")
    return "\n".join(lines) + "\n"


OVERHEAD_NAMES = (("process start", None), ("import", "import_time"),
                  ("compile", "compile_time"), ("system build", "build_time"),
                  ("JIT (numba load)", "jit_time"))


def overhead_table(rows, runs):
    """A markdown table of what cases pay besides their simulation: per item its total,
    its mean per case and its share of the cases' wall time. Process start is each run's
    wait for its scheduler and workers (``runs.startup_time``), shared over its cases; the
    others are measured inside each case (rows of older files lack them: not counted)."""
    wall = sum(r["wall_time"] or 0.0 for r in rows)
    lines = ["| overhead | cases measured | total s | mean per case s | share of case time |",
             "|---|---|---|---|---|"]
    for name, col in OVERHEAD_NAMES:
        if col is None:
            timed = [r for r in runs if r.get("startup_time") is not None]
            vals, n = [r["startup_time"] for r in timed], sum(r["cases"] for r in timed)
        else:
            vals = [r[col] for r in rows if r.get(col) is not None]
            n = len(vals)
        total = float(sum(vals))
        mean = f"{total / n:.4f}" if n else "-"
        share = f"{total / wall:.1%}" if n and wall > 0 else "-"
        lines.append(f"| {name} | {n} | {total:.2f} | {mean} | {share} |")
    return "\n".join(lines) + "\n"


def to_csv(summary):
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=FIELDS, lineterminator="\n")
    w.writeheader()
    for s in summary:
        w.writerow({k: ("" if v is None or (isinstance(v, float) and math.isnan(v)) else v)
                    for k, v in s.items()})
    return buf.getvalue()


def to_json(summary):
    clean = [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in s.items()}
             for s in summary]
    return json.dumps(clean, indent=2) + "\n"


def figure(summary):
    """Success (with its interval) and optimality against each sigma that varies, one line
    per I_B; the other sigmas held at their smallest values; the points of the mode most
    points have (a study's ``[[points]]`` in another mode are in the tables only). A
    matplotlib Figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    modes = [s["mode"] for s in summary]
    summary = [s for s in summary if s["mode"] == max(set(modes), key=modes.count)]
    varying = [k for k in SIGMAS if len({s[k] for s in summary}) > 1] or ["sigma_j"]
    fig, axes = plt.subplots(1, len(varying), figsize=(4.2 * len(varying), 3.6), squeeze=False)
    least = {k: min(s[k] for s in summary) for k in SIGMAS}
    for ax, key in zip(axes[0], varying):
        for ib in sorted({s["ib"] for s in summary}):
            pts = sorted((s for s in summary if s["ib"] == ib and all(
                s[o] == least[o] for o in SIGMAS if o != key)), key=lambda s: s[key])
            x = [s[key] * (1e3 if key == "sigma_v" else 100) for s in pts]
            y = [s["success"] for s in pts]
            err = [[max(0.0, s["success"] - s["success_lo"]) for s in pts],
                   [max(0.0, s["success_hi"] - s["success"]) for s in pts]]
            line = ax.errorbar(x, y, yerr=err, marker="o", capsize=3,
                               label=f"success, I_B {ib * 1e6:g} uA")[0]
            ax.plot(x, [s["optimal"] for s in pts], "--", marker="s", color=line.get_color(),
                    label=f"BFS-optimal, I_B {ib * 1e6:g} uA")
        ax.set_xlabel(f"{key} ({'mV' if key == 'sigma_v' else '%'})")
        ax.set_ylabel("share of cases")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    return fig
