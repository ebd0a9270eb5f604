"""Summaries of bench results: per map and bucket, per map size, and the pictures.

``summarise(rows)`` gives one dict per (map, bucket) of the instances that ran: ``map``,
``bucket``, ``instances``, ``reached``, ``success``, ``optimal`` (share of the instances on an
optimal path), ``mean_excess`` and ``worst_excess`` (over reached instances, length / optimal
- 1), ``chip_time_median`` and ``planner_time_median`` (s) and ``errors``. Instances that did
not run (``too-large``) are left out and counted by ``too_large_line``. ``by_size`` gives the
chip's and the planner's median time per map size and ``crossing`` the size where power laws
fitted to them meet.
"""

import csv
import io
import json
import math

import numpy as np

from .outcomes import OUTCOMES

FIELDS = ("map", "bucket", "instances", "reached", "success", "optimal", "mean_excess",
          "worst_excess", "chip_time_median", "planner_time_median", "errors")


def ran(rows):
    """The rows of instances that ran (every outcome but too-large)."""
    return [r for r in rows if r["outcome"] != "too-large"]


def _median(values):
    vals = [v for v in values if v is not None]
    return float(np.median(vals)) if vals else math.nan


def summarise(rows):
    """One summary dict per (map, bucket), in map and bucket order."""
    groups = {}
    for r in ran(rows):
        groups.setdefault((r["map"], r["bucket"]), []).append(r)
    out = []
    for (name, bucket), rs in sorted(groups.items()):
        ok = [r for r in rs if r["reached"]]
        exc = [r["excess"] for r in ok if r["excess"] is not None]
        out.append(dict(map=name, bucket=bucket, instances=len(rs), reached=len(ok),
                        success=len(ok) / len(rs),
                        optimal=sum(r["outcome"] == "optimal" for r in rs) / len(rs),
                        mean_excess=float(np.mean(exc)) if exc else math.nan,
                        worst_excess=max(exc) if exc else math.nan,
                        chip_time_median=_median(r["chip_time"] for r in ok),
                        planner_time_median=_median(r["planner_time"] for r in rs),
                        errors=sum(r["outcome"] == "error" for r in rs)))
    return out


def table(summary):
    """A markdown table of the summary."""
    head = ("map", "bucket", "instances", "success", "optimal", "mean / worst excess",
            "chip time median (us)", "planner time median (us)", "planner / chip", "errors")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in summary:
        ratio = s["planner_time_median"] / s["chip_time_median"]
        lines.append(f"| {s['map']} | {s['bucket']} | {s['instances']} | {s['success']:.3f} | "
                     f"{s['optimal']:.3f} | {_pct(s['mean_excess'])} / "
                     f"{_pct(s['worst_excess'])} | {s['chip_time_median'] * 1e6:.2f} | "
                     f"{s['planner_time_median'] * 1e6:.1f} | {_num(ratio)} | "
                     f"{s['errors']} |")
    return "\n".join(lines) + "\n"


def _pct(x):
    return "-" if math.isnan(x) else f"{x * 100:.2f} %"


def _num(x):
    return "-" if math.isnan(x) else f"{x:.3g}"


def outcome_line(rows):
    """``outcomes: optimal 12, longer 3, ...`` over every row, in ``OUTCOMES`` order."""
    counts = {k: sum(r["outcome"] == k for r in rows) for k in OUTCOMES}
    return "outcomes: " + ", ".join(f"{k} {n}" for k, n in counts.items() if n) + "\n"


def too_large_line(rows):
    """One line on the instances not run because their map was too large ("" when none)."""
    big = [r for r in rows if r["outcome"] == "too-large"]
    if not big:
        return ""
    maps = sorted({(r["map"], r["width"], r["height"]) for r in big})
    shown = ", ".join(f"{m} ({w}x{h})" for m, w, h in maps[:5])
    more = f" and {len(maps) - 5} more" if len(maps) > 5 else ""
    return (f"too-large: {len(big)} instance{'s' if len(big) != 1 else ''} on "
            f"{len(maps)} map{'s' if len(maps) != 1 else ''} larger than --max-side not run: "
            f"{shown}{more}\n")


def by_size(rows):
    """Per map size (the larger side N): instances, reached, the chip's median time (reached
    instances) and the planner's, in N order."""
    groups = {}
    for r in ran(rows):
        groups.setdefault(max(r["height"], r["width"]), []).append(r)
    return [dict(side=n, instances=len(rs), reached=sum(1 for r in rs if r["reached"]),
                 chip_time_median=_median(r["chip_time"] for r in rs if r["reached"]),
                 planner_time_median=_median(r["planner_time"] for r in rs))
            for n, rs in sorted(groups.items())]


def power_law(xs, ys):
    """(a, b) of y = a x^b fitted in log-log by least squares; None with fewer than two
    distinct sizes."""
    pts = [(x, y) for x, y in zip(xs, ys) if x > 0 and y > 0 and not math.isnan(y)]
    if len({x for x, _ in pts}) < 2:
        return None
    b, loga = np.polyfit(np.log([x for x, _ in pts]), np.log([y for _, y in pts]), 1)
    return float(math.exp(loga)), float(b)


