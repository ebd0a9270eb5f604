"""Obstacle-map loading: every format, its errors, the template-image couplings, the examples."""

import json
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image, features

from cnnpath.netlist.couplings import (K_OPEN, bfs_distances, free_regions, gate_names,
                                       gate_resistances, gate_values, program)
from cnnpath.netlist.errors import MapError
from cnnpath.flows.cli import main as cli
from cnnpath.netlist.couplings import raised_gates
from cnnpath.netlist.maps import (GreyMapWarning, from_ascii, from_intensity, from_movingai,
                                  load_map, resolve)

GREY = {"k": K_OPEN}  # keep grey levels as read (no binarising)
from scripts import load_script

ROOM = """\
.....
.#...
.#.@.
...T.
"""
ROOM_FREE = np.array([[1, 1, 1, 1, 1],
                      [1, 0, 1, 1, 1],
                      [1, 0, 1, 0, 1],
                      [1, 1, 1, 0, 1]], dtype=bool)


def test_ascii_map():
    m = from_ascii(ROOM)
    assert m.shape == (4, 5)
    np.testing.assert_array_equal(m.free, ROOM_FREE)
    np.testing.assert_array_equal(m.intensity, ROOM_FREE.astype(float))
    assert m.binary


def test_ascii_file_and_blank_edges(tmp_path):
    p = tmp_path / "room.txt"
    p.write_text("\n\n" + ROOM + "\n\n")
    m = load_map(p)
    np.testing.assert_array_equal(m.free, ROOM_FREE)
    assert m.source == str(p)


def test_ascii_unknown_character_names_line_and_column():
    with pytest.raises(MapError) as e:
        from_ascii("....\n..x.\n", source="m.txt")
    assert e.value.line == 2 and "'x'" in str(e.value) and "column 3" in str(e.value)
    assert str(e.value).startswith("m.txt:2: ")


def test_ascii_ragged_rows():
    with pytest.raises(MapError, match="row has 3 cells, expected 4") as e:
        from_ascii("....\n...\n")
    assert e.value.line == 2


MOVINGAI = """type octile
height 3
width 4
map
.G@.
OT.W
....
"""


def test_movingai_map(tmp_path):
    p = tmp_path / "arena.map"
    p.write_text(MOVINGAI)
    m = load_map(p)
    np.testing.assert_array_equal(m.free, [[1, 1, 0, 1], [0, 0, 1, 0], [1, 1, 1, 1]])


def test_movingai_swamp_is_free_water_and_trees_blocked():
    # the format's S (swamp) is passable terrain; W (water) and T (trees) are not
    m = from_movingai(MOVINGAI.replace("OT.W", "STSW"), "a.map")
    np.testing.assert_array_equal(m.free[1], [1, 0, 1, 0])


def test_map_extension_without_header_is_ascii(tmp_path):
    p = tmp_path / "plain.map"
    p.write_text(ROOM)
    np.testing.assert_array_equal(load_map(p).free, ROOM_FREE)


@pytest.mark.parametrize("text, message", [
    (MOVINGAI.replace("height 3", "height 4"), "header says 4x4, grid is 3x4"),
    (MOVINGAI.replace("width 4", "width four"), "not integers"),
    (MOVINGAI.replace("width 4\n", "depth 4\n"), "lacks 'width'"),
    (MOVINGAI.replace("map\n", "grid\n"), "header"),
    (MOVINGAI.replace("OT.W", "OTXW"), "unknown map character 'X'"),
])
def test_movingai_errors(text, message):
    with pytest.raises(MapError, match=message):
        from_movingai(text, "a.map")


def test_movingai_bad_character_line_number():
    with pytest.raises(MapError) as e:
        from_movingai(MOVINGAI.replace("OT.W", "OT.s"), "a.map")
    assert e.value.line == 6


