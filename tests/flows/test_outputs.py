"""Outputs that fit a large array: ``.save`` cards as ngspice 39 honours them, ``simulate
--save`` globs, ``simulate --crossings`` (each cell's first crossing, tracked while the run
goes), and ``plot crossings`` / ``animate crossings`` drawn from such a file."""

import json
import subprocess
import tracemalloc

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image
from waveforms import Waves, compare, run_ngspice

from cnnpath.flows import cmd_simulate, grid
from cnnpath.flows.cli import main
from cnnpath.flows.crossfile import names_path
from cnnpath.mna import read_raw
from cnnpath.netlist.compile_map import write_map_netlist
from cnnpath.netlist.maps import from_ascii

# every kind that has a rawfile vector: nodes (one only inside a subcircuit), V sources and
# B sources with V= (interleaved, to pin ngspice's branch order), a B current source
DECK = """outputs check
vz z 0 pulse(0 1 1n 1n 1n 5n 20n)
b2 k 0 V=v(z)*0.5
r1 z m 1k
c1 m 0 1p
va q 0 0.5
b1 j 0 V=v(m)
rj j 0 1k
rk k 0 1k
vc m2 m 0
c2 m2 0 1p
r3 q m 1k
bi e 0 I=v(m)*1m
re e 0 1k
.subckt load n
rr n inner 1k
cc inner 0 1p
.ends
x1 m load
{saves}
.tran 0.1n 10n
.end
"""

SAVES = {
    "none": "",
    "v-and-i": ".save v(m) i(va)",
    "bare-names": ".save k z",
    "all": ".save all",
    "allv": ".save allv",
    "several-cards": ".save v(j)\n.save v(z) i(b1)",
    "pair-and-branch": ".save v(q,k) vz#branch",
    "repeats": ".save m i(vc) z m v(z) I(VC)",
    "unknown-dropped": ".save nope v(m) i(r1) i(bi)",
    "ground-dropped": ".save 0 gnd v(0) e",
    "subckt-node": ".save v(x1.inner) m",
    "all-wins": ".save v(m) all",
}


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], prog_name="cnnpath")


def deck(tmp_path, saves, name="deck.cir"):
    path = tmp_path / name
    path.write_text(DECK.format(saves=saves))
    return path


def same_as_ngspice(ng, ours):
    """The two rawfiles hold the same points and values (to rounding: the step sequence and
    the Newton iterates are ngspice's)."""
    fig = compare(Waves.from_raw(ng), Waves.from_raw(ours))
    assert fig["missing"] == [] and fig["points"][0] == fig["points"][1]
    assert fig["time"] < 1e-12 and fig["swing"] < 1e-9 and fig["current"] < 1e-9, fig


@pytest.mark.ngspice
@pytest.mark.parametrize("case", SAVES, ids=list(SAVES))
def test_save_cards_write_what_ngspice_writes(case, tmp_path, ngspice):
    netlist = deck(tmp_path, SAVES[case])
    ng, ours = tmp_path / "ng.raw", tmp_path / "ours.raw"
    run_ngspice(ngspice, netlist, ng, timeout=120)
    r = run("simulate", netlist, "-o", ours, "-q")
    assert r.exit_code == 0, r.output
    assert ("warning" in r.stderr) == (case == "unknown-dropped"), r.stderr
    ng_names, _, _ = read_raw(ng)
    our_names, _, _ = read_raw(ours)
    assert our_names == [n.lower() for n in ng_names]
    same_as_ngspice(ng, ours)


SOURCES_IN_SUBCKTS = """sources inside instances
va a 0 pulse(0 1 1n 1n 1n 5n 20n)
.subckt s n
vq n m 0
bq k 0 V=v(m)
rk k 0 1k
cm m 0 1p
.ends
x1 a s
x2 a s
vb b 0 1
rb b a 1k
{saves}
.tran 0.1n 5n
.end
"""


