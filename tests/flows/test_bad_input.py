"""Every CLI command against the bad inputs of the issues: exit 2, one stderr line, nothing left.

Each row runs the real ``cnnpath`` group (click's own usage errors included) in a fresh
folder holding the inputs below, and checks that the folder holds exactly the inputs after
the run: no output file, no temporary ``.part`` file.
"""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from cnnpath.flows.cli import main

NETLISTS = {
    "rc.cir": "rc\nv1 in 0 pulse(0 1 1n 1n 1n 5n 10n)\nr1 in out 1k\nc1 out 0 1p\n"
              ".tran 0.1n 20n\n.end\n",
    "unknown_letter.cir": "t\nv1 a 0 1\nq1 a b c qmod\n.tran 1n 1u\n.end\n",
    "malformed.cir": "t\nv1 a 0 1\nr1 a 0 1kk2\n.tran 1n 1u\n.end\n",
    "missing_node.cir": "t\nv1 a 0 1\nr1 a 1k\n.tran 1n 1u\n.end\n",
    "unknown_subckt.cir": "t\nv1 a 0 1\nx1 a 0 nosuch\n.tran 1n 1u\n.end\n",
    "unclosed.cir": "t\n.subckt cell a\nr1 a 0 1k\nv1 b 0 1\n.tran 1n 1u\n.end\n",
    "recursive.cir": "t\n.subckt s a\nx1 a s\n.ends\nv1 a 0 1\nx1 a s\n.tran 1n 1u\n.end\n",
    "no_tran.cir": "t\nv1 a 0 1\nr1 a 0 1k\n.end\n",
    "pwl_order.cir": "t\nv1 a 0 pwl(0 0 2n 1 1n 2)\nr1 a 0 1k\n.tran 1n 1u\n.end\n",
    "unknown_func.cir": "t\nv1 a 0 1\nr1 a 0 1k\nb1 a 0 i=foo(v(a))\n.tran 1n 1u\n.end\n",
    "source_loop.cir": "t\nv1 a 0 1\nv2 a 0 2\nr1 a 0 1k\n.tran 1n 1u\n.end\n",
    "nonconv.cir": "t\ni1 0 a 1m\nb1 a 0 i=-sqrt(-v(a))\nc1 a 0 1p\n.tran 1n 10n uic\n.end\n",
    "tran_zero.cir": "t\nv1 a 0 1\nr1 a 0 1k\n.tran 0 1u\n.end\n",
    "binary.cir": "t\n\x00\x01\x02\xff\n.end\n",
    "mos_no_model.cir": "t\nv1 a 0 1\nm1 a a 0 0 nch\n.tran 1n 1u\n.end\n",
    "mos_bad_model.cir": "t\nv1 a 0 1\nm1 a a 0 0 nch\n.model nch\n.tran 1n 1u\n.end\n",
    "mos_bad_value.cir": "t\nv1 a 0 1\nm1 a a 0 0 nch\n.model nch nmos (vto 1)\n"
                         ".tran 1n 1u\n.end\n",
    "mos_unbalanced.cir": "t\nv1 a 0 1\nm1 a a 0 0 nch\n.model nch nmos (vto=1\n"
                          ".tran 1n 1u\n.end\n",
    "mos_level.cir": "t\nv1 a 0 1\nm1 a a 0 0 nch\n.model nch nmos (level=2)\n"
                     ".tran 1n 1u\n.end\n",
    "mos_cap.cir": "t\nv1 a 0 1\nm1 a a 0 0 nch\n.model nch nmos (level=1 cj=1e-4)\n"
                   ".tran 1n 1u\n.end\n",
    "mos_tox.cir": "t\nv1 a 0 1\nm1 a a 0 0 nch\n.model nch nmos (tox=1e-8)\n"
                   ".tran 1n 1u\n.end\n",
    "mos_nodes.cir": "t\nv1 a 0 1\nm1 a a 0 nch\n.model nch nmos\n.tran 1n 1u\n.end\n",
    "mos_negative_w.cir": "t\nv1 a 0 1\nm1 a a 0 0 nch w=-1u\n.model nch nmos\n"
                          ".tran 1n 1u\n.end\n",
    "mos_inst_param.cir": "t\nv1 a 0 1\nm1 a a 0 0 nch ad=1p\n.model nch nmos\n"
                          ".tran 1n 1u\n.end\n",
    "empty.cir": "",
    "save_device.cir": "t\nv1 a 0 1\nr1 a 0 1k\n.save v(a) @r1[i]\n.tran 1n 1u\n.end\n",
    "save_nothing.cir": "t\nv1 a 0 1\nr1 a 0 1k\n.save v(nope) i(r1)\n.tran 1n 1u\n.end\n",
}
TEXT_FILES = {
    "ok.txt": "....\n.##.\n....\n",
    "blocked.txt": "###\n###\n",
    "ragged.txt": "...\n..\n",
    "weird.txt": "..x.\n....\n",
    "movingai.map": "type octile\nheight 2\nwidth 3\nmap\n...\n..\n",
    "map.xyz": "...\n",
    "bad.json": "{not json",
    "wrong.json": '{"a": 1}',
    "notraw.raw": "hello\n",
    "targets_bad.txt": "0,0\n1;2\n",
    "targets_empty.txt": "# nothing\n",
    "badspec.toml": "seed = 1\ncolour = 2\n",
    "gate_level2.mod": "* gate model\n.model g nmos (level=2)\n",
    "gate_nocard.mod": ".model g\n",
    "gate_pmos.mod": ".model g pmos (vto=-0.6)\n",
    "gate_none.mod": "* no card\n",
    "gate_two.mod": ".model g nmos\n.model h nmos\n",
    "gate_element.mod": ".model g nmos\nr1 a 0 1k\n",
    "gate_value.mod": ".model g nmos (vto 1)\n",
    "notoml.toml": "seed = = 1\n",
    "good.toml": "[[maps]]\npath = \"ok.txt\"\npairs = [[0, 0, 0, 3]]\n",
    "sigma200.toml": "[[maps]]\npath = \"ok.txt\"\npairs = [[0, 0, 0, 3]]\n"
                     "[grid]\nsigma_j = [0, 2]\n",
    # a negative resistor across the capacitor: v(b) grows as exp(t / 0.5 ns) until it
    # leaves floating point's range
    "unstable.cir": "t\nv1 a 0 pulse(0 1 1n 1n 1n 5n 10n)\nr1 a b 1k\nr2 b 0 -500\n"
                    "c1 b 0 1p\n.tran 0.1n 10u\n.end\n",
}
RAWFILE = (b"Title: t\nDate: Wed Dec 23 16:14:01  2026\nPlotname: Transient Analysis\n"
           b"Flags: real\nNo. Variables: 2\nNo. Points: 2\nVariables:\n\t0\ttime\ttime\n"
           b"\t1\tv(a)\tvoltage\nBinary:\n" + np.arange(4.0).astype("<f8").tobytes())


