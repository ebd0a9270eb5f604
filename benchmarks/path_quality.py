"""Path quality: the chip's paths against the 4-neighbour BFS optimum (networkx).

Room and maze examples (the five documented start points each, one wave per map) and 20
seeded random maps, all in one-wave mode (the same paths as hardware mode, see
tests/flows/test_solve.py). Prints a table and writes docs/path-quality.md (``--out``; the page's
sections after the ``KEEP`` line are kept) and the raw rows as JSON (``--json``).

    python3 benchmarks/path_quality.py [--random 20] [--size 24] [--seed 1]
"""

import argparse
import json
import time
from pathlib import Path

import networkx as nx
import numpy as np

from cnnpath.flows.solve import solve_one_wave
from cnnpath.netlist.couplings import bfs_distances, free_regions
from cnnpath.netlist.maps import from_free, load_map

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = {  # examples/README.md
    "room": ("examples/room.png", (5, 5), [(41, 4), (45, 37), (77, 16), (76, 77), (2, 40)]),
    "maze": ("examples/maze.png", (3, 3), [(11, 25), (35, 46), (55, 8), (77, 77), (8, 62)]),
}
KEEP = "<!-- the sections below are not written by benchmarks/path_quality.py -->"
MIN_DISTANCE = 10  # random maps: start and target at least this many BFS steps apart


def nx_optimum(free, start, target):
    """Shortest 4-neighbour path length with networkx (independent of the project's BFS)."""
    g = nx.grid_2d_graph(*free.shape)
    g.remove_nodes_from([tuple(int(v) for v in p) for p in np.argwhere(~free)])
    try:
        return nx.shortest_path_length(g, tuple(start), tuple(target))
    except nx.NetworkXNoPath:
        return None


def valid(free, path, start, target):
    """True when the path runs start -> target in 4-adjacent steps over free cells."""
    if not path or tuple(path[0]) != tuple(start) or tuple(path[-1]) != tuple(target):
        return False
    steps = np.abs(np.diff(np.asarray(path), axis=0)).sum(axis=1)
    return bool(np.all(steps == 1) and all(free[tuple(p)] for p in path))


def random_map(rng, size):
    """Free space with 6..14 random rectangular obstacles; (map, start, target)."""
    free = np.ones((size, size), dtype=bool)
    for _ in range(rng.integers(6, 15)):
        h, w = rng.integers(1, size // 3, size=2)
        r, c = rng.integers(0, size - h), rng.integers(0, size - w)
        free[r:r + h, c:c + w] = False
    _, lab = free_regions(free)
    big = np.bincount(lab[lab >= 0]).argmax()
    cells = np.argwhere(lab == big)
    while True:
        target = tuple(int(v) for v in cells[rng.integers(len(cells))])
        d = bfs_distances(free, target)
        far = np.argwhere(d >= MIN_DISTANCE)
        if len(far):
            start = tuple(int(v) for v in far[rng.integers(len(far))])
            return from_free(free, "random"), start, target


def rows_for(name, mapdata, target, starts):
    t0 = time.perf_counter()
    results = solve_one_wave(mapdata, starts, target)
    wall = time.perf_counter() - t0
    out = []
    for s, res in zip(starts, results):
        opt = nx_optimum(mapdata.free, s, target)
        out.append({"map": name, "start": list(s), "target": list(target),
                    "reached": res.reached, "valid": valid(mapdata.free, res.path, s, target),
                    "steps": res.steps, "optimum": opt,
                    "excess": res.steps - opt if res.reached and opt is not None else None,
                    "wall_time": wall})
    return out


def report(rows, args):
    ok = [r for r in rows if r["reached"]]
    lines = ["# Path quality", "",
             "Written by `python3 benchmarks/path_quality.py"
             f" --random {args.random} --size {args.size} --seed {args.seed}`; do not edit "
             "the numbers by hand.", "",
             "Every path below comes from the simulated circuit in one-wave mode (the winner "
             "rule of hardware mode read from one wave; tests/flows/test_solve.py checks that both "
             "modes give the same path). The optimum is the 4-neighbour shortest path length "
             "from networkx. Excess = path steps - optimum.", "",
             "| map | start | target | reached | valid | steps | optimum | excess |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['map']} | {r['start'][0]},{r['start'][1]} | "
                     f"{r['target'][0]},{r['target'][1]} | {'yes' if r['reached'] else 'NO'} | "
                     f"{'yes' if r['valid'] else 'NO'} | {r['steps']} | {r['optimum']} | "
                     f"{r['excess']} |")
    groups = {"room": [r for r in ok if r["map"] == "room"],
              "maze": [r for r in ok if r["map"] == "maze"],
              "random": [r for r in ok if r["map"].startswith("random")]}
    lines += ["", "## Summary", "", "| set | solves | reached | valid | optimal | "
              "worst excess (steps) | worst excess (%) |", "|---|---|---|---|---|---|---|"]
    for name, g in groups.items():
        total = sum(1 for r in rows if r["map"].split("-")[0] == name)
        worst = max((r["excess"] for r in g), default=0)
        pct = max((100.0 * r["excess"] / r["optimum"] for r in g if r["optimum"]), default=0)
        lines.append(f"| {name} | {total} | {len(g)} | {sum(r['valid'] for r in g)} | "
                     f"{sum(r['excess'] == 0 for r in g)} | {worst} | {pct:.1f} |")
    longer = [r for r in ok if r["excess"]]
    lines += ["", f"Paths longer than the optimum: {len(longer)} of {len(ok)} reached."]
    if longer:
        lines.append("Where a path is longer, the wave front is near-Euclidean (it moves faster "
                     "along diagonals than a 4-neighbour metric), so around an obstacle corner "
                     "the first neighbour to switch can lie on a Euclidean-shorter but "
                     "4-neighbour-longer route: " + ", ".join(
                         f"{r['map']} {r['start'][0]},{r['start'][1]} (+{r['excess']})"
                         for r in longer) + ".")
    return "\n".join(lines) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--random", type=int, default=20, help="number of random maps")
    ap.add_argument("--size", type=int, default=24, help="random map side (cells)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default=str(ROOT / "docs" / "path-quality.md"))
    ap.add_argument("--json", default=None, help="also write the rows as JSON")
    ap.add_argument("--skip-examples", action="store_true")
    args = ap.parse_args()
    rows = []
    if not args.skip_examples:
        for name, (path, target, starts) in EXAMPLES.items():
            rows += rows_for(name, load_map(ROOT / path), target, starts)
            print(f"{name}: {rows[-1]['wall_time']:.1f} s", flush=True)
    rng = np.random.default_rng(args.seed)
    for k in range(args.random):
        m, s, t = random_map(rng, args.size)
        rows += rows_for(f"random-{k}", m, t, [s])
        print(f"random-{k}: {rows[-1]['steps']} steps, optimum {rows[-1]['optimum']}",
              flush=True)
    text = report(rows, args)
    out = Path(args.out)
    if out.is_file() and KEEP in out.read_text():  # the page's later sections are not ours
        text += "\n" + KEEP + out.read_text().split(KEEP, 1)[1]
    out.write_text(text)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    print(text)


if __name__ == "__main__":
    main()
