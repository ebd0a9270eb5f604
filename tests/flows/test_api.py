"""The Python API (cnnpath.*): accepted inputs, results equal to the CLI's, one-line errors."""

import inspect
import itertools
import json
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner
from matplotlib.figure import Figure
from PIL import Image

import cnnpath
from cnnpath.netlist.maps import GreyMapWarning
from cnnpath.flows import api
from cnnpath.flows.cli import main as cli
from cnnpath.mna import RawWriter, Simulator
from cnnpath.netlist.errors import CnnpathError, MapError, NetlistError
from cnnpath.netlist.maps import MapData
from cnnpath.netlist.units import parse_value

# 12x12, a wall with a gap at the right end: the path from the bottom left goes round it
MAP = """
............
............
............
............
..........#.
##########..
............
............
............
............
............
............
"""
FREE = np.array([[ch == "." for ch in row] for row in MAP.strip().splitlines()])
START, TARGET = (10, 1), (1, 1)


@pytest.fixture(scope="module")
def one_wave():
    return cnnpath.solve(FREE, START, TARGET)


@pytest.fixture(scope="module")
def small_run():
    """A 3x5 array with one obstacle, compiled and simulated once."""
    free = np.ones((3, 5), bool)
    free[1, 2] = False
    circuit = cnnpath.compile_map(free, (0, 0))
    return free, circuit, cnnpath.simulate(circuit)


def cli_ok(args):
    r = CliRunner().invoke(cli, args)
    assert r.exit_code == 0, r.output
    return r


# ----------------------------------------------------------------------------- package

