"""Eq. (5) and (6): the paper's numbers, the default t_p, and the CLI."""

import json

import pytest
from click.testing import CliRunner

from cnnpath.flows.cli import main as cli
from cnnpath.flows.estimate import default_tp, eq5, eq6

TP = 16.92e-9


def test_paper_numbers():
    assert eq5(140, TP) == pytest.approx(164.63e-6, abs=0.005e-6)
    # the paper prints 465.21 us; the formula gives 465.2154 us (the paper truncates)
    assert eq5(235, TP) == pytest.approx(465.2154e-6, abs=0.00005e-6)
    assert eq6(80, 80, TP) == pytest.approx(86.60e-3, abs=0.005e-3)
    assert eq5(0, TP) == 0.0 and eq5(1, TP) == 0.0 and eq5(2, TP) == TP


def test_default_tp_is_the_calibrated_model_at_ib():
    tp21 = default_tp(21e-6)
    assert tp21 == pytest.approx(TP, rel=0.02)  # calibrated to Table 1
    assert default_tp(23e-6) < tp21 < default_tp(19e-6)  # faster at higher bias


@pytest.mark.parametrize("args, key, value, text", [
    (["--steps", "140"], "T_S", 164.63e-6, "164.63 us"),
    (["--steps", "235"], "T_S", 465.2154e-6, "465.22 us"),
    (["--array", "80x80"], "T_S_max", 86.60e-3, "86.60 ms"),
])
def test_cli(args, key, value, text, tmp_path):
    r = CliRunner().invoke(cli, ["estimate", *args, "--tp", "16.92n"])
    assert r.exit_code == 0 and text in r.output
    out = tmp_path / "e.json"
    r = CliRunner().invoke(cli, ["estimate", *args, "--tp", "16.92n", "--json", str(out)])
    assert json.loads(out.read_text())[key] == pytest.approx(value, abs=0.005 * value / 100)
    r = CliRunner().invoke(cli, ["estimate", *args, "--tp", "16.92n", "--json", "-"])
    assert json.loads(r.output)[key] == pytest.approx(value, rel=1e-4)


def test_cli_default_tp_follows_ib():
    r21 = json.loads(CliRunner().invoke(cli, ["estimate", "--steps", "140", "--json", "-"]).output)
    r23 = json.loads(CliRunner().invoke(cli, ["estimate", "--steps", "140", "--ib", "23u",
                                              "--json", "-"]).output)
    assert r21["tp"] == pytest.approx(default_tp(21e-6)) and r23["T_S"] < r21["T_S"]


@pytest.mark.parametrize("args, message", [
    ([], "exactly one of"),
    (["--steps", "3", "--array", "2x2"], "exactly one of"),
    (["--array", "80by80"], "malformed --array"),
    (["--array", "0x5"], "malformed --array"),
    (["--steps", "-1"], "must not be negative"),
    (["--steps", "5", "--tp", "0"], "must be positive"),
])
def test_cli_bad_input(args, message):
    r = CliRunner().invoke(cli, ["estimate", *args])
    assert r.exit_code == 2 and message in r.stderr and len(r.stderr.splitlines()) == 1
