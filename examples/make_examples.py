"""Draw the example maps (room.png, maze.png, 80x80) and write examples/README.md.

Deterministic: fixed seeds, no dependence on the machine. Run ``python3 examples/make_examples.py``
from the repository root; it rewrites both PNGs and the README (targets, start points and BFS
distances are computed here, never typed by hand).
"""

import sys
from pathlib import Path

import numpy as np
from PIL import Image

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from cnnpath.netlist.couplings import bfs_distances, free_regions  # noqa: E402

SIZE = 80
ROOM_SEED = 7
MAZE_SEED = 1
ROOM_TARGET = (5, 5)
MAZE_TARGET = (3, 3)


def room(seed=ROOM_SEED):
    """A walled room split by partial walls with doorways, plus scattered furniture."""
    free = np.zeros((SIZE, SIZE), dtype=bool)
    free[2:-2, 2:-2] = True
    walls = [(slice(2, 50), slice(38, 40)),     # vertical partial wall, door below
             (slice(58, 78), slice(38, 40)),
             (slice(28, 30), slice(40, 64)),    # horizontal wall of the upper-right room
             (slice(54, 56), slice(2, 28)),     # lower-left wall, door on its right
             (slice(54, 56), slice(54, 78))]    # lower-right wall, door on its left
    for rows, cols in walls:
        free[rows, cols] = False
    rng = np.random.default_rng(seed)
    placed, tries = 0, 0
    while placed < 16 and tries < 2000:
        tries += 1
        h, w = rng.integers(3, 10, size=2)
        r, c = rng.integers(2, SIZE - 2 - h), rng.integers(2, SIZE - 2 - w)
        margin = 3
        box = free[max(r - margin, 0):r + h + margin, max(c - margin, 0):c + w + margin]
        if box.shape == (h + 2 * margin, w + 2 * margin) and box.all():
            free[r:r + h, c:c + w] = False
            placed += 1
    return free


def maze(seed=MAZE_SEED, loops=0.05):
    """A 13x13 maze with 4-pixel corridors and 2-pixel walls; ``loops`` of the walls opened."""
    n, pitch, corridor = 13, 6, 4
    free = np.zeros((SIZE, SIZE), dtype=bool)

    def cell(i, j):
        r, c = 2 + pitch * i, 2 + pitch * j
        return slice(r, r + corridor), slice(c, c + corridor)

    def open_between(a, b):
        (i, j), (k, m) = a, b
        r0, c0 = 2 + pitch * min(i, k), 2 + pitch * min(j, m)
        if i == k:
            free[r0:r0 + corridor, c0 + corridor:c0 + pitch] = True
        else:
            free[r0 + corridor:r0 + pitch, c0:c0 + corridor] = True

    for i in range(n):
        for j in range(n):
            free[cell(i, j)] = True
    rng = np.random.default_rng(seed)
    seen = np.zeros((n, n), dtype=bool)
    stack = [(0, 0)]
    seen[0, 0] = True
    closed = []  # walls the spanning tree kept
    while stack:
        i, j = stack[-1]
        nxt = [(i + di, j + dj) for di, dj in ((0, 1), (1, 0), (0, -1), (-1, 0))
               if 0 <= i + di < n and 0 <= j + dj < n and not seen[i + di, j + dj]]
        if not nxt:
            stack.pop()
            continue
        k = nxt[rng.integers(len(nxt))]
        seen[k] = True
        open_between((i, j), k)
        stack.append(k)
    for i in range(n):
        for j in range(n):
            for k in ((i, j + 1), (i + 1, j)):
                if k[0] < n and k[1] < n:
                    closed.append(((i, j), k))
    for a, b in closed:
        if rng.random() < loops:
            open_between(a, b)
    return free


def pick_starts(free, target, count=5):
    """Start points spread over the map: the farthest cell, then cells near fixed fractions
    of the eccentricity, each as far (Euclidean) from earlier picks as possible."""
    d = bfs_distances(free, target)
    ecc = int(d.max())
    rr, cc = np.indices(d.shape)
    picks = [tuple(int(x) for x in np.argwhere(d == ecc)[0])]
    for f in (0.2, 0.4, 0.6, 0.8)[:count - 1]:
        ok = np.abs(d - round(f * ecc)) <= 2
        spread = np.full(d.shape, np.inf)
        for p in picks + [target]:
            spread = np.minimum(spread, np.hypot(rr - p[0], cc - p[1]))
        spread[~ok] = -1
        picks.append(tuple(int(x) for x in np.unravel_index(np.argmax(spread), d.shape)))
    picks.sort(key=lambda p: d[p])
    return [(p, int(d[p])) for p in picks], ecc


def save_png(free, path):
    Image.fromarray(np.where(free, 255, 0).astype(np.uint8), "L").save(path, optimize=True)


def describe(name, free, target):
    count, _ = free_regions(free)
    starts, ecc = pick_starts(free, target)
    lines = [f"## {name}.png", "",
             f"{free.shape[0]}x{free.shape[1]} pixels, {int(free.sum())} free cells in "
             f"{'one' if count == 1 else count} 4-connected region{'s' if count != 1 else ''}.",
             f"Target `{target[0]},{target[1]}`; BFS eccentricity from the target "
             f"(the longest shortest path): {ecc} steps.", "",
             "| start (R,C) | BFS distance to the target (steps) |",
             "|---|---|"]
    lines += [f"| `{p[0]},{p[1]}` | {dist} |" for p, dist in starts]
    return lines + [""]


README_HEAD = """\
# Example maps

`room.png` and `maze.png` are 80x80 obstacle maps in the spirit of the paper's Fig. 2 (white =
free, black = obstacle): a room with relatively scarce obstacles (outer wall, partial walls with
doorways, furniture) and a maze of 4-cell-wide corridors with 2-cell walls and a few loops.
Both are drawn by `make_examples.py` (fixed seeds); everything below was written by that
script, distances by breadth-first search over 4-neighbouring free cells.

    cnnpath compile examples/room.png --target {rt} -o room.cir
    cnnpath compile examples/maze.png --target {mt} -o maze.cir

"""


def main():
    rm, mz = room(), maze()
    save_png(rm, HERE / "room.png")
    save_png(mz, HERE / "maze.png")
    rt, mt = ROOM_TARGET, MAZE_TARGET
    text = README_HEAD.format(rt=f"{rt[0]},{rt[1]}", mt=f"{mt[0]},{mt[1]}")
    text += "\n".join(describe("room", rm, rt) + describe("maze", mz, mt))
    (HERE / "README.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