def make_inputs(folder):
    for name, text in {**NETLISTS, **TEXT_FILES}.items():
        (folder / name).write_bytes(text.encode("latin-1"))
    (folder / "run.raw").write_bytes(RAWFILE)
    (folder / "empty.png").write_bytes(b"")
    (folder / "corrupt.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"garbage" * 8)
    Image.new("L", (3, 2), 0).save(folder / "black.png")
    np.save(folder / "cube.npy", np.ones((2, 2, 2)))
    np.save(folder / "nan.npy", np.array([[1.0, np.nan]]))
    np.save(folder / "flat.npy", np.array([1e-9, np.nan]))  # crossings of a netlist, not a map
    np.save(folder / "cost_shape.npy", np.zeros((4, 3)))  # ok.txt is 3x4
    np.save(folder / "cost_high.npy", np.full((3, 4), 1.5))
    np.save(folder / "cost_negative.npy", np.full((3, 4), -0.25))
    np.save(folder / "cost_nan.npy", np.full((3, 4), np.nan))
    np.save(folder / "cost_one.npy", np.ones((3, 4)))
    (folder / "adir").mkdir()


M = ["ok.txt"]  # a 3x4 map, obstacles at (1,1) and (1,2)
OUT = ["-o", "out.cir"]

# (id, argv, a word the message must contain)
CASES = [
    # ---- usage errors from click, for several commands
    ("no-command", ["nosuch"], "No such command"),
    ("top-unknown-option", ["--bogus"], "--bogus"),
    ("simulate-missing-arg", ["simulate"], "NETLIST"),
    ("simulate-unknown-option", ["simulate", "rc.cir", "-o", "o.raw", "--bogus"], "--bogus"),
    ("simulate-missing-output", ["simulate", "rc.cir"], "--output"),
    ("simulate-bad-max-wall", ["simulate", "rc.cir", "-o", "o.raw", "--max-wall", "x"], "--max-wall"),
    ("simulate-bad-max-steps", ["simulate", "rc.cir", "-o", "o.raw", "--max-steps", "1.5"], "--max-steps"),
    ("simulate-dir-netlist", ["simulate", "adir", "-o", "o.raw"], "directory"),
    ("simulate-dir-output", ["simulate", "rc.cir", "-o", "adir"], "directory"),
    # ---- simulate: issue 2's bad netlists
    *[(f"simulate-{Path(n).stem}", ["simulate", n, "-o", "o.raw", "--stats", "s.json"], word)
      for n, word in [("unknown_letter.cir", "unknown_letter.cir:3: unknown element type 'q'"),
                      ("malformed.cir", "malformed.cir:3: malformed number"),
                      ("missing_node.cir", "missing_node.cir:3:"),
                      ("unknown_subckt.cir", "unknown_subckt.cir:3:"),
                      ("unclosed.cir", "unclosed.cir:2: unclosed .subckt"),
                      ("recursive.cir", "recursive"),
                      ("no_tran.cir", ".tran"),
                      ("pwl_order.cir", "pwl_order.cir:2:"),
                      ("unknown_func.cir", "unknown_func.cir:4: unknown function"),
                      ("source_loop.cir", "loop of voltage sources"),
                      ("nonconv.cir", "timestep too small"),
                      ("tran_zero.cir", "TSTEP"),
                      ("binary.cir", "binary.cir:2:"),
                      ("mos_no_model.cir", "mos_no_model.cir:3: m1: unknown model 'nch'"),
                      ("mos_bad_model.cir", "mos_bad_model.cir:4: .model needs a name and a type"),
                      ("mos_bad_value.cir", "mos_bad_value.cir:4: expected name=value"),
                      ("mos_unbalanced.cir", "mos_unbalanced.cir:4: .model nch: unbalanced"),
                      ("mos_level.cir", "mos_level.cir:4: .model nch: LEVEL=2 is not supported"),
                      ("mos_cap.cir", "mos_cap.cir:4: .model nch: CJ=0.0001 is not supported"),
                      ("mos_tox.cir", "mos_tox.cir:4: .model nch: TOX=1e-08 is not supported"),
                      ("mos_nodes.cir", "mos_nodes.cir:3: m1: expected 4 nodes"),
                      ("mos_negative_w.cir", "mos_negative_w.cir:3: m1: W and M must be "),
                      ("mos_inst_param.cir", "mos_inst_param.cir:3: m1: instance parameter AD"),
                      ("empty.cir", ".tran"),
                      ("absent.cir", "absent.cir")]],
    ("simulate-rawfile", ["simulate", "run.raw", "-o", "o.raw"], "run.raw: not a SPICE netlist"),
    ("simulate-unstable", ["simulate", "unstable.cir", "-o", "o.raw", "--crossings", "c.npy"],
     "the solution diverged"),
    ("simulate-no-output-folder", ["simulate", "rc.cir", "-o", "nodir/o.raw"], "nodir"),
    ("simulate-no-stats-folder", ["simulate", "rc.cir", "-o", "o.raw", "--stats", "nodir/s.json"],
     "nodir"),
    ("simulate-max-steps", ["simulate", "rc.cir", "-o", "o.raw", "--max-steps", "5"], "--max-steps"),
    ("simulate-max-wall", ["simulate", "rc.cir", "-o", "o.raw", "--max-wall", "0"], "--max-wall"),
    # ---- simulate: outputs that fit (issue 16)
    ("simulate-save-device", ["simulate", "save_device.cir", "-o", "o.raw"], "@r1[i]"),
    ("simulate-save-nothing", ["simulate", "save_nothing.cir", "-o", "o.raw"], "no vector"),
    ("simulate-save-glob-nothing", ["simulate", "rc.cir", "-o", "o.raw", "--save", "v(in)",
                                    "--save", "v(n500_*)"], "v(n500_*)"),
    ("simulate-save-no-output", ["simulate", "rc.cir", "--crossings", "c.npy", "--save", "v(in)"],
     "--output"),
    ("simulate-level-alone", ["simulate", "rc.cir", "-o", "o.raw", "--level", "1"], "--crossings"),
    ("simulate-bad-level", ["simulate", "rc.cir", "--crossings", "c.npy", "--level", "x"],
     "--level"),
    ("simulate-crossings-dir", ["simulate", "rc.cir", "--crossings", "adir"], "directory"),
    ("simulate-crossings-no-folder", ["simulate", "rc.cir", "-o", "o.raw", "--crossings",
                                      "nodir/c.npy"], "nodir"),
    ("simulate-crossings-max-steps", ["simulate", "rc.cir", "-o", "o.raw", "--crossings", "c.npy",
                                      "--max-steps", "5"], "--max-steps"),
    # ---- compile: issue 3's bad maps and targets
    ("compile-missing-target", ["compile", *M, *OUT], "--target"),
    ("compile-absent", ["compile", "absent.png", "--target", "0,0", *OUT], "no such file"),
    ("compile-empty-image", ["compile", "empty.png", "--target", "0,0", *OUT], "empty.png"),
    ("compile-corrupt-image", ["compile", "corrupt.png", "--target", "0,0", *OUT], "corrupt.png"),
    ("compile-unknown-format", ["compile", "map.xyz", "--target", "0,0", *OUT], "unknown map format"),
    ("compile-ragged", ["compile", "ragged.txt", "--target", "0,0", *OUT], "ragged.txt:2:"),
    ("compile-unknown-char", ["compile", "weird.txt", "--target", "0,0", *OUT], "weird.txt:1:"),
    ("compile-movingai-size", ["compile", "movingai.map", "--target", "0,0", *OUT], "movingai.map"),
    ("compile-no-free-cell", ["compile", "blocked.txt", "--target", "0,0", *OUT], "no free cell"),
    ("compile-black-image", ["compile", "black.png", "--target", "0,0", *OUT], "no free cell"),
    ("compile-3d-npy", ["compile", "cube.npy", "--target", "0,0", *OUT], "2-D"),
    ("compile-nan-npy", ["compile", "nan.npy", "--target", "0,0", *OUT], "non-finite"),
    ("compile-target-outside", ["compile", *M, "--target", "9,9", *OUT], "outside"),
    ("compile-target-negative", ["compile", *M, "--target", "-1,0", *OUT], "outside"),
    ("compile-target-obstacle", ["compile", *M, "--target", "1,1", *OUT], "obstacle"),
    ("compile-target-malformed", ["compile", *M, "--target", "1,x", *OUT], "malformed"),
    ("compile-bad-params-json", ["compile", *M, "--target", "0,0", "--params", "bad.json", *OUT],
     "bad.json:1:"),
    ("compile-wrong-params", ["compile", *M, "--target", "0,0", "--params", "wrong.json", *OUT],
     "wrong.json"),
    ("compile-bad-tstep", ["compile", *M, "--target", "0,0", "--tstep", "0", *OUT], "tstep"),
    ("compile-bad-tstop", ["compile", *M, "--target", "0,0", "--tstop", "-1", *OUT], "tstop"),
    ("compile-bad-value", ["compile", *M, "--target", "0,0", "--ron", "4x0k", *OUT], "--ron"),
    ("compile-bad-neighbours", ["compile", *M, "--target", "0,0", "--neighbours", "6", *OUT],
     "--neighbours"),
    ("compile-bad-diag-ron", ["compile", *M, "--target", "0,0", "--neighbours", "8",
                              "--diag-ron", "-1k", *OUT], "diag_ron"),
    ("compile-no-output-folder", ["compile", *M, "--target", "0,0", "-o", "nodir/o.cir"], "nodir"),
    # ---- terrain cost maps (issue 18)
    *[(f"{cmd}-cost-{name}", [cmd, *M, *args, "--cost", f, *out], word)
      for cmd, args, out in [("compile", ["--target", "0,0"], OUT),
                             ("solve", ["--start", "0,0", "--target", "0,3"],
                              ["--json", "s.json", "--png", "s.png"])]
      for name, f, word in [("shape", "cost_shape.npy", "cost map is 4x3, the map is 3x4"),
                            ("high", "cost_high.npy", "must lie in [0, 1]"),
                            ("negative", "cost_negative.npy", "must lie in [0, 1]"),
                            ("nan", "cost_nan.npy", "must lie in [0, 1]"),
                            ("3d", "cube.npy", "cost map is 2x2x2"),
                            ("absent", "absent.npy", "no such file"),
                            ("text", "ok.txt", "unknown format"),
                            ("corrupt", "corrupt.png", "corrupt.png")]],
    # ---- compile and solve with MOS gates (issue 18): --model FILE, --vgate
    *[(f"compile-gate-{Path(n).stem}", ["compile", *M, "--target", "0,0", "--gates", "mos",
                                        "--model", n, *OUT], word)
      for n, word in [("absent.mod", "absent.mod: cannot read the gate model"),
                      ("gate_level2.mod", "gate_level2.mod:2: .model g: LEVEL=2 is not supported"),
                      ("gate_nocard.mod", "gate_nocard.mod:1: .model needs a name and a type"),
                      ("gate_value.mod", "gate_value.mod:1: expected name=value"),
                      ("gate_pmos.mod", "gate_pmos.mod:1: .model g: the pass gates need an NMOS"),
                      ("gate_none.mod", "gate_none.mod: expected one .model card, found 0"),
                      ("gate_two.mod", "gate_two.mod: expected one .model card, found 2"),
                      ("gate_element.mod", "gate_element.mod: a gate model file holds .model"),
                      ("adir", "adir")]],
    ("compile-gate-kind", ["compile", *M, "--target", "0,0", "--gates", "fet", *OUT], "--gates"),
    ("compile-vgate-without-mos", ["compile", *M, "--target", "0,0", "--vgate", "3", *OUT],
     "--vgate and --model need --gates mos"),
    ("compile-model-without-mos", ["compile", *M, "--target", "0,0", "--model",
                                   "gate_pmos.mod", *OUT], "--vgate and --model need --gates mos"),
    ("compile-vgate-low", ["compile", *M, "--target", "0,0", "--gates", "mos", "--vgate", "1",
                           *OUT], "does not turn the gates on at V_L"),
    ("compile-vgate-malformed", ["compile", *M, "--target", "0,0", "--gates", "mos", "--vgate",
                                 "high", *OUT], "--vgate"),
    ("speed-gates-reference", ["speed", "--ib", "21u", "--gates", "mos", "--reference"],
     "not with --reference"),
    ("speed-gate-pmos", ["speed", "--ib", "21u", "--gates", "mos", "--model", "gate_pmos.mod"],
     "gate_pmos.mod:1:"),
    ("solve-gate-pmos", ["solve", *M, "--start", "0,0", "--target", "0,3", "--gates", "mos",
                         "--model", "gate_pmos.mod"], "gate_pmos.mod:1: .model g: the pass gates"),
    ("solve-vgate-low", ["solve", *M, "--start", "0,0", "--target", "0,3", "--gates", "mos",
                         "--vgate", "2.5"], "does not turn the gates on at V_H"),
    # ---- speed and calibrate (issue 4)
    ("speed-malformed-ib", ["speed", "--ib", "abc"], "--ib"),
    ("speed-empty-ib", ["speed", "--ib", ","], "--ib"),
    ("speed-not-bistable", ["speed", "--ib", "40u"], "bistable"),
    ("speed-bad-tstep", ["speed", "--tstep", "0"], "--tstep"),
    ("speed-bad-method", ["speed", "--method", "euler"], "--method"),
    ("speed-absent-params", ["speed", "--params", "absent.json"], "absent.json"),
    ("speed-no-json-folder", ["speed", "--ib", "21u", "--reference", "--json", "nodir/s.json"],
     "nodir"),
    ("calibrate-unknown-option", ["calibrate", "--bogus"], "--bogus"),
    ("calibrate-no-output-folder", ["calibrate", "-o", "nodir/p.json"], "nodir"),
    ("calibrate-dir-output", ["calibrate", "-o", "adir"], "directory"),
    # ---- solve, estimate, demo (issue 5)
    ("sweep-unknown-key", ["sweep", "run", "badspec.toml", "-o", "r.sqlite"], "colour"),
    ("sweep-not-toml", ["sweep", "run", "notoml.toml", "-o", "r.sqlite"], "TOML"),
    ("sweep-missing-spec", ["sweep", "run", "nosuch.toml", "-o", "r.sqlite"], "nosuch.toml"),
    ("sweep-scheduler-refused", ["sweep", "run", "good.toml", "-o", "r.sqlite", "--scheduler",
                                 "tcp://127.0.0.1:1"], "cannot reach the Dask scheduler"),
    ("sweep-scheduler-malformed", ["sweep", "run", "good.toml", "-o", "r.sqlite",
                                   "--scheduler", "notaurl"], "not a scheduler address"),
    ("sweep-sigma-percent", ["sweep", "run", "sigma200.toml", "-o", "r.sqlite"],
     "grid.sigma_j = 2 is a spread of 200 %: give 0.02 for 2 %"),
    ("solve-mismatch-percent", ["solve", *M, "--start", "0,0", "--target", "0,3",
                                "--mismatch", "sigma_g=5"], "sigma_g = 5 is a spread of 500 %"),
    ("sweep-report-missing", ["sweep", "report", "nosuch.sqlite"], "no such results file"),
    ("sweep-report-not-db", ["sweep", "report", "notraw.raw"], "not a sweep results file"),
    ("bench-missing-scen", ["bench", "run", "nosuch.scen", "-o", "r.sqlite"], "nosuch.scen"),
    ("bench-not-scen", ["bench", "run", "ok.txt", "-o", "r.sqlite"], "version 1"),
    ("bench-report-missing", ["bench", "report", "nosuch.sqlite"], "no such results file"),
    ("bench-report-not-db", ["bench", "report", "notraw.raw"], "not a bench results file"),
    ("solve-no-target", ["solve", *M, "--start", "0,0"], "--target"),
    ("solve-missing-start", ["solve", *M, "--target", "0,0"], "--start"),
    ("solve-start-outside", ["solve", *M, "--start", "5,0", "--target", "0,0"], "outside"),
    ("solve-target-outside", ["solve", *M, "--start", "0,0", "--target", "0,9"], "outside"),
    ("solve-start-obstacle", ["solve", *M, "--start", "1,1", "--target", "0,0"], "obstacle"),
    ("solve-target-obstacle", ["solve", *M, "--start", "0,0", "--target", "1,2"], "obstacle"),
    ("solve-malformed-start", ["solve", *M, "--start", "0", "--target", "0,0"], "malformed"),
    ("solve-malformed-target", ["solve", *M, "--start", "0,0", "--target", "0,0,1"], "malformed"),
    ("solve-empty-map", ["solve", "empty.png", "--start", "0,0", "--target", "0,0"], "empty.png"),
    ("solve-no-free-cell", ["solve", "blocked.txt", "--start", "0,0", "--target", "0,1"],
     "no free cell"),
    ("solve-maps-no-match", ["solve", *M, "--start", "0,0", "--target", "0,3", "--maps",
                             "nomatch*.png"], "matches no file"),
    ("solve-targets-absent", ["solve", *M, "--start", "0,0", "--targets", "absent.txt"],
     "absent.txt"),
    ("solve-targets-malformed", ["solve", *M, "--start", "0,0", "--targets", "targets_bad.txt"],
     "targets_bad.txt:2:"),
    ("solve-targets-empty", ["solve", *M, "--start", "0,0", "--targets", "targets_empty.txt"],
     "no target"),
    ("solve-bad-mode", ["solve", *M, "--start", "0,0", "--target", "0,3", "--mode", "x"], "--mode"),
    ("solve-bad-neighbours", ["solve", *M, "--start", "0,0", "--target", "0,3",
                              "--neighbours", "5"], "--neighbours"),
    ("solve-bad-scan", ["solve", *M, "--start", "0,0", "--target", "0,3", "--scan-period", "0"],
     "scan period"),
    ("solve-not-bistable", ["solve", *M, "--start", "0,0", "--target", "0,3", "--ib", "40u"],
     "bistable"),
    ("solve-no-json-folder", ["solve", *M, "--start", "0,0", "--target", "0,0", "--json",
                              "nodir/s.json"], "nodir"),
    ("estimate-neither", ["estimate"], "--steps"),
    ("estimate-both", ["estimate", "--steps", "3", "--array", "2x2"], "--steps"),
    ("estimate-negative-steps", ["estimate", "--steps", "-1"], "--steps"),
    ("estimate-bad-steps", ["estimate", "--steps", "x"], "--steps"),
    ("estimate-zero-array", ["estimate", "--array", "0x3"], "--array"),
    ("estimate-malformed-array", ["estimate", "--array", "axb"], "--array"),
    ("estimate-zero-tp", ["estimate", "--steps", "10", "--tp", "0"], "--tp"),
    ("estimate-negative-tp", ["estimate", "--steps", "10", "--tp", "-1n"], "--tp"),
    ("estimate-tp-unit", ["estimate", "--steps", "140", "--tp", "16.92"], "did you mean 16.92n"),
    ("estimate-tp-tiny", ["estimate", "--steps", "140", "--tp", "1e-15"], "1 ps .. 1 ms"),
    ("estimate-bad-params", ["estimate", "--steps", "10", "--params", "bad.json"], "bad.json:1:"),
    ("estimate-no-json-folder", ["estimate", "--steps", "10", "--json", "nodir/e.json"], "nodir"),
    ("demo-extra-argument", ["demo", "extra"], "extra"),
    # ---- plot and animate (issue 6)
    ("plot-no-subcommand-option", ["plot", "--bogus"], "--bogus"),
    ("plot-frames-absent", ["plot", "frames", "absent.raw", "-o", "f.png"], "absent.raw"),
    ("plot-frames-not-raw", ["plot", "frames", "notraw.raw", "-o", "f.png"], "rawfile"),
    ("plot-frames-netlist", ["plot", "frames", "rc.cir", "-o", "f.png"], "rawfile"),
    ("plot-frames-cols", ["plot", "frames", "notraw.raw", "-o", "f.png", "--cols", "0"], "--cols"),
    ("plot-cell-no-folder", ["plot", "cell", "-o", "nodir/c.png"], "nodir"),
    ("plot-cell-bad-format", ["plot", "cell", "-o", "c.xyz"], "c.xyz"),
    ("plot-cell-bad-params", ["plot", "cell", "-o", "c.png", "--params", "bad.json"], "bad.json:1:"),
    ("plot-speed-absent", ["plot", "speed", "--json", "absent.json", "-o", "s.png"], "absent.json"),
    ("plot-speed-bad-json", ["plot", "speed", "--json", "bad.json", "-o", "s.png"], "bad.json:1:"),
    ("plot-speed-wrong-json", ["plot", "speed", "--json", "wrong.json", "-o", "s.png"], "points"),
    ("plot-transitions-cells", ["plot", "transitions", "--cells", "1", "-o", "t.png"], "--cells"),
    ("plot-transitions-bistable", ["plot", "transitions", "--ib", "40u", "-o", "t.png"], "bistable"),
    ("plot-paths-start-obstacle", ["plot", "paths", *M, "--target", "0,0", "--start", "1,1",
                                   "-o", "p.png"], "obstacle"),
    ("plot-paths-target-outside", ["plot", "paths", *M, "--target", "9,9", "--start", "0,0",
                                   "-o", "p.png"], "outside"),
    ("plot-paths-malformed", ["plot", "paths", *M, "--target", "0", "--start", "0,0",
                              "-o", "p.png"], "malformed"),
    ("plot-crossings-absent", ["plot", "crossings", "absent.npy", "-o", "p.png"], "absent.npy"),
    ("plot-crossings-not-npy", ["plot", "crossings", "notraw.raw", "-o", "p.png"],
     "not a crossings file"),
    ("plot-crossings-cube", ["plot", "crossings", "cube.npy", "-o", "p.png"], "not a crossings"),
    ("plot-crossings-flat", ["plot", "crossings", "flat.npy", "-o", "p.png"], "no map shape"),
    ("plot-crossings-map", ["plot", "crossings", "nan.npy", "--map", "ok.txt", "-o", "p.png"],
     "map is 3x4"),
    ("animate-crossings-flat", ["animate", "crossings", "flat.npy", "-o", "a.gif"], "no map"),
    ("animate-crossings-every", ["animate", "crossings", "nan.npy", "--every", "0", "-o",
                                 "a.gif"], "--every"),
    ("animate-crossings-map", ["animate", "crossings", "nan.npy", "--map", "ok.txt", "-o",
                               "a.gif"], "map is 3x4"),
    ("animate-wave-not-raw", ["animate", "wave", "notraw.raw", "-o", "a.gif"], "--target"),
    ("animate-wave-obstacle", ["animate", "wave", *M, "--target", "1,1", "-o", "a.gif"], "obstacle"),
    ("animate-wave-every", ["animate", "wave", *M, "--target", "0,0", "--every", "0", "-o",
                            "a.gif"], "--every"),
    ("animate-wave-frame-ms", ["animate", "wave", *M, "--target", "0,0", "--frame-ms", "1", "-o",
                               "a.gif"], "--frame-ms"),
    ("animate-solve-obstacle", ["animate", "solve", *M, "--start", "1,1", "--target", "0,0",
                                "-o", "a.gif"], "obstacle"),
    ("animate-solve-absent", ["animate", "solve", "absent.png", "--start", "0,0", "--target",
                              "0,0", "-o", "a.gif"], "absent.png"),
]


def listing(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.fixture
def inputs(tmp_path, monkeypatch):
    make_inputs(tmp_path)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def command_exists(argv):
    """False when the command (or subcommand) of ``argv`` is not registered."""
    group = main
    for word in argv:
        if not hasattr(group, "commands") or word.startswith("-"):
            return True
        if word not in group.commands:
            return argv[0] == "nosuch"
        group = group.commands[word]
    return True


@pytest.mark.parametrize("argv, word", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_exit_2_one_line_nothing_left(inputs, argv, word):
    assert command_exists(argv), f"cnnpath {argv[0]} is not registered"
    before = listing(inputs)
    r = CliRunner().invoke(main, argv, prog_name="cnnpath")
    assert r.exit_code == 2, (r.stdout, r.stderr, r.exception)
    assert isinstance(r.exception, SystemExit), r.exception  # no escaped exception
    assert r.stderr.count("\n") == 1 and r.stderr.endswith("\n"), r.stderr
    assert r.stderr.startswith("cnnpath: error: "), r.stderr
    assert "Traceback" not in r.stdout + r.stderr
    assert word in r.stderr, r.stderr
    assert listing(inputs) == before  # no output, no temporary file


def test_usage_error_names_the_command_and_its_help(inputs):
    r = CliRunner().invoke(main, ["compile", *M, "--target", "0,0", "-o", "o.cir", "--tstop", "x"],
                           prog_name="cnnpath")
    assert r.stderr == ("cnnpath: error: compile: Invalid value for '--tstop': malformed number "
                        "'x' (try 'cnnpath compile --help')\n")


@pytest.mark.parametrize("argv", [["--help"], ["simulate", "--help"], ["plot", "-h"]])
def test_help_is_untouched(argv):
    r = CliRunner().invoke(main, argv, prog_name="cnnpath")
    assert r.exit_code == 0 and r.stderr == ""
    assert r.stdout.startswith("Usage: cnnpath") and r.stdout.count("\n") > 5


def test_version_and_bare_group():
    r = CliRunner().invoke(main, ["--version"], prog_name="cnnpath")
    assert r.exit_code == 0 and "version" in r.stdout
    r = CliRunner().invoke(main, [], prog_name="cnnpath")
    assert r.exit_code == 2 and "Usage: cnnpath" in r.stdout + r.stderr  # click shows help


def test_limit_refusal_is_a_bad_input_row(inputs, monkeypatch):
    monkeypatch.setenv("CNNPATH_MAX_MEMORY", "1k")
    r = CliRunner().invoke(main, ["simulate", "rc.cir", "-o", "o.raw"], prog_name="cnnpath")
    assert r.exit_code == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "memory" in r.stderr and "CNNPATH_MAX_MEMORY" in r.stderr
    assert not (inputs / "o.raw").exists()


@pytest.mark.parametrize("argv", [["simulate", "malformed.cir", "-o", "o.raw"],
                                  ["simulate", "rc.cir", "--bogus", "-o", "o.raw"]])
def test_real_process_one_line(inputs, argv):
    """Through the console script: the process's own stderr, not click's test runner."""
    exe = Path(sys.executable).with_name("cnnpath")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "cnnpath.flows.cli"]
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    p = subprocess.run(cmd + argv, capture_output=True, text=True, timeout=120, env=env)
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and p.stderr.startswith("cnnpath: error: "), p.stderr
    assert not (inputs / "o.raw").exists()


def leaf_commands(group=main, prefix=()):
    for name, cmd in group.commands.items():
        if hasattr(cmd, "commands"):
            yield from leaf_commands(cmd, prefix + (name,))
        else:
            yield prefix + (name,)


def test_every_command_has_a_row():
    covered = {tuple(argv[:len(leaf)]) for _, argv, _ in CASES for leaf in leaf_commands()}
    missing = [" ".join(leaf) for leaf in leaf_commands() if leaf not in covered]
    assert not missing, f"no bad-input row for: {missing}"


def test_unreachable_scheduler_fails_fast(inputs):
    """Nothing listening: one line within seconds, not Dask's connect timeout."""
    import time

    t0 = time.perf_counter()
    r = CliRunner().invoke(main, ["sweep", "run", "good.toml", "-o", "r.sqlite", "--scheduler",
                                  "tcp://127.0.0.1:1"], prog_name="cnnpath")
    assert r.exit_code == 2 and time.perf_counter() - t0 < 10
    assert not (inputs / "r.sqlite").exists()