@pytest.mark.ngspice
@pytest.mark.parametrize("saves", ["", ".save i(v.x2.vq) v(x1.k) b.x1.bq#branch"])
def test_flattened_sources_keep_ngspice_names_and_order(saves, tmp_path, ngspice):
    netlist = tmp_path / "subv.cir"
    netlist.write_text(SOURCES_IN_SUBCKTS.format(saves=saves))
    ng, ours = tmp_path / "ng.raw", tmp_path / "ours.raw"
    run_ngspice(ngspice, netlist, ng, timeout=120)
    assert run("simulate", netlist, "-o", ours, "-q").exit_code == 0
    assert read_raw(ours)[0] == [n.lower() for n in read_raw(ng)[0]]
    same_as_ngspice(ng, ours)


@pytest.mark.ngspice
@pytest.mark.parametrize("saves", [".save v(nope)", ".save i(r1) nope"])
def test_save_of_nothing_runs_nothing_as_in_ngspice(saves, tmp_path, ngspice):
    netlist = deck(tmp_path, saves)
    p = subprocess.run([ngspice, "-b", "-r", str(tmp_path / "ng.raw"), str(netlist)],
                       capture_output=True, text=True, timeout=120)
    assert "no data saved" in p.stdout + p.stderr and not (tmp_path / "ng.raw").exists()
    r = run("simulate", netlist, "-o", tmp_path / "ours.raw", "-q")
    assert r.exit_code == 2 and r.stderr.count("\n") == 1, r.stderr
    assert ".save names no vector" in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["deck.cir"]


@pytest.mark.parametrize("saves", [".save @r1[i]", ".save v(m) alli", ".save allp"])
def test_device_parameters_are_refused_in_one_line(saves, tmp_path):
    r = run("simulate", deck(tmp_path, saves), "-o", tmp_path / "o.raw")
    assert r.exit_code == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "deck.cir:20: .save" in r.stderr and "not supported" in r.stderr
    assert not (tmp_path / "o.raw").exists()


def full_and_selected(tmp_path, *save_args, saves=""):
    netlist = deck(tmp_path, saves)
    full, part = tmp_path / "full.raw", tmp_path / "part.raw"
    assert run("simulate", deck(tmp_path, "", "all.cir"), "-o", full, "-q").exit_code == 0
    r = run("simulate", netlist, "-o", part, "-q", *save_args)
    assert r.exit_code == 0, r.output
    return read_raw(full), read_raw(part)


@pytest.mark.parametrize("patterns, expect", [
    (["v(m*)"], ["v(m)", "v(m2)"]),
    (["I(*)"], ["i(b1)", "i(b2)", "i(vc)", "i(va)", "i(vz)"]),
    (["v(x1.*)", "v(?)", "v(m)"], ["v(x1.inner)", "v(z)", "v(k)", "v(m)", "v(q)", "v(j)",
                                   "v(e)"]),
    (["i(v[az])", "*"], None),
])
def test_save_globs_select_by_name_pattern_by_pattern(tmp_path, patterns, expect):
    args = [a for p in patterns for a in ("--save", p)]
    (names, data, _), (got, part, _) = full_and_selected(tmp_path, *args,
                                                         saves=".save v(m) i(va)")
    if expect is None:  # a later pattern adds what earlier ones did not take
        expect = ["i(va)", "i(vz)"] + [n for n in names[1:] if n not in ("i(va)", "i(vz)")]
    assert got == ["time", *expect]  # --save replaces the netlist's .save cards
    np.testing.assert_array_equal(part, data[:, [names.index(n) for n in got]])


def test_save_cards_do_not_stop_a_run_without_a_rawfile(tmp_path):
    """A .save that would leave the rawfile empty matters only when a rawfile is written."""
    cross = tmp_path / "c.npy"
    assert run("simulate", deck(tmp_path, ".save v(nope)"), "--crossings", cross,
               "-q").exit_code == 0
    assert np.load(cross).shape == (8,)


def test_python_api_names_its_vectors_as_the_rawfile_does(tmp_path):
    import cnnpath

    netlist, raw = deck(tmp_path, ""), tmp_path / "o.raw"
    assert run("simulate", netlist, "-o", raw, "-q").exit_code == 0
    names, data, _ = read_raw(raw)
    result = cnnpath.simulate(netlist)
    assert result.names == names
    np.testing.assert_array_equal(result.data, data)
    assert result.initial[names.index("v(q)") - 1] == 0.5  # the operating point, same order


def test_save_glob_that_matches_nothing_is_one_line(tmp_path):
    r = run("simulate", deck(tmp_path, ""), "-o", tmp_path / "o.raw", "--save", "v(m)",
            "--save", "v(n500_*)")
    assert r.exit_code == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "--save 'v(n500_*)' matches no vector" in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["deck.cir"]


# ----------------------------------------------------------------------------- crossings

# row 0 runs from the target; column 3 is walled off by the obstacles of column 2
MAP = from_ascii("...#.\n...#.\n")


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    folder = tmp_path_factory.mktemp("array")
    path = folder / "array.cir"
    with open(path, "w") as f:
        write_map_netlist(MAP, (0, 0), f, tstop=300e-9)
    return path


def test_crossings_equal_those_of_the_full_rawfile(compiled, tmp_path):
    raw, cross = tmp_path / "full.raw", tmp_path / "c.npy"
    r = run("simulate", compiled, "-o", raw, "--crossings", cross, "-q")
    assert r.exit_code == 0, r.output
    got = np.load(cross)
    assert got.shape == MAP.shape and not names_path(cross).exists()
    g = grid.GridRaw(raw)
    want = grid.crossings(g.time, g.block(0, len(g.time)).reshape(len(g.time), -1), 1.2)
    np.testing.assert_array_equal(got, want.reshape(MAP.shape))
    assert np.isfinite(got[:, :3]).all() and np.isnan(got[:, 3:]).all()  # never crossed: NaN
    # the same crossings whatever the rawfile holds, or with no rawfile at all
    for extra in (["-o", tmp_path / "one.raw", "--save", "v(n0_0)"], []):
        again = tmp_path / "again.npy"
        assert run("simulate", compiled, "--crossings", again, "-q", *extra).exit_code == 0
        np.testing.assert_array_equal(np.load(again), got)
    names, data, _ = read_raw(tmp_path / "one.raw")
    assert names == ["time", "v(n0_0)"] and len(data) == len(g.time)


def test_crossings_of_other_netlists_are_flat_with_names(tmp_path):
    netlist, cross = deck(tmp_path, ".save v(m)"), tmp_path / "flat.npy"
    raw = tmp_path / "all.raw"
    r = run("simulate", netlist, "--crossings", cross, "--level", "0.3", "-q")
    assert r.exit_code == 0, r.output
    names = names_path(cross).read_text().splitlines()
    assert names_path(cross).name == "flat.names.txt"
    assert names == ["v(z)", "v(k)", "v(m)", "v(q)", "v(j)", "v(m2)", "v(e)", "v(x1.inner)"]
    got = np.load(cross)
    assert got.shape == (len(names),)
    assert run("simulate", deck(tmp_path, "", "all.cir"), "-o", raw, "-q").exit_code == 0
    vec, data, _ = read_raw(raw)
    t = np.concatenate([[0.0], data[:, 0]])  # the run starts from its operating point
    volts = data[:, [vec.index(n) for n in names]]
    start = np.zeros((1, len(names)))
    start[0, names.index("v(q)")] = 0.5  # va holds q at 0.5 V from t = 0
    want = grid.crossings(t, np.vstack([start, volts]), 0.3)
    np.testing.assert_array_equal(got, want)
    assert got[names.index("v(q)")] == 0.0  # starts above the level
    assert np.isnan(got[names.index("v(e)")])  # driven negative: never crosses
    assert np.isfinite(np.delete(got, names.index("v(e)"))).all()


class _InterruptingBar:
    """A progress bar that presses Ctrl-C at its 40th update."""

    def __init__(self, *a, **kw):
        self.n = 0

    def update(self, t):
        self.n += 1
        if self.n == 40:
            raise KeyboardInterrupt

    def close(self):
        pass


