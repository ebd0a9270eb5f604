"""``cnnpath demo``: the main job on the built-in room example, no arguments needed.

Solves the shipped 80x80 room (``flows/data/room.png``, a copy of ``examples/room.png``) from
start ``DEMO_START`` to target ``DEMO_TARGET`` in one-wave mode (the hardware-mode loop gives
the same path but simulates one wave per step, far too slow for a demo), then writes
``demo-path.png`` and ``demo.json`` in the current folder.
"""

import json
import time
from importlib import resources

import click

from cnnpath.netlist.fileio import write_bytes_atomic, write_text_atomic
from cnnpath.netlist.maps import load_map

from .cliutil import plural, run_guarded
from .pathplot import path_png
from .solve import solve

DEMO_START = (45, 37)  # examples/README.md: 72 BFS steps, around furniture and a wall
DEMO_TARGET = (5, 5)
DEMO_MODE = "one-wave"


def room_map():
    """The shipped room map."""
    with resources.as_file(resources.files("cnnpath.flows") / "data" / "room.png") as path:
        return load_map(path)


@click.command("demo")
@run_guarded
def demo_cmd():
    """Solve the built-in room example; write demo-path.png and demo.json here."""
    t0 = time.perf_counter()
    room = room_map()
    click.echo(f"room example {room.shape[0]}x{room.shape[1]}: start {DEMO_START[0]},"
               f"{DEMO_START[1]} -> target {DEMO_TARGET[0]},{DEMO_TARGET[1]}, {DEMO_MODE} mode "
               "(same path as hardware mode, one simulated wave)")
    res = solve([room], DEMO_START, [DEMO_TARGET], mode=DEMO_MODE)
    wall = time.perf_counter() - t0
    hw = res.hardware_time
    write_bytes_atomic("demo-path.png", path_png(room, res.path, DEMO_TARGET,
                                                 f"{res.steps} steps ({DEMO_MODE} mode)"))
    doc = res.to_json()
    doc["wall_time"] = wall
    write_text_atomic("demo.json", json.dumps(doc, indent=2) + "\n")
    click.echo(f"path length {plural(res.steps, 'step')} "
               f"({'reached' if res.reached else 'NOT reached'}); "
               f"BFS optimum {plural(res.bfs_optimum, 'step')}")
    click.echo(f"simulated chip time {hw['total'] * 1e6:.2f} us (wave travel "
               f"{hw['wave'] * 1e6:.2f} us); eq. (5) at t_p = {res.tp * 1e9:.2f} ns: "
               f"{res.estimate_eq5 * 1e6:.2f} us")
    click.echo(f"wall time {wall:.1f} s; wrote demo-path.png and demo.json")
