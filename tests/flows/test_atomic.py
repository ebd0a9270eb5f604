"""Outputs are written to a temporary file beside the target and renamed when complete.

A failed or interrupted write leaves no file or the previous one, and no temporary file;
a folder that cannot take the file is a one-line error, not a traceback.
"""

import os

import numpy as np
import pytest
from click.testing import CliRunner

import cnnpath.netlist.fileio as fileio
from cnnpath.flows.cli import main
from cnnpath.mna import RawWriter, read_raw
from cnnpath.netlist.errors import CnnpathError
from cnnpath.netlist.fileio import atomic_output, check_writable, write_text_atomic

MAP = "....\n.#..\n....\n"


def names(folder):
    return sorted(os.listdir(folder))


@pytest.mark.parametrize("exc", [RuntimeError, KeyboardInterrupt])
def test_failed_write_keeps_the_previous_file(tmp_path, exc):
    target = tmp_path / "out.txt"
    target.write_text("previous")
    with pytest.raises(exc):
        with atomic_output(target) as f:
            f.write("half of the new")
            raise exc()
    assert target.read_text() == "previous" and names(tmp_path) == ["out.txt"]


def test_failed_first_write_leaves_nothing(tmp_path):
    with pytest.raises(ValueError):
        with atomic_output(tmp_path / "out.txt") as f:
            f.write("x")
            raise ValueError
    assert names(tmp_path) == []


def test_complete_write_replaces_with_umask_permissions(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("previous")
    write_text_atomic(target, "new")
    mask = os.umask(0)
    os.umask(mask)
    assert target.read_text() == "new" and names(tmp_path) == ["out.txt"]
    assert target.stat().st_mode & 0o777 == 0o666 & ~mask


def test_missing_folder_is_a_clean_error(tmp_path):
    with pytest.raises(CnnpathError, match=r"nodir/out.txt: cannot write"):
        write_text_atomic(tmp_path / "nodir" / "out.txt", "x")
    with pytest.raises(CnnpathError, match="no such directory"):
        check_writable(tmp_path / "nodir" / "out.txt")
    with pytest.raises(CnnpathError, match="is a directory"):
        check_writable(tmp_path)


def test_failed_rename_is_a_clean_error_and_removes_the_temporary(tmp_path, monkeypatch):
    target = tmp_path / "out.txt"
    target.write_text("previous")

    def refuse(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(fileio.os, "replace", refuse)
    with pytest.raises(CnnpathError, match="No space left on device"):
        write_text_atomic(target, "new")
    assert target.read_text() == "previous" and names(tmp_path) == ["out.txt"]


def test_rawwriter_abort_and_partial(tmp_path):
    target = tmp_path / "w.raw"
    target.write_bytes(b"previous")
    w = RawWriter(target, "t", ["time", "v(a)"], ["time", "voltage"])
    w.add_block(np.array([[0.0, 1.0], [1e-9, 2.0]]))
    assert len(names(tmp_path)) == 2  # the temporary beside the target
    w.abort()
    assert target.read_bytes() == b"previous" and names(tmp_path) == ["w.raw"]
    w = RawWriter(target, "t", ["time", "v(a)"], ["time", "voltage"], ascii=True)
    w.add_block(np.array([[0.0, 1.0], [1e-9, 2.0]]))
    w.close(partial="failed")
    n, data, header = read_raw(target)
    assert header["Title"] == "t  [PARTIAL: failed]" and data.tolist() == [[0.0, 1.0], [1e-9, 2.0]]
    assert names(tmp_path) == ["w.raw"]


@pytest.fixture
def folder(tmp_path, monkeypatch):
    (tmp_path / "map.txt").write_text(MAP)
    (tmp_path / "rc.cir").write_text("rc\nv1 in 0 pulse(0 1 1n 1n 1n 5n 10n)\nr1 in out 1k\n"
                                     "c1 out 0 1p\n.tran 0.1n 20n\n.end\n")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def run(*argv):
    return CliRunner().invoke(main, list(argv), prog_name="cnnpath")


def test_compile_failing_mid_netlist_keeps_the_previous_netlist(folder, monkeypatch):
    import cnnpath.flows.cmd_compile as cmd

    def half(mapdata, spec, out):
        out.write("* half a netlist\n")
        raise CnnpathError("disk trouble")

    (folder / "out.cir").write_text("previous")
    monkeypatch.setattr(cmd, "write_netlist", half)
    r = run("compile", "map.txt", "--target", "0,0", "-o", "out.cir")
    assert r.exit_code == 2 and "disk trouble" in r.stderr
    assert (folder / "out.cir").read_text() == "previous"
    assert names(folder) == ["map.txt", "out.cir", "rc.cir"]


def test_simulate_failure_keeps_the_previous_rawfile(folder):
    (folder / "out.raw").write_bytes(b"previous")
    r = run("simulate", "rc.cir", "-o", "out.raw", "--max-steps", "5", "-q")
    assert r.exit_code == 2
    assert (folder / "out.raw").read_bytes() == b"previous"
    assert names(folder) == ["map.txt", "out.raw", "rc.cir"]


def test_picture_failing_mid_save_keeps_the_previous_picture(folder, monkeypatch):
    from matplotlib.figure import Figure

    def broken(self, f, **kw):
        f.write(b"\x89PNG half")
        raise OSError(28, "No space left on device")  # the disk filled up mid-picture

    (folder / "cell.png").write_bytes(b"previous")
    monkeypatch.setattr(Figure, "savefig", broken)
    r = run("plot", "cell", "-o", "cell.png")
    assert r.exit_code == 2 and r.stderr.count("\n") == 1, r.stderr
    assert (folder / "cell.png").read_bytes() == b"previous"
    assert names(folder) == ["cell.png", "map.txt", "rc.cir"]


def test_json_output_is_complete_or_absent(folder, monkeypatch):
    r = run("estimate", "--steps", "140", "--tp", "16.92n", "--json", "e.json")
    assert r.exit_code == 0 and (folder / "e.json").read_text().endswith("}\n")
    before = (folder / "e.json").read_text()
    monkeypatch.setattr(fileio.os, "replace", lambda a, b: (_ for _ in ()).throw(OSError(5, "EIO")))
    r = run("estimate", "--steps", "235", "--tp", "16.92n", "--json", "e.json")
    assert r.exit_code == 2 and "e.json: cannot write" in r.stderr
    assert (folder / "e.json").read_text() == before
    assert names(folder) == ["e.json", "map.txt", "rc.cir"]