def test_grey_png_and_luminance(tmp_path):
    grey = np.array([[255, 255, 0], [128, 127, 255]], dtype=np.uint8)
    Image.fromarray(grey, "L").save(tmp_path / "g.png")
    m = load_map(tmp_path / "g.png", **GREY)
    np.testing.assert_allclose(m.intensity, grey / 255.0)
    np.testing.assert_array_equal(m.free, [[1, 1, 0], [1, 0, 1]])
    assert not m.binary
    rgb = np.zeros((2, 2, 3), dtype=np.uint8)
    rgb[0, 0] = (255, 255, 255)
    rgb[0, 1] = (255, 0, 0)  # luminance 299/1000 of white: an obstacle
    rgb[1, :] = (0, 255, 0)  # 587/1000: free
    Image.fromarray(rgb, "RGB").save(tmp_path / "c.bmp")
    m = load_map(tmp_path / "c.bmp", **GREY)
    np.testing.assert_array_equal(m.free, [[1, 0], [1, 1]])
    np.testing.assert_allclose(m.intensity[0, 1], 76 / 255)


def test_pgm_and_16_bit(tmp_path):
    Image.fromarray(np.array([[0, 255], [255, 255]], np.uint8), "L").save(tmp_path / "a.pgm")
    np.testing.assert_array_equal(load_map(tmp_path / "a.pgm").free, [[0, 1], [1, 1]])
    a16 = np.array([[0, 65535], [30000, 40000]], np.uint16)
    Image.fromarray(a16).save(tmp_path / "b.png")
    np.testing.assert_allclose(load_map(tmp_path / "b.png", **GREY).intensity, a16 / 65535)


def test_npy_bool_and_numeric(tmp_path):
    np.save(tmp_path / "b.npy", ROOM_FREE)
    m = load_map(tmp_path / "b.npy")
    np.testing.assert_array_equal(m.free, ROOM_FREE)
    np.save(tmp_path / "u8.npy", np.array([[0, 255], [100, 200]], np.uint8))
    m = load_map(tmp_path / "u8.npy", **GREY)
    np.testing.assert_allclose(m.intensity, [[0, 1], [100 / 255, 200 / 255]])
    np.testing.assert_array_equal(m.free, [[0, 1], [0, 1]])
    np.save(tmp_path / "f.npy", np.array([[0.2, 0.5]]))
    np.testing.assert_array_equal(load_map(tmp_path / "f.npy").free, [[0, 1]])


@pytest.mark.parametrize("name, content, message", [
    ("x.png", b"\x89PNG\r\n\x1a\nthis is not a png", "not a readable image"),
    ("x.bmp", b"", "not a readable image"),
    ("x.npy", b"\x93NUMPY garbage", "cannot read .npy"),
    ("x.txt", b"\xff\xfe\x00\x01", "not UTF-8"),
    ("x.txt", b"\n\n  \n", "empty map"),
    ("x.jpg2", b"...", "unknown map format '.jpg2'"),
    ("noext", b"...", "unknown map format '\\(no extension\\)'"),
    ("x.txt", b"###\n#@#\n", "no free cell"),
])
def test_bad_files(tmp_path, name, content, message):
    p = tmp_path / name
    p.write_bytes(content)
    with pytest.raises(MapError, match=message) as e:
        load_map(p)
    assert e.value.file == str(p)
    assert "\n" not in str(e.value)