@pytest.mark.parametrize("partial", [False, True], ids=["plain", "partial"])
def test_no_crossings_file_from_a_cut_run(compiled, tmp_path, monkeypatch, partial):
    monkeypatch.setattr(cmd_simulate, "Progress", _InterruptingBar)
    out = tmp_path / "run"
    out.mkdir()
    r = run("simulate", compiled, "-o", out / "o.raw", "--crossings", out / "c.npy",
            *(["--partial"] if partial else []))
    assert r.exit_code == 130, r.output
    assert sorted(p.name for p in out.iterdir()) == (["o.raw"] if partial else [])
    r = run("simulate", compiled, "-o", out / "o.raw", "--crossings", out / "c.npy",
            "--max-steps", "10", *(["--partial"] if partial else []))
    assert r.exit_code == 2, r.output
    assert sorted(p.name for p in out.iterdir()) == (["o.raw"] if partial else [])


def test_memory_does_not_grow_with_points(tmp_path):
    """Two runs of one array, the second five times longer: the peak of traced memory grows
    by far less than keeping the points would take (points x unknowns x 8 bytes)."""
    m = from_ascii(("." * 12 + "\n") * 8)
    peaks, points = [], []
    for tstop in (200e-9, 1000e-9):
        path = tmp_path / f"a{tstop * 1e9:.0f}.cir"
        with open(path, "w") as f:
            write_map_netlist(m, (0, 0), f, tstop=tstop)
        stats = tmp_path / "s.json"
        tracemalloc.start()
        r = run("simulate", path, "--crossings", tmp_path / "c.npy", "-o", tmp_path / "o.raw",
                "--save", "v(n0_0)", "--stats", stats, "-q")
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
        assert r.exit_code == 0, r.output
        points.append(json.loads(stats.read_text())["points"])
    kept = (points[1] - points[0]) * (m.shape[0] * m.shape[1] + 1) * 8
    assert points[1] > 3 * points[0] and kept > 400_000
    assert peaks[1] - peaks[0] < kept / 4, (peaks, points)


# ----------------------------------------------------------------------------- pictures

def test_plot_and_animate_draw_a_crossings_file(compiled, tmp_path):
    cross = tmp_path / "c.npy"
    assert run("simulate", compiled, "--crossings", cross, "-q").exit_code == 0
    map_file = tmp_path / "m.txt"
    map_file.write_text("...#.\n...#.\n")
    png, gif = tmp_path / "arrival.png", tmp_path / "switch.gif"
    r = run("plot", "crossings", cross, "--map", map_file, "-o", png)
    assert r.exit_code == 0, r.output
    assert "wrote" in r.stderr and "6 of 10 cells" in r.stderr
    img = np.asarray(Image.open(png).convert("RGB"))
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 20  # a colour map, not a blank page
    r = run("animate", "crossings", cross, "--map", map_file, "-o", gif, "-q")
    assert r.exit_code == 0, r.output
    assert "61 frames" in r.stderr  # the run to the last crossing in animate.FRAMES frames
    im = Image.open(gif)  # (Pillow merges repeated frames into one, held longer)
    assert im.n_frames > 4
    frames = []
    for k in (0, im.n_frames - 1):
        im.seek(k)
        frames.append(np.asarray(im.convert("L"), dtype=float))
    assert frames[1].mean() > frames[0].mean() + 20  # the switched cells are white at the end


@pytest.mark.parametrize("argv, word", [
    (["plot", "crossings", "flat.npy", "-o", "p.png"], "no map shape"),
    (["animate", "crossings", "flat.npy", "-o", "a.gif"], "no map shape"),
    (["animate", "crossings", "never.npy", "-o", "a.gif"], "no cell crosses"),
    (["plot", "crossings", "grid.npy", "--map", "m.txt", "-o", "p.png"], "map is 1x3"),
])
def test_pictures_refuse_what_they_cannot_draw(tmp_path, monkeypatch, argv, word):
    monkeypatch.chdir(tmp_path)
    np.save("flat.npy", np.array([1e-9, np.nan]))
    np.save("never.npy", np.full((2, 2), np.nan))
    np.save("grid.npy", np.ones((2, 2)) * 1e-9)
    (tmp_path / "m.txt").write_text("...\n")
    r = run(*argv)
    assert r.exit_code == 2 and r.stderr.count("\n") == 1 and word in r.stderr, r.stderr
    assert not (tmp_path / argv[-1]).exists()