def test_import_is_cheap_and_names_load_on_use():
    code = ("import sys, cnnpath; heavy = [m for m in ('numpy', 'matplotlib', 'scipy') "
            "if m in sys.modules]; cnnpath.load_map; print(heavy, 'matplotlib' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["[]", "False"]


def test_all_names_are_exported_typed_and_documented():
    assert cnnpath.__all__ == api.__all__
    assert set(dir(cnnpath)) >= set(cnnpath.__all__)
    for name in cnnpath.__all__:
        obj = getattr(cnnpath, name)
        assert obj is getattr(api, name)
        assert (obj.__doc__ or "").strip(), name
        if inspect.isfunction(obj):
            sig = inspect.signature(obj)
            assert sig.return_annotation is not inspect.Signature.empty, name
            for p in sig.parameters.values():
                assert p.annotation is not inspect.Parameter.empty, (name, p.name)
    with pytest.raises(AttributeError):
        cnnpath.no_such_name


# ----------------------------------------------------------------------------- load_map

def test_load_map_accepts_files_arrays_text_and_maps(tmp_path):
    Image.fromarray(np.where(FREE, 255, 0).astype(np.uint8)).save(tmp_path / "m.png")
    np.save(tmp_path / "m.npy", FREE)
    (tmp_path / "m.txt").write_text(MAP.replace("#", "@"))
    loaded = [cnnpath.load_map(tmp_path / "m.png"), cnnpath.load_map(str(tmp_path / "m.npy")),
              cnnpath.load_map(tmp_path / "m.txt"), cnnpath.load_map(MAP),
              cnnpath.load_map(FREE), cnnpath.load_map(FREE.tolist()),
              cnnpath.load_map(np.where(FREE, 200, 10).astype(np.uint8)),
              cnnpath.load_map(FREE.astype(float) * 0.8)]
    for m in loaded:
        assert isinstance(m, MapData)
        assert np.array_equal(m.free, FREE)
    assert loaded[0].source == str(tmp_path / "m.png") and loaded[4].source == "<array>"
    assert cnnpath.load_map(loaded[0]) is loaded[0]
    levels = np.array([[0.2, 0.6], [1.0, 0.4]])
    with pytest.warns(GreyMapWarning, match="4 grey levels; binarised at 0.5"):
        grey = cnnpath.load_map(levels)  # as a grey .npy file: binarised, with a warning
    assert grey.free.tolist() == [[False, True], [True, False]] and grey.binary
    kept = cnnpath.load_map(levels, k=1e12)  # k alone keeps the grey levels
    assert kept.free.tolist() == [[False, True], [True, False]]
    assert kept.intensity[0, 1] == 0.6


@pytest.mark.parametrize("source, message", [
    (np.ones((4, 4, 3)), "a map must be 2-D, got 3-D"),
    (np.ones(5), "a map must be 2-D, got 1-D"),
    (np.zeros((3, 3), bool), "map has no free cell"),
    (np.array([["a", "b"]]), "must hold bool or numbers"),
    ([[1, 1], [1]], "map rows differ in length"),
    (42, "cannot use a int as a map"),
    ("absent.png", "absent.png: cannot read map: no such file"),
    ("map.xyz", "unknown map format '.xyz'"),
    ("..#\n.x.\n", "unknown map character 'x'"),
])
def test_load_map_errors_are_one_line(source, message):
    with pytest.raises(MapError) as e:
        cnnpath.load_map(source)
    assert message in str(e.value) and "\n" not in str(e.value)


# ----------------------------------------------------------------------------- solve

def test_the_three_calls_of_issue_15_work(tmp_path, one_wave):
    """A loaded map, a file name and a numpy array all solve, to the same path."""
    Image.fromarray(np.where(FREE, 255, 0).astype(np.uint8)).save(tmp_path / "my.png")
    m = cnnpath.load_map(MAP)
    results = [cnnpath.solve(m, START, TARGET), cnnpath.solve(str(tmp_path / "my.png"),
                                                              START, TARGET), one_wave]
    for r in results:
        assert r.reached and r.path == one_wave.path
    assert one_wave.steps == one_wave.bfs_optimum == 29
    assert all(isinstance(c, tuple) and all(type(x) is int for x in c) for c in one_wave.path)


def test_cells_may_be_lists_numpy_ints_or_text(one_wave):
    r = cnnpath.solve(FREE, [np.int64(10), np.int32(1)], "1,1")
    assert r.path == one_wave.path
    json.dumps(r.to_dict())  # numpy integers do not leak into the JSON


def attributes_match_json(res):
    """Every key of the result's JSON is an attribute holding the same value."""
    doc = res.to_dict()
    assert doc == res.to_json()
    for key, value in doc.items():
        assert hasattr(res, key), key
        assert json.loads(json.dumps(getattr(res, key))) == json.loads(json.dumps(value)), key


def test_result_attributes_are_the_json_keys(one_wave):
    attributes_match_json(one_wave)
    assert one_wave.iterations == one_wave.to_dict()["iterations"] == one_wave.steps
    assert len(one_wave.per_iteration) == one_wave.iterations
    assert one_wave.cost is None and one_wave.cost_optimum is None  # no cost map given
    assert one_wave.mode == "one-wave" and one_wave.reset == "ideal"
    assert one_wave.target == TARGET and one_wave.mapdata.shape == FREE.shape


def test_result_attributes_with_cost_and_8_neighbours():
    free = np.ones((4, 5), bool)
    costly = cnnpath.solve(free, (3, 0), (0, 4), cost=np.full((4, 5), 0.25))
    attributes_match_json(costly)
    assert costly.cost == costly.to_dict()["cost"] > 0 and costly.cost_optimum > 0
    eight = cnnpath.solve(free, (3, 0), (0, 4), neighbours=8)
    attributes_match_json(eight)
    assert eight.optimum_8 == eight.to_dict()["optimum_8"]


def test_to_dict_equals_the_cli_json(tmp_path, one_wave):
    np.save(tmp_path / "m.npy", FREE)
    out = tmp_path / "r.json"
    cli_ok(["solve", str(tmp_path / "m.npy"), "--start", "10,1", "--target", "1,1",
            "--mode", "one-wave", "--json", str(out), "-q"])
    cli = json.loads(out.read_text())
    mine = cnnpath.solve(tmp_path / "m.npy", START, TARGET).to_dict()
    cli.pop("wall_time")
    mine.pop("wall_time")
    assert json.loads(json.dumps(mine)) == cli
    assert cli["path"] == [list(c) for c in one_wave.path]


def test_default_mode_is_one_wave_unless_the_map_or_target_moves(one_wave):
    assert cnnpath.solve(FREE, START, TARGET).mode == "one-wave"
    small = np.ones((3, 3), bool)
    assert cnnpath.solve(small, (2, 0), [(0, 0), (2, 2)], reset="ideal").mode == "hardware"
    assert cnnpath.solve([small, small], (2, 0), (0, 0), reset="ideal").mode == "hardware"
    r = CliRunner().invoke(cli, ["solve", "--help"])
    assert "[default: one-wave; hardware with moving maps or targets" in " ".join(r.output.split())


def test_hardware_mode_with_moving_targets():
    small = np.ones((4, 4), bool)
    r = cnnpath.solve(small, (3, 0), [(0, 0), (3, 3)], mode="hardware", reset="ideal")
    assert r.reached and r.mode == "hardware" and r.path[-1] == (3, 3)
    assert r.per_iteration[0].target == (0, 0) and r.per_iteration[-1].target == (3, 3)
    frames = cnnpath.solve([small, small], (3, 0), (0, 0), mode="hardware", reset="ideal")
    assert frames.steps == 3 and frames.reached


@pytest.mark.parametrize("start, target, kw, message", [
    ((20, 1), TARGET, {}, "<array>: start 20,1 is outside the 12x12 array"),
    ((-1, 1), TARGET, {}, "start -1,1 is outside the 12x12 array"),
    ((5, 3), TARGET, {}, "<array>: start 5,3 is on an obstacle"),
    (START, (5, 0), {}, "<array>: target 5,0 is on an obstacle"),
    ([10, 1, 0], TARGET, {}, "start must be a (row, col) pair of integers, got [10, 1, 0]"),
    ((10.0, 1), TARGET, {}, "start must be a (row, col) pair of integers, got (10.0, 1)"),
    (START, 7, {}, "target must be a (row, col) pair of integers, got 7"),
    (START, "1;1", {}, "malformed target '1;1' (expected R,C)"),
    (START, [(1, 1), (2, 2)], {"mode": "one-wave"},
     "one-wave mode needs a static map and a fixed target"),
])
def test_solve_errors_are_one_line(start, target, kw, message):
    with pytest.raises(MapError) as e:
        cnnpath.solve(FREE, start, target, **kw)
    assert message in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize("kw, message", [
    ({"mode": "fast"}, "unknown mode 'fast' (choose from hardware, one-wave)"),
    ({"reset": "soft"}, "unknown reset 'soft'"),
])
def test_a_bad_choice_is_a_value_error(kw, message):
    with pytest.raises(ValueError) as e:
        cnnpath.solve(FREE, START, TARGET, **kw)
    assert isinstance(e.value, cnnpath.CnnpathError) and not isinstance(e.value, MapError)
    assert isinstance(e.value, cnnpath.ChoiceError) and message in str(e.value)


def test_mismatch_as_the_cli_text(one_wave):
    text = cnnpath.solve(FREE, START, TARGET, mismatch="sigma_j=2%,sigma_g=5%")
    drawn = cnnpath.solve(FREE, START, TARGET,
                          mismatch=cnnpath.Mismatch(sigma_j=0.02, sigma_g=0.05, seed=0))
    assert text.path == drawn.path and text.hardware_time == drawn.hardware_time
    circuit = cnnpath.compile_map(FREE, TARGET, mismatch="sigma_j=2%")
    assert circuit == cnnpath.compile_map(FREE, TARGET, mismatch=cnnpath.Mismatch(sigma_j=0.02))
    assert circuit != cnnpath.compile_map(FREE, TARGET)
    with pytest.raises(MapError, match="unknown mismatch key 'sigma_x'"):
        cnnpath.solve(FREE, START, TARGET, mismatch="sigma_x=1")
    with pytest.raises(cnnpath.CnnpathError, match="mismatch must be a Mismatch or text"):
        cnnpath.solve(FREE, START, TARGET, mismatch={"sigma_j": 0.02})


def test_type_hints_resolve():
    import typing

    for name in ("solve", "compile_map", "simulate", "read_raw", "plot_path", "load_map",
                 "estimate", "animate_wave"):
        hints = typing.get_type_hints(getattr(cnnpath, name))
        assert "return" in hints, name
    assert typing.get_type_hints(cnnpath.solve)["return"] is cnnpath.SolveResult
    assert typing.get_type_hints(cnnpath.read_raw)["return"] is cnnpath.RawData
    import matplotlib.figure

    assert typing.get_type_hints(cnnpath.plot_path)["return"] is matplotlib.figure.Figure
    from pathlib import Path

    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib

    package = Path(cnnpath.__file__).parent
    assert (package / "py.typed").is_file()
    project = tomllib.loads((package.parent / "pyproject.toml").read_text())
    assert "py.typed" in project["tool"]["setuptools"]["package-data"]["cnnpath"]


def test_no_path_is_a_result_not_an_error():
    free = np.ones((3, 5), bool)
    free[:, 2] = False
    r = cnnpath.solve(free, (0, 0), (0, 4))
    assert not r.reached and r.reason == "no path" and r.steps == 0


# ----------------------------------------------------------------------------- circuits

def test_compile_write_read_round_trip(tmp_path):
    c = cnnpath.compile_map(MAP, TARGET, tstop=2e-6, ib=21e-6)
    assert c.tran.tstop == 2e-6 and c.params["ib"] == 21e-6
    assert sum(e.kind == "C" for e in c.expanded().elements) == FREE.size
    text = cnnpath.write_netlist(c)
    assert cnnpath.write_netlist(c, tmp_path / "a.cir") is None
    assert (tmp_path / "a.cir").read_text() == text
    assert cnnpath.read_netlist(tmp_path / "a.cir") == cnnpath.read_netlist(text) == c


def test_compile_map_defaults_match_the_cli(tmp_path):
    np.save(tmp_path / "m.npy", FREE)
    cli_ok(["compile", str(tmp_path / "m.npy"), "--target", "1,1", "-o",
            str(tmp_path / "cli.cir")])
    from cnnpath.netlist.flatten import flatten

    from_cli = flatten(cnnpath.read_netlist(tmp_path / "cli.cir"))
    mine = cnnpath.compile_map(tmp_path / "m.npy", TARGET)
    assert from_cli.tran == mine.tran and from_cli.ic == mine.ic
    assert {e.name: e.value for e in from_cli.elements if e.kind in "RC"} == \
        {e.name: e.value for e in mine.expanded().elements if e.kind in "RC"}


def test_mos_gates_through_the_api_are_the_cli_netlist(tmp_path):
    np.save(tmp_path / "m.npy", FREE)
    (tmp_path / "g.mod").write_text(".model g nmos (level=1 vto=0.5 kp=120u)\n")
    cli_ok(["compile", str(tmp_path / "m.npy"), "--target", "1,1", "--gates", "mos",
            "--vgate", "4", "--model", str(tmp_path / "g.mod"), "-o", str(tmp_path / "cli.cir")])
    mine = cnnpath.compile_map(tmp_path / "m.npy", TARGET, gates="mos", vgate=4.0,
                               gate_model=tmp_path / "g.mod")
    from cnnpath.netlist.flatten import flatten

    from_cli = flatten(cnnpath.read_netlist(tmp_path / "cli.cir"))
    mos = lambda c: {e.name: (e.nodes, e.model, e.params) for e in c.elements  # noqa: E731
                     if e.kind == "M"}
    assert mos(from_cli) == mos(mine.expanded()) and len(mos(mine.expanded())) > 0
    assert from_cli.models == mine.models
    lines = lambda c: {e.name: e.value for e in c.elements if e.kind == "V"}  # noqa: E731
    assert lines(from_cli) == lines(mine.expanded()) == {"vgon": 4.0, "vgoff": 0.0}
    with pytest.raises(cnnpath.CnnpathError, match="need --gates mos"):
        cnnpath.compile_map(MAP, TARGET, vgate=4.0)


@pytest.mark.parametrize("call, error, message", [
    (lambda: cnnpath.compile_map(MAP, (5, 0)), MapError, "target 5,0 is on an obstacle"),
    (lambda: cnnpath.compile_map(MAP, (1, 1), ron=-1.0), MapError, "ron must be positive"),
    (lambda: cnnpath.read_netlist(3.5), NetlistError, "cannot read a netlist from a float"),
    (lambda: cnnpath.write_netlist("r1 a 0 1k"), NetlistError, "cannot write a str as a netlist"),
    (lambda: cnnpath.read_netlist("absent.cir"), NetlistError, "absent.cir: cannot read"),
    (lambda: cnnpath.simulate("t\nr1 a 0 1k\nv1 a 0 1\n.end\n"), NetlistError,
     "no .tran analysis in the netlist: give tstop"),
])
def test_circuit_errors_are_one_line(call, error, message):
    with pytest.raises(error) as e:
        call()
    assert message in str(e.value) and "\n" not in str(e.value)


# ----------------------------------------------------------------------------- simulate

def test_simulation_result_arrays(small_run):
    free, circuit, run = small_run
    assert run.time[-1] == circuit.tran.tstop and np.all(np.diff(run.time) > 0)
    assert run.names[0] == "time" and run.names[1:] == [f"v({n})" for n in run.voltages]
    assert run.data.shape == (len(run.time), 1 + free.size) and run.array() is run.data
    assert run.currents == {}
    for k, name in enumerate(run.voltages, 1):
        assert np.shares_memory(run.voltages[name], run.data) and \
            np.array_equal(run.voltages[name], run.data[:, k])
    assert run.stats["points"] == len(run.time)


def test_crossing_grid_equals_the_engines_own_crossings(small_run):
    free, circuit, run = small_run
    sim = Simulator(circuit)
    tr = circuit.tran
    vw = 1.2
    engine = sim.tran(tr.tstep, tr.tstop, uic=tr.uic, record=False, crossing_level=vw)
    idx = [[sim.node_index(f"n{r}_{c}") for c in range(5)] for r in range(3)]
    grid = run.crossings()
    assert grid.shape == (3, 5)
    assert np.array_equal(grid, np.asarray(engine.crossings)[idx], equal_nan=True)
    assert np.isnan(grid[1, 2]) and np.isfinite(grid[free]).all()
    by_node = run.crossings(vw, grid=False)
    assert by_node["n2_4"] == grid[2, 4] and len(by_node) == free.size
    assert (run.crossings(0.5) == 0.0).all()  # every cell starts above 0.5 V


def test_simulate_other_circuits_and_files(tmp_path):
    rc = "rc\nv1 in 0 dc 1\nr1 in out 1k\nc1 out 0 1n\n.tran 10n 5u uic\n.end\n"
    (tmp_path / "rc.cir").write_text(rc)
    run = cnnpath.simulate(tmp_path / "rc.cir", tstop=3e-6)
    assert run.time[-1] == 3e-6 and run.source == str(tmp_path / "rc.cir")
    assert set(run.voltages) == {"in", "out"} and set(run.currents) == {"v1"}
    assert "i(v1)" in run.names
    cross = run.crossings(0.5)
    assert set(cross) == {"in", "out"} and 0.0 < cross["in"] < 1e-9  # the first step
    assert abs(cross["out"] - 1e-6 * np.log(2)) < 2e-8  # R C ln 2
    with pytest.raises(NetlistError, match="not a cell array"):
        run.crossings(0.5, grid=True)
    no_tran = cnnpath.simulate(rc.replace(".tran 10n 5u uic\n", ""), tstop=1e-6)
    assert no_tran.time[-1] == 1e-6
    assert no_tran.crossings(0.5) == {"in": 0.0, "out": 0.0}  # from the operating point


# ----------------------------------------------------------------------------- speed, estimate

def test_speed_equals_the_cli_json():
    ibs = [parse_value("20u"), parse_value("21u")]  # the CLI's numbers, bit for bit
    doc = cnnpath.speed(ibs, reference=True)
    cli = json.loads(cli_ok(["speed", "--ib", "20u,21u", "--reference", "--json", "-"]).output)
    assert doc == cli
    assert [p["ib"] for p in doc["points"]] == ibs
    with pytest.raises(CnnpathError, match="I_B 4e-05: the cell is not bistable"):
        cnnpath.speed(40e-6)
    with pytest.raises(CnnpathError, match="no bias current given"):
        cnnpath.speed([])


def test_estimate_equals_the_cli_json():
    assert cnnpath.estimate(steps=72, tp=parse_value("16.92n")) == json.loads(
        cli_ok(["estimate", "--steps", "72", "--tp", "16.92n", "--json", "-"]).output)
    assert cnnpath.estimate(array=(80, 80)) == json.loads(
        cli_ok(["estimate", "--array", "80x80", "--json", "-"]).output)
    assert cnnpath.estimate(np.int64(3), tp=2e-9)["T_S"] == pytest.approx(6e-9)


@pytest.mark.parametrize("kw, message", [
    ({}, "give exactly one of steps (eq. 5) and array (eq. 6)"),
    ({"steps": 3, "array": (2, 2)}, "give exactly one of"),
    ({"steps": -1}, "steps must be a non-negative integer, got -1"),
    ({"steps": 2.5}, "steps must be a non-negative integer, got 2.5"),
    ({"array": (0, 5)}, "array must be (rows, cols), two positive integers"),
    ({"array": "80x80"}, "array must be (rows, cols)"),
    ({"steps": 5, "tp": 0.0}, "tp must be positive, got 0"),
    ({"steps": 140, "tp": 16.92}, "tp = 16.92 s is not a plausible transition time"),
    ({"steps": 140, "tp": 2e-3}, "did you mean 0.002n"),
    ({"array": (8, 8), "tp": 1e-13}, "(1 ps .. 1 ms"),
])
def test_estimate_errors(kw, message):
    with pytest.raises(CnnpathError) as e:
        cnnpath.estimate(**kw)
    assert message in str(e.value)


# ----------------------------------------------------------------------------- figures

def pixels(fig, path):
    fig.savefig(path)
    return np.asarray(Image.open(path).convert("RGB"))


def test_plot_path_is_the_cli_png(tmp_path, one_wave):
    np.save(tmp_path / "m.npy", FREE)
    cli_ok(["solve", str(tmp_path / "m.npy"), "--start", "10,1", "--target", "1,1",
            "--mode", "one-wave", "--png", str(tmp_path / "cli.png"), "-q"])
    fig = cnnpath.plot_path(cnnpath.solve(tmp_path / "m.npy", START, TARGET))
    assert isinstance(fig, Figure) and fig.axes[0].get_title().startswith("m.npy (12x12): ")
    cli = np.asarray(Image.open(tmp_path / "cli.png").convert("RGB"))
    assert np.array_equal(pixels(fig, tmp_path / "api.png"), cli)
    other = cnnpath.plot_path(one_wave, np.ones((12, 12), bool), title="open room")
    assert other.axes[0].get_title() == "open room"  # a title given is the title


def test_plot_paths_and_frames_and_crossings(tmp_path, one_wave, small_run):
    free, circuit, run = small_run
    second = cnnpath.solve(FREE, (11, 11), TARGET)
    fig = cnnpath.plot_paths([one_wave, second], title="two")
    assert isinstance(fig, Figure) and fig.axes[0].get_title() == "two"
    labels = fig.axes[0].get_legend_handles_labels()[1]
    assert labels == ["R.pt. 10,1: 29 steps", f"R.pt. 11,11: {second.steps} steps"]
    fig = cnnpath.plot_frames(run, free, times=[10e-9, 50e-9])
    assert len([ax for ax in fig.axes if ax.images]) == 2
    assert fig.axes[0].get_title() == "t = 10 ns"
    fig = cnnpath.plot_crossings(run, free)
    shown = fig.axes[0].images[0].get_array()
    assert np.ma.is_masked(shown) and shown.mask[1, 2] and not shown.mask[0, 0]
    assert np.allclose(shown[0, 0], run.crossings()[0, 0] * 1e9)
    assert cnnpath.plot_crossings(np.full((2, 2), 1e-9)).axes[0].images
    a = pixels(cnnpath.plot_crossings(run, free), tmp_path / "c.png")
    assert a.std() > 5


def test_plot_frames_reads_a_rawfile(tmp_path, small_run):
    _, _, run = small_run
    w = RawWriter(tmp_path / "run.raw", "t", run.names, ["time"] + ["voltage"] * 15)
    w.add_block(run.data)
    w.close()
    times = [20e-9, 40e-9]
    from_file = pixels(cnnpath.plot_frames(tmp_path / "run.raw", times=times), tmp_path / "f.png")
    from_run = pixels(cnnpath.plot_frames(run, times=times), tmp_path / "r.png")
    assert np.array_equal(from_file, from_run)


@pytest.mark.parametrize("call, message", [
    (lambda run: cnnpath.plot_crossings(np.ones(3)), "crossings must be an (H, W) array"),
    (lambda run: cnnpath.plot_crossings(run, np.ones((2, 2), bool)), "map is 2x2"),
    (lambda run: cnnpath.plot_frames(run, np.ones((2, 2), bool)), "map is 2x2"),
    (lambda run: cnnpath.plot_frames(run, times=[1.0]), "frame times must lie in"),
    (lambda run: cnnpath.plot_paths([]), "no solve results given"),
])
def test_figure_errors(small_run, call, message):
    with pytest.raises(CnnpathError, match=message.replace("(", r"\(").replace(")", r"\)")):
        call(small_run[2])


def test_animate_wave_is_the_cli_gif(tmp_path, small_run):
    free, _, run = small_run
    w = RawWriter(tmp_path / "run.raw", "t", run.names, ["time"] + ["voltage"] * 15)
    w.add_block(run.data)
    w.close()
    np.save(tmp_path / "map.npy", free)
    cli_ok(["animate", "wave", str(tmp_path / "run.raw"), "--map", str(tmp_path / "map.npy"),
            "--every", "50n", "-o", str(tmp_path / "cli.gif"), "-q"])
    data = cnnpath.animate_wave(run, free, every=50e-9, path=tmp_path / "api.gif")
    assert data == (tmp_path / "cli.gif").read_bytes() == (tmp_path / "api.gif").read_bytes()
    im = Image.open(tmp_path / "api.gif")
    times = np.arange(0.0, run.time[-1] + 5e-14, 50e-9)
    from cnnpath.flows.animate import grid_gif

    frames = grid_gif(run.grid(), free, 50e-9)  # the settled wave's repeats are left out
    assert frames.still > 0 and im.n_frames == len(times) - frames.still
    assert cnnpath.animate_wave(tmp_path / "run.raw", every=50e-9) != data  # no outline
    with pytest.raises(CnnpathError, match="time between frames must be positive"):
        cnnpath.animate_wave(run, every=0.0)
    with pytest.raises(CnnpathError, match="map is 2x2, the run's array 3x5"):
        cnnpath.animate_wave(run, np.ones((2, 2), bool))


def test_the_internal_solve_takes_one_map_or_names_what_it_needs(one_wave):
    from cnnpath.flows.solve import solve as run_solve

    m = cnnpath.load_map(FREE)
    assert run_solve(m, START, [TARGET], mode="one-wave").path == one_wave.path
    with pytest.raises(MapError, match="frames must be a list of loaded maps"):
        run_solve("my.png", START, [TARGET])


def test_grey_levels_and_mismatch_reach_the_solve():
    grey = np.full((9, 9), 0.9)
    grey[4, 1:8] = 0.1  # a dark wall with a gap at column 0 and 8
    grey[4, 0] = 0.45   # one grey pixel in the left gap: a wall at 0.5, free at 0.4
    assert not cnnpath.load_map(grey, threshold=0.5).free[4, 0]
    assert cnnpath.load_map(grey, threshold=0.4).free[4, 0]
    kept = cnnpath.load_map(grey, k=1e5)
    assert kept.intensity[4, 0] == pytest.approx(0.45)
    left = cnnpath.solve(grey, (8, 0), (0, 0), threshold=0.4)
    right = cnnpath.solve(grey, (8, 0), (0, 0), threshold=0.5)
    assert (left.steps, right.steps) == (8, 24)  # through the grey gap, or round by column 8
    chip = cnnpath.Mismatch(sigma_j=0.02, sigma_g=0.05, seed=3)
    a = cnnpath.solve(grey, (8, 0), (0, 0), threshold=0.4, mismatch=chip)
    b = cnnpath.solve(grey, (8, 0), (0, 0), threshold=0.4)
    assert a.reached and a.hardware_time != b.hardware_time
    c = cnnpath.compile_map(grey, (0, 0), threshold=0.4, mismatch=chip)
    assert len({e.value for e in c.expanded().elements if e.kind == "R" and e.value < 1e6}) > 100


def test_written_netlist_has_the_compile_header(tmp_path):
    np.save(tmp_path / "m.npy", FREE)
    cli_ok(["compile", str(tmp_path / "m.npy"), "--target", "1,1", "-o", str(tmp_path / "cli.cir")])
    cnnpath.write_netlist(cnnpath.compile_map(tmp_path / "m.npy", TARGET), tmp_path / "api.cir")
    cli_lines = (tmp_path / "cli.cir").read_text().splitlines()
    api_lines = (tmp_path / "api.cir").read_text().splitlines()
    head = list(itertools.takewhile(lambda line: line.startswith("*"), cli_lines[1:]))
    assert head and head[0].startswith("* source map: ")
    assert api_lines[:1 + len(head)] == cli_lines[:1 + len(head)]  # title, then the header
    cli_ok(["simulate", str(tmp_path / "api.cir"), "--crossings", str(tmp_path / "c.npy"), "-q"])
    assert np.load(tmp_path / "c.npy").shape == FREE.shape  # the map's shape, not flat