def test_truncated_png(tmp_path):
    Image.fromarray(np.full((40, 40), 255, np.uint8), "L").save(tmp_path / "ok.png")
    data = (tmp_path / "ok.png").read_bytes()
    (tmp_path / "cut.png").write_bytes(data[: len(data) // 2])
    with pytest.raises(MapError, match="cannot read image|not a readable image"):
        load_map(tmp_path / "cut.png")


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(MapError, match="no such file"):
        load_map(tmp_path / "none.png")
    (tmp_path / "d.png").mkdir()
    with pytest.raises(MapError, match="not a regular file"):
        load_map(tmp_path / "d.png")


@pytest.mark.parametrize("array, message", [
    (np.zeros((0, 3)), "empty map"),
    (np.ones(4), "must be 2-D"),
    (np.array([[1.0, np.nan]]), "non-finite"),
    (np.array([[1.0, -0.5]]), "negative"),
    (np.zeros((3, 3)), "no free cell"),
])
def test_bad_arrays(array, message):
    with pytest.raises(MapError, match=message):
        from_intensity(array)


def test_npy_object_array_rejected(tmp_path):
    np.save(tmp_path / "s.npy", np.array([["a", "b"]]))
    with pytest.raises(MapError, match="bool or numbers"):
        load_map(tmp_path / "s.npy")


def test_large_map_loads(tmp_path):
    free = np.ones((1000, 1000), dtype=bool)
    free[500, :999] = False
    Image.fromarray((free * 255).astype(np.uint8), "L").save(tmp_path / "big.png")
    m = load_map(tmp_path / "big.png")
    assert m.shape == (1000, 1000) and m.free.sum() == 10**6 - 999
    (tmp_path / "big.txt").write_text("\n".join("".join(".#"[not f] for f in row)
                                                for row in free))
    np.testing.assert_array_equal(load_map(tmp_path / "big.txt").free, free)


# ------------------------------------------------------------------ template image method

def test_gate_resistances_binary():
    m = from_ascii(".#\n..\n")
    rh, rv = gate_resistances(m.intensity, ron=40e3, k=1e12)
    np.testing.assert_array_equal(rh, [[40e3 + 1e12], [40e3]])
    np.testing.assert_array_equal(rv, [[40e3, 40e3 + 1e12]])
    names, values = program(m, ron=40e3, k=1e12)
    assert names == ["rh0_0", "rh1_0", "rv0_0", "rv0_1"]
    np.testing.assert_array_equal(values, [40e3 + 1e12, 40e3, 40e3, 40e3 + 1e12])


def test_obstacle_cells_stay_coupled_among_themselves():
    m = from_ascii("...\n.##\n.##\n")
    names, values = program(m)
    closed = {n for n, v in zip(names, values) if v == 40e3}
    # inside the obstacle block: rh1_1, rh2_1, rv1_1, rv1_2 are closed; its border is open
    assert {"rh1_1", "rh2_1", "rv1_1", "rv1_2"} <= closed
    assert not {"rh1_0", "rh2_0", "rv0_1", "rv0_2"} & closed
    assert len(names) == 12 and len(closed) == 8


def test_grey_levels_scale_with_difference():
    m = from_intensity(np.array([[1.0, 0.75, 0.25]]))
    rh, _ = gate_resistances(m.intensity, ron=1e3, k=1e6)
    np.testing.assert_allclose(rh, [[1e3 + 0.25e6, 1e3 + 0.5e6]])


def test_gate_names_order_matches_values():
    m = from_intensity(np.random.default_rng(1).random((3, 4)))
    names = gate_names(m.shape)
    values = gate_values(m.intensity, 1.0, 10.0)
    assert len(names) == len(values) == 3 * 3 + 2 * 4
    i = names.index("rv1_2")
    assert values[i] == 1.0 + 10.0 * abs(m.intensity[1, 2] - m.intensity[2, 2])
    i = names.index("rh2_0")
    assert values[i] == 1.0 + 10.0 * abs(m.intensity[2, 0] - m.intensity[2, 1])


def test_bfs_and_regions_on_literal_map():
    m = from_ascii(".#..\n.#.#\n...#\n##.#\n...#\n")
    d = bfs_distances(m.free, (0, 0))
    assert d[0, 0] == 0 and d[0, 3] == 7 and d[4, 0] == 8 and d[0, 1] == -1
    count, labels = free_regions(from_ascii("..#.\n###.\n.#..\n").free)
    assert count == 3
    assert labels[0, 0] == labels[0, 1] != labels[0, 3] == labels[2, 2] != labels[2, 0]
    assert labels[1, 0] == -1


def test_bfs_tables_kept_per_map_and_source_and_never_shared():
    """A kept distance table belongs to one map and source; a caller's copy may be changed."""
    a = from_ascii("....\n.##.\n....\n")
    b = from_ascii("....\n.#..\n.#..\n")  # same shape, other cells free
    first = bfs_distances(a.free, (0, 0))
    first[2, 3] = 99
    assert bfs_distances(a.free, (0, 0))[2, 3] == 5
    assert bfs_distances(b.free, (0, 0))[2, 3] == 5 and bfs_distances(b.free, (0, 0))[1, 1] == -1
    assert bfs_distances(b.free, (2, 0))[0, 0] == 2 and bfs_distances(a.free, (2, 0))[0, 3] == 5


# ------------------------------------------------------------------ the shipped examples

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _make_examples():
    return load_script("examples/make_examples.py")


@pytest.mark.parametrize("name, least", [("room", 120), ("maze", 200)])
def test_examples_are_what_the_readme_says(name, least):
    mk = _make_examples()
    m = load_map(EXAMPLES / f"{name}.png")
    assert m.shape == (80, 80) and m.binary
    np.testing.assert_array_equal(m.free, getattr(mk, name)())  # the script draws this file
    count, _ = free_regions(m.free)
    assert count == 1
    target = mk.ROOM_TARGET if name == "room" else mk.MAZE_TARGET
    d = bfs_distances(m.free, target)
    assert d.max() >= least
    readme = (EXAMPLES / "README.md").read_text()
    section = readme.split(f"## {name}.png")[1].split("## ")[0]
    assert f"Target `{target[0]},{target[1]}`" in section
    assert f"the longest shortest path): {d.max()} steps" in section
    rows = re.findall(r"\| `(\d+),(\d+)` \| (\d+) \|", section)
    assert len(rows) == 5
    for r, c, dist in rows:
        assert m.free[int(r), int(c)] and d[int(r), int(c)] == int(dist)


# ------------------------------------------------------------------ other image formats

BLOCKS = np.kron(np.array([[1, 1, 0, 1], [1, 0, 0, 1], [1, 1, 1, 1]]),
                 np.ones((8, 8), dtype=int)).astype(bool)  # 24x32, 8-pixel blocks
FORMATS = [".jpg", ".jpeg", ".gif", ".tif", ".tiff"] + \
    ([".webp"] if features.check("webp") else [])


@pytest.mark.parametrize("ext", FORMATS)
def test_pillow_formats_load(tmp_path, ext):
    path = tmp_path / f"m{ext}"
    Image.fromarray((BLOCKS * 255).astype(np.uint8), "L").save(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GreyMapWarning)  # lossy formats ring at block edges
        m = load_map(path)
    assert m.shape == BLOCKS.shape and m.binary
    np.testing.assert_array_equal(m.free, BLOCKS)


def test_palette_gif_and_multiframe_tiff(tmp_path):
    rgb = np.zeros(BLOCKS.shape + (3,), np.uint8)
    rgb[BLOCKS] = (255, 255, 255)
    rgb[~BLOCKS] = (200, 0, 0)  # luminance 60/255: an obstacle
    Image.fromarray(rgb, "RGB").convert("P").save(tmp_path / "p.gif")
    np.testing.assert_array_equal(load_map(tmp_path / "p.gif", threshold=0.5).free, BLOCKS)
    first = Image.fromarray((BLOCKS * 255).astype(np.uint8), "L")
    second = Image.fromarray(np.zeros(BLOCKS.shape, np.uint8), "L")
    first.save(tmp_path / "two.tif", save_all=True, append_images=[second])
    np.testing.assert_array_equal(load_map(tmp_path / "two.tif").free, BLOCKS)


def test_format_pillow_only_writes_is_refused(tmp_path):
    (tmp_path / "m.pdf").write_bytes(b"%PDF-1.4\n")
    with pytest.raises(MapError, match="unknown map format '.pdf'"):
        load_map(tmp_path / "m.pdf")


# ------------------------------------------------------------------ grey maps

def grey_corridor(tmp_path, speck=250):
    """A 3x10 U-shaped corridor PNG, one free pixel on its top arm a little grey."""
    a = np.full((3, 10), 255, np.uint8)
    a[1, :9] = 0
    a[0, 4] = speck
    path = tmp_path / "grey.png"
    Image.fromarray(a, "L").save(path)
    return path


def test_grey_map_binarised_at_mid_grey_with_one_warning(tmp_path):
    ramp = np.tile(np.linspace(0, 255, 37).round().astype(np.uint8), (2, 1))
    Image.fromarray(ramp, "L").save(tmp_path / "ramp.png")
    with pytest.warns(GreyMapWarning) as rec:
        m = load_map(tmp_path / "ramp.png")
    assert len(rec) == 1
    msg = str(rec[0].message)
    assert "map has 37 grey levels; binarised at 0.5" in msg and "--threshold" in msg
    assert m.binary and (m.threshold, m.levels) == (0.5, 37)
    np.testing.assert_array_equal(m.free, ramp >= 128)
    np.testing.assert_array_equal(m.intensity, m.free)


def test_threshold_and_k_choose_without_warning(tmp_path):
    a = np.array([[255, 200, 90, 0]], np.uint8)
    Image.fromarray(a, "L").save(tmp_path / "g.png")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        at = load_map(tmp_path / "g.png", threshold=0.3)
        grey = load_map(tmp_path / "g.png", k=1e9)
    np.testing.assert_array_equal(at.free, [[1, 1, 1, 0]])
    assert at.binary and at.threshold == 0.3
    np.testing.assert_allclose(grey.intensity, a / 255)
    np.testing.assert_array_equal(grey.free, [[1, 1, 0, 0]])  # BFS's free: >= 0.5
    # a threshold of 0.9 leaves one free cell; one above every pixel leaves none
    assert load_map(tmp_path / "g.png", threshold=0.9).free.sum() == 1
    Image.fromarray(np.array([[200, 90]], np.uint8), "L").save(tmp_path / "d.png")
    with pytest.raises(MapError, match="no free cell"):
        load_map(tmp_path / "d.png", threshold=0.9)
    for bad in (0.0, 1.5, -1):
        with pytest.raises(MapError, match=r"threshold must lie in \(0, 1\]"):
            load_map(tmp_path / "g.png", threshold=bad)


def test_two_level_map_binarised_silently():
    m = from_intensity(np.array([[0.2, 0.9], [0.9, 0.9]]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = resolve(m)
    np.testing.assert_array_equal(r.intensity, [[0, 1], [1, 1]])
    assert resolve(r) is r and resolve(m, k=1e12) is m
    with pytest.raises(MapError, match="threshold must lie"):
        resolve(r, threshold=2)  # checked on a binary map too


def test_raised_gates_takes_the_path_crossing_fewest():
    a = np.ones((3, 6))
    a[1, 1:5] = 0.0  # an island: two routes round it from (1,0) to (1,5)
    a[0, 2] = a[0, 3] = 0.98  # the top route: two raised gates (into and out of the specks)
    a[2, 3] = 0.97  # the bottom route: two raised gates as well, and a third:
    a[2, 4] = 0.99
    m = from_intensity(a)
    gates = raised_gates(m, (1, 0), (1, 5), ron=1e3, k=1e6)
    assert [g[0] for g in gates] == ["rh0_1", "rh0_3"]
    assert gates[0][1:3] == ((0, 1), (0, 2))
    assert gates[0][3] == pytest.approx(1e3 + 1e6 * 0.02)
    assert raised_gates(from_ascii("..\n##\n..\n"), (0, 0), (2, 0)) is None
    assert raised_gates(from_ascii("...\n"), (0, 0), (0, 2)) == []


def _solve(args):
    return CliRunner().invoke(cli, ["solve", *args, "--reset", "ideal", "--json", "-", "-q"])


@pytest.mark.parametrize("mode", ["one-wave", "hardware"])
def test_chip_and_bfs_see_the_same_walls_by_default(tmp_path, mode):
    path = grey_corridor(tmp_path)
    r = _solve([str(path), "--start", "2,0", "--target", "0,0", "--mode", mode])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["reached"] and doc["steps"] == doc["bfs_optimum"] == 20
    assert r.stderr.strip().splitlines() == [
        f"cnnpath: warning: {path}: map has 3 grey levels; binarised at 0.5 "
        "(give --threshold or --k to choose)"]


def test_no_path_names_the_gates_grey_levels_closed(tmp_path):
    path = grey_corridor(tmp_path)
    args = [str(path), "--start", "2,0", "--target", "0,0", "--k", "1e12"]
    r = _solve(args)
    assert r.exit_code == 1 and r.stderr == ""
    doc = json.loads(r.stdout)
    assert not doc["reached"] and doc["reason"] == "no path" and doc["bfs_optimum"] == 20
    assert [(g["gate"], g["cells"]) for g in doc["closed_gates"]] == [
        ("rh0_4", [[0, 4], [0, 5]]), ("rh0_3", [[0, 3], [0, 4]])]
    assert doc["closed_gates"][0]["ohms"] == pytest.approx(40e3 + 1e12 * 5 / 255)
    r = CliRunner().invoke(cli, ["solve", *args, "--reset", "ideal", "--mode", "one-wave"])
    assert r.exit_code == 1
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("BFS on the map")]
    assert len(line) == 1 and "2 pass gates" in line[0] and "rh0_4 (0, 4)-(0, 5)" in line[0]
    assert "NOT reached (no path): 0 steps in 1 iteration (" in r.stdout
    # a threshold below the speck, or a k small enough, lets the wave through
    assert _solve(args[:-2] + ["--threshold", "0.9"]).exit_code == 0
    assert _solve(args[:-1] + ["1e6"]).exit_code == 0
    # a k so small that the black row leaks the wave: the robot, which never steps onto an
    # obstacle, does not take the 2-step shortcut through it; led there, it circles, and the
    # loop guard stops it at its first revisit
    doc = json.loads(_solve(args[:-1] + ["1e5"]).stdout)
    assert doc["outcome"] == "loop" and all(r != 1 or c == 9 for r, c in doc["path"])
    assert doc["path"][doc["loop"]["first"]] == doc["path"][-1] == doc["loop"]["cell"]


def test_compile_threshold_and_k_reach_the_netlist(tmp_path):
    path = grey_corridor(tmp_path, speck=128)
    out = tmp_path / "o.cir"

    def gates(*opts):
        r = CliRunner().invoke(cli, ["compile", str(path), "--target", "0,0", "-o", str(out),
                                     "--tstop", "1u", *opts])
        assert r.exit_code == 0, r.output
        lines = out.read_text().splitlines()
        vals = {ln.split()[0]: ln.split()[3] for ln in lines if ln.startswith(("rh", "rv"))}
        return r.stderr, lines, vals

    err, lines, vals = gates()
    assert "binarised at 0.5" in err and len(err.strip().splitlines()) == 2  # + "wrote"
    assert "binarised at 0.5 from 3 grey levels" in lines[1]
    assert set(map(float, vals.values())) == {40e3, 40e3 + 1e12}
    err, _, vals = gates("--threshold", "0.6")
    assert "warning" not in err and float(vals["rh0_3"]) == 40e3 + 1e12  # 128/255 < 0.6
    err, _, vals = gates("--k", "1e9")
    assert "warning" not in err and float(vals["rh0_3"]) == pytest.approx(40e3 + 1e9 * 127 / 255)


# ------------------------------------------------------------------ solve --maps without MAP

def test_solve_maps_without_positional_map(tmp_path):
    (tmp_path / "f0.txt").write_text("....\n.##.\n....\n")
    (tmp_path / "f1.txt").write_text("....\n###.\n....\n")
    frames = str(tmp_path / "f*.txt")
    args = ["--start", "2,0", "--target", "0,0", "--maps", frames]
    r = _solve(args)
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["path"][:2] == [[2, 0], [1, 0]]  # frame 0 has the short cut
    with_map = _solve([str(tmp_path / "f1.txt"), *args])
    assert json.loads(with_map.stdout)["path"] == json.loads(r.stdout)["path"]
    (tmp_path / "wide.txt").write_text(".....\n.....\n")
    r = _solve([str(tmp_path / "wide.txt"), *args])
    assert r.exit_code == 2 and "--maps frames are 3x4, MAP is 2x5" in r.stderr
    r = _solve(["--start", "2,0", "--target", "0,0"])
    assert r.exit_code == 2 and r.stderr.strip() == "cnnpath: error: give MAP or --maps GLOB"
    help_text = " ".join(CliRunner().invoke(cli, ["solve", "--help"]).output.split())
    assert "solve [OPTIONS] [MAP]" in help_text and "MAP may then be omitted" in help_text


def test_bfs_distances_equal_a_graph_search_on_random_maps():
    from scipy.sparse.csgraph import dijkstra

    from cnnpath.netlist.couplings import bfs_distances, free_graph

    rng = np.random.default_rng(0)
    for _ in range(200):
        h, w = (int(v) for v in rng.integers(1, 25, 2))
        free = rng.random((h, w)) > rng.random() * 0.6
        src = (int(rng.integers(h)), int(rng.integers(w)))
        d = dijkstra(free_graph(free), directed=False, indices=src[0] * w + src[1],
                     unweighted=True)
        ref = np.where(np.isfinite(d), d, -1).astype(np.int64).reshape(h, w)
        np.testing.assert_array_equal(bfs_distances(free, src), ref)


@pytest.mark.parametrize("options", [{}, {"threshold": 0.45}, {"k": 1e5}],
                         ids=["default", "threshold", "k"])
def test_one_pixel_rule_for_uint8_arrays_npy_and_png(tmp_path, options):
    import cnnpath

    pixels = np.array([[0, 40, 100, 200], [200, 200, 140, 200]], np.uint8)  # no white pixel
    Image.fromarray(pixels, "L").save(tmp_path / "p.png")
    np.save(tmp_path / "p.npy", pixels)
    maps = [cnnpath.load_map(pixels, **options), cnnpath.load_map(tmp_path / "p.png", **options),
            cnnpath.load_map(tmp_path / "p.npy", **options)]
    for m in maps[1:]:
        np.testing.assert_array_equal(m.intensity, maps[0].intensity)
        np.testing.assert_array_equal(m.free, maps[0].free)
    # 100 is 100/255 of white (below 0.45), not half of these pixels' maximum
    assert not maps[0].free[0, 2] and maps[0].free[0, 3]
    if "k" in options:
        np.testing.assert_allclose(maps[0].intensity[0], [0, 40 / 255, 100 / 255, 200 / 255])
    floats = cnnpath.load_map(pixels.astype(float), k=1e5)  # floats: scaled by their maximum
    np.testing.assert_allclose(floats.intensity[0], [0, 0.2, 0.5, 1])


def test_uint8_cost_array_reads_as_its_png(tmp_path):
    from cnnpath.netlist.terrain import as_cost, load_cost

    cost = np.array([[0, 51], [102, 255]], np.uint8)
    Image.fromarray(cost, "L").save(tmp_path / "c.png")
    np.testing.assert_allclose(as_cost(cost, (2, 2)).values, [[0, 0.2], [0.4, 1]])
    np.testing.assert_array_equal(load_cost(tmp_path / "c.png", (2, 2)).values,
                                  as_cost(cost, (2, 2)).values)