def crossing(sizes):
    """The side N where the fitted chip and planner laws meet, with both fits: (N or None,
    chip fit, planner fit); N None when a fit is missing or the laws are parallel."""
    xs = [s["side"] for s in sizes]
    chip = power_law(xs, [s["chip_time_median"] for s in sizes])
    soft = power_law(xs, [s["planner_time_median"] for s in sizes])
    if chip is None or soft is None or abs(chip[1] - soft[1]) < 1e-9:
        return None, chip, soft
    return (chip[0] / soft[0]) ** (1.0 / (soft[1] - chip[1])), chip, soft


def size_table(sizes):
    """A markdown table of ``by_size`` and the crossing line below it."""
    lines = ["| map side N | instances | reached | chip time median (us) | "
             "planner time median (us) | planner / chip |", "|---|---|---|---|---|---|"]
    for s in sizes:
        ratio = s["planner_time_median"] / s["chip_time_median"]
        lines.append(f"| {s['side']} | {s['instances']} | {s['reached']} | "
                     f"{s['chip_time_median'] * 1e6:.2f} | {s['planner_time_median'] * 1e6:.1f} "
                     f"| {_num(ratio)} |")
    lines.append("")
    lines.append(crossing_line(sizes))
    return "\n".join(lines) + "\n"


# a crossing further than this factor beyond the measured sides is not a prediction
EXTRAPOLATION = 10.0


def crossing_line(sizes, what="planner"):
    """One line on the fitted laws of ``sizes`` and where they meet."""
    n, chip, soft = crossing(sizes)
    if not (chip and soft):
        return "one map size only: no crossing fitted"
    sides = [s["side"] for s in sizes]
    lo, hi = min(sides), max(sides)
    head = (f"chip time ~ N^{chip[1]:.2f}, {what} time ~ N^{soft[1]:.2f} over N = "
            f"{', '.join(str(x) for x in sides)}; ")
    if n is None:
        return head + "the fitted laws are parallel"
    if lo / EXTRAPOLATION <= n <= hi * EXTRAPOLATION:
        where = "inside" if lo <= n <= hi else "outside"
        return head + f"the fitted laws meet at N = {n:.3g} ({where} the measured range)"
    return head + (f"the fitted laws meet only at N = {n:.2g}, beyond {EXTRAPOLATION:g} times "
                   "the measured range: no crossing is predicted")


def _clean(v):
    return None if isinstance(v, float) and math.isnan(v) else v


def to_csv(summary):
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=FIELDS, lineterminator="\n")
    w.writeheader()
    for s in summary:
        w.writerow({k: "" if _clean(v) is None else v for k, v in s.items()})
    return buf.getvalue()


def to_json(summary, rows, planner):
    """The report as JSON: the planner's name, the outcome counts, the summary and the sizes."""
    doc = {"planner": planner,
           "outcomes": {k: sum(r["outcome"] == k for r in rows) for k in OUTCOMES},
           "groups": [{k: _clean(v) for k, v in s.items()} for s in summary],
           "sizes": [{k: _clean(v) for k, v in s.items()} for s in by_size(rows)]}
    return json.dumps(doc, indent=2) + "\n"


def worst(rows):
    """The worst instance that ran: not reached before reached, then the largest excess, then
    the longest optimum; None when none ran."""
    rs = [r for r in ran(rows) if r["path"]]
    if not rs:
        return None
    return max(rs, key=lambda r: (not r["reached"], r["excess"] or 0.0, r["optimal"] or 0.0))


def path_figure(row, mapdata, optimal_path):
    """The chip's path of ``row`` beside an optimal path of the same instance (a matplotlib
    Figure)."""
    from matplotlib.figure import Figure

    from .pathplot import draw_path

    h, w = mapdata.shape
    fig = Figure(figsize=(10.0, 5.0 * h / w + 0.6), dpi=110)
    target = (row["target_row"], row["target_col"])
    chip = json.loads(row["path"])
    what = (f"chip: length {row['length']:.2f}, excess {row['excess'] * 100:.1f} %"
            if row["reached"] else f"chip: {row['outcome']} after {row['steps']} steps")
    draw_path(fig.add_subplot(1, 2, 1), mapdata, chip, target,
              f"{row['map']} #{row['index']}\n{what}")
    opt = "no path" if optimal_path is None else f"length {row['optimal']:.2f}"
    draw_path(fig.add_subplot(1, 2, 2), mapdata, optimal_path or chip[:1], target,
              f"optimal (A*): {opt}")
    fig.tight_layout()
    return fig


def timing_figure(rows):
    """Per instance that reached, the chip's time and the planner's against the optimal
    length, log-log (a matplotlib Figure)."""
    from matplotlib.figure import Figure

    ok = [r for r in ran(rows) if r["reached"] and r["optimal"]]
    fig = Figure(figsize=(6.0, 4.2), dpi=110)
    ax = fig.add_subplot()
    for side in sorted({max(r["height"], r["width"]) for r in ok}):
        rs = [r for r in ok if max(r["height"], r["width"]) == side]
        x = [r["optimal"] for r in rs]
        line = ax.plot(x, [r["chip_time"] * 1e6 for r in rs], "o", ms=4,
                       label=f"chip, N = {side}")[0]
        ax.plot(x, [r["planner_time"] * 1e6 for r in rs], "x", ms=5, color=line.get_color(),
                label=f"A*, N = {side}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("optimal length (cells)")
    ax.set_ylabel("time per instance (us)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig
