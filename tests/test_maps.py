"""Obstacle-map loading: every format, its errors, the template-image couplings, the examples."""

import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from cnnpath.netlist.couplings import (bfs_distances, free_regions, gate_names, gate_resistances,
                               gate_values, program)
from cnnpath.netlist.errors import MapError
from cnnpath.netlist.maps import from_ascii, from_intensity, from_movingai, load_map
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


def test_map_extension_without_header_is_ascii(tmp_path):
    p = tmp_path / "plain.map"
    p.write_text(ROOM)
    np.testing.assert_array_equal(load_map(p).free, ROOM_FREE)


@pytest.mark.parametrize("text, message", [
    (MOVINGAI.replace("height 3", "height 4"), "header says 4x4, grid is 3x4"),
    (MOVINGAI.replace("width 4", "width four"), "not integers"),
    (MOVINGAI.replace("width 4\n", "depth 4\n"), "lacks 'width'"),
    (MOVINGAI.replace("map\n", "grid\n"), "header"),
    (MOVINGAI.replace("OT.W", "OTSW"), "unknown map character 'S'"),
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
    m = load_map(tmp_path / "g.png")
    np.testing.assert_allclose(m.intensity, grey / 255.0)
    np.testing.assert_array_equal(m.free, [[1, 1, 0], [1, 0, 1]])
    assert not m.binary
    rgb = np.zeros((2, 2, 3), dtype=np.uint8)
    rgb[0, 0] = (255, 255, 255)
    rgb[0, 1] = (255, 0, 0)  # luminance 299/1000 of white: an obstacle
    rgb[1, :] = (0, 255, 0)  # 587/1000: free
    Image.fromarray(rgb, "RGB").save(tmp_path / "c.bmp")
    m = load_map(tmp_path / "c.bmp")
    np.testing.assert_array_equal(m.free, [[1, 0], [1, 1]])
    np.testing.assert_allclose(m.intensity[0, 1], 76 / 255)


def test_pgm_and_16_bit(tmp_path):
    Image.fromarray(np.array([[0, 255], [255, 255]], np.uint8), "L").save(tmp_path / "a.pgm")
    np.testing.assert_array_equal(load_map(tmp_path / "a.pgm").free, [[0, 1], [1, 1]])
    a16 = np.array([[0, 65535], [30000, 40000]], np.uint16)
    Image.fromarray(a16).save(tmp_path / "b.png")
    np.testing.assert_allclose(load_map(tmp_path / "b.png").intensity, a16 / 65535)


def test_npy_bool_and_numeric(tmp_path):
    np.save(tmp_path / "b.npy", ROOM_FREE)
    m = load_map(tmp_path / "b.npy")
    np.testing.assert_array_equal(m.free, ROOM_FREE)
    np.save(tmp_path / "u8.npy", np.array([[0, 255], [100, 200]], np.uint8))
    m = load_map(tmp_path / "u8.npy")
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


# ------------------------------------------------------------------ the shipped examples

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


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
