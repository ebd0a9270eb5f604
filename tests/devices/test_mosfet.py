"""Level-1 MOSFETs: live cross-checks against ngspice 39, exact derivatives, the netlist forms.

The live cases compare point for point: the same accepted time points, every branch current
within 1e-6 of the largest current of the run, every node voltage within 1 nV.
"""

import warnings

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from reference.regenerate import MOS_MODELS, mos_ring
from waveforms import Waves, compare, run_ngspice

from cnnpath.devices.mosfet import MosGroup, fetlim, limvds, pnjlim
from cnnpath.flows.cli import main
from cnnpath.mna import Simulator
from cnnpath.netlist.errors import CnnpathWarning, NetlistError
from cnnpath.netlist.flatten import flatten
from cnnpath.netlist.reader import read_file, read_text
from cnnpath.netlist.writer import write_text

NMOS, PMOS = MOS_MODELS

RAMPS = {
    "nmos_vgs": """nmos vgs ramp with body effect and lateral diffusion
m1 d g s b nch w=10u l=2u
vd d 0 dc 3
vg g 0 pwl(0 0 10n 5)
vs s 0 dc 0.5
vb b 0 dc -0.5
.model nch nmos (level=1 vto=0.7 kp=110u gamma=0.4 phi=0.65 lambda=0.04 ld=0.15u)
.tran 0.1n 10n
.end
""",
    "nmos_vds_reverse": f"""nmos vds ramp through zero: drain below source
m1 d g s b nch w=10u l=1u m=2
vd d 0 pwl(0 3 10n -2)
vg g 0 dc 2.5
vs s 0 dc 0.3
vb b 0 dc -0.4
{NMOS}
.tran 0.1n 10n
.end
""",
    "nmos_vbs": f"""nmos vbs ramp, drain below source, bulk diodes forward at the end
m1 d g s b nch w=10u l=1u
vd d 0 dc -0.3
vg g 0 dc 2
vs s 0 dc 0.2
vb b 0 pwl(0 -3 8n 0.45 10n -1)
{NMOS}
.tran 0.1n 10n
.end
""",
    "pmos_vgs": f"""pmos vgs ramp with body effect
m1 d g s b pch w=20u l=2u
vd d 0 dc 0
vg g 0 pwl(0 3.3 10n -1)
vs s 0 dc 3.3
vb b 0 dc 4
{PMOS}
.tran 0.1n 10n
.end
""",
    "pmos_vds_reverse": f"""pmos vds ramp through zero: drain above source
m1 d g s b pch w=20u l=2u
vd d 0 pwl(0 -1 10n 4)
vg g 0 dc -1
vs s 0 dc 2
vb b 0 dc 2.5
{PMOS}
.tran 0.1n 10n
.end
""",
    "pmos_vbs": f"""pmos vbs ramp, source-bulk diode forward in the middle
m1 d g s b pch w=20u l=2u
vd d 0 dc 0.5
vg g 0 dc 0
vs s 0 dc 3
vb b 0 pwl(0 6 5n 2.5 10n 4)
{PMOS}
.tran 0.1n 10n
.end
""",
}

INVERTER = f"""cmos inverter transfer ramp
vdd vdd 0 dc 3.3
vin in 0 pwl(0 0 20n 3.3)
mn out in 0 0 nch w=4u l=1u
mp out in vdd vdd pch w=10u l=1u
cl out 0 10f
{NMOS}
{PMOS}
.tran 0.1n 20n
.end
"""

RING = mos_ring()


def pass_chain(n=10):
    lines = [f"pass-gate chain of {n} nmos between rc nodes", "vg g 0 dc 3.3",
             "vin n0 0 pulse(0 2 1n 1n 1n 10n 40n)"]
    for k in range(1, n + 1):
        lines += [f"m{k} n{k - 1} g n{k} 0 nch w=2u l=1u", f"c{k} n{k} 0 5f",
                  f"r{k} n{k} 0 1meg"]
    return "\n".join(lines + [NMOS, ".tran 0.1n 30n", ".end"]) + "\n"


def dominant_chain(n=10):
    """The pass-gate chain driven by current sources into R||C, 2 pF on every node: no
    voltage source, and at 0.1 ns steps ag0*C outweighs every transistor's conductance, so
    the Jacobian is strictly diagonally dominant however the MOSFETs move."""
    text = pass_chain(n).replace(" 5f", " 2p").replace("1meg", "100k")
    return text.replace("vg g 0 dc 3.3", "ig 0 g dc 3.3m\nrg g 0 1k\ncg g 0 2p").replace(
        "vin n0 0 pulse(0 2 1n 1n 1n 10n 40n)",
        "iin 0 n0 pulse(0 2m 1n 1n 1n 10n 40n)\nrin n0 0 1k\ncin n0 0 2p")


def run_both(ngspice, text, tmp_path):
    """(ngspice's Waves, the engine's Waves, engine stats) of netlist ``text``."""
    path = tmp_path / "case.cir"
    path.write_text(text)
    raw = tmp_path / "case.raw"
    run_ngspice(ngspice, path, raw, timeout=120)
    c = read_file(path)
    sim = Simulator(c)
    tr = c.tran
    res = sim.tran(tr.tstep, tr.tstop, tstart=tr.tstart, tmax=tr.tmax, uic=tr.uic,
                   max_wall=300.0)
    return Waves.from_raw(raw), Waves.from_result(sim, res), res.stats


def assert_point_for_point(ref, got):
    r = compare(ref, got)
    assert not r["missing"], r["missing"]
    assert r["points"][0] == r["points"][1], f"accepted points {r['points']}"
    assert r["time"] <= 1e-12, r["time"]
    dv = max(float(np.max(np.abs(got.v(n) - ref.v(n)))) for n in ref.nodes)
    assert dv <= 1e-9, f"voltages off by {dv:.3g} V"
    if ref.currents:
        peak = max(float(np.max(np.abs(v))) for v in ref.currents.values())
        worst = max(float(np.max(np.abs(got.currents[b] - v)))
                    for b, v in ref.currents.items())
        assert worst <= 1e-6 * peak, f"currents off by {worst:.3g} A, peak {peak:.3g} A"
    return r


@pytest.mark.ngspice
@pytest.mark.parametrize("name", list(RAMPS))
def test_single_transistor_ramps_match_ngspice(name, ngspice, tmp_path):
    ref, got, _ = run_both(ngspice, RAMPS[name], tmp_path)
    assert_point_for_point(ref, got)


@pytest.mark.ngspice
def test_inverter_transfer_matches_ngspice(ngspice, tmp_path):
    # the operating point leaves v(out) 3.3 uV above VDD, as ngspice's does: the same
    # iterates (limiting included) and the same convergence test
    ref, got, _ = run_both(ngspice, INVERTER, tmp_path)
    assert_point_for_point(ref, got)
    out = got.v("out")
    assert out[0] > 3.29 and out[-1] < 0.01  # it inverts


@pytest.mark.ngspice
def test_pass_gate_chain_matches_ngspice(ngspice, tmp_path):
    ref, got, _ = run_both(ngspice, pass_chain(10), tmp_path)
    assert_point_for_point(ref, got)
    assert got.v("n10").max() > 0.5  # the pulse reaches the far end


@pytest.mark.ngspice
def test_dominant_jacobian_with_mosfets_is_solved_by_sweeps(ngspice, tmp_path):
    """MOSFET entries off the diagonal change every iteration; the relaxation path takes
    them up (no factorisation) and the run is still ngspice's."""
    ref, got, stats = run_both(ngspice, dominant_chain(10), tmp_path)
    assert_point_for_point(ref, got)
    assert stats["factorizations"] == 0 and stats["jacobi_sweeps"] > 0


def rising_crossings(t, v, level):
    k = np.flatnonzero((v[:-1] < level) & (v[1:] >= level))
    return t[k] + (level - v[k]) / (v[k + 1] - v[k]) * (t[k + 1] - t[k])


@pytest.mark.ngspice
def test_ring_oscillator_period_matches_ngspice(ngspice, tmp_path):
    ref, got, _ = run_both(ngspice, RING, tmp_path)
    assert_point_for_point(ref, got)
    cr, cg = (rising_crossings(w.time, w.v("n1"), 1.65) for w in (ref, got))
    assert len(cr) >= 3 and len(cr) == len(cg)
    period_ref, period = np.diff(cr)[1:].mean(), np.diff(cg)[1:].mean()
    assert abs(period - period_ref) <= 1e-6 * period_ref


OPERATING_POINTS = {
    # an NMOS pull-down of 1 MOhm: its first iterates drive the drain to -111 V, where the
    # bulk-drain limiting must start from VBD before the FET limiting, as mos1load.c does
    "pulldown": f"""nmos pull-down
vdd vdd 0 dc 3.3
vin in 0 dc 3.3
mn out in 0 0 nch w=10u l=1u
r1 out vdd 1meg
{NMOS}
.op
.end
""",
    "option_defaults": f"""W, L and M from .options defw, defl, defm
vdd d 0 dc 2
vg g 0 dc 1.5
m1 d g 0 0 nch
.options defw=4u defl=2u defm=3
{NMOS}
.op
.end
""",
    "pullup_from_supply": f"""pmos pull-up, source at a supply node
vdd vdd 0 dc 3.3
vin in 0 dc 0
mp out in vdd vdd pch w=10u l=1u
r1 out 0 1meg
{PMOS}
.op
.end
""",
}


@pytest.mark.ngspice
@pytest.mark.parametrize("name", list(OPERATING_POINTS))
def test_operating_point_is_ngspice_iterate(name, ngspice, tmp_path):
    """Newton stops on the iterate ngspice stops on (within rounding), not just near it."""
    text = OPERATING_POINTS[name]
    path, raw = tmp_path / "op.cir", tmp_path / "op.raw"
    path.write_text(text)
    run_ngspice(ngspice, path, raw, timeout=60)
    ref = Waves.from_raw(raw)
    sim = Simulator(read_text(text.replace(".op\n", "")))
    x = sim.initial_state(uic=False)
    for node in ref.nodes:
        assert x[sim.node_index(node)] == pytest.approx(ref.v(node)[0], rel=1e-12, abs=1e-15)
    for branch, i in ref.currents.items():
        assert x[sim.branch_index(branch)] == pytest.approx(i[0], rel=1e-12, abs=1e-18)


@pytest.mark.ngspice
def test_written_netlist_runs_unchanged_in_ngspice(ngspice, tmp_path):
    """The ring read, flattened and written again: ngspice gives the same run, point for
    point."""
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    first = tmp_path / "a" / "ring.cir"
    first.write_text(RING)
    again = tmp_path / "b" / "ring.cir"
    again.write_text(write_text(flatten(read_file(first))))
    runs = []
    for path in (first, again):
        run_ngspice(ngspice, path, path.with_suffix(".raw"), timeout=120)
        runs.append(Waves.from_raw(path.with_suffix(".raw")))
    assert runs[0].nodes == runs[1].nodes
    # the same run up to rounding: the reader's 110u is 110 * 1e-6, ngspice's its own
    assert_point_for_point(runs[0], runs[1])


def random_circuit(seed):
    """A small random MOS circuit: 2 to 4 capacitive nodes, each with a resistor to ground,
    the supply or the input, 1 to 4 NMOS or PMOS transistors between any nodes (bulk at the
    rail or the source), random level-1 models, trapezoidal or BE, now and then UIC."""
    rng = np.random.default_rng(seed)

    def u(a, b):
        return f"{rng.uniform(a, b):.3g}"

    nodes = [f"n{k}" for k in range(1, int(rng.integers(2, 5)) + 1)]
    lines = ["random mos circuit", f"vdd vdd 0 dc {u(1.5, 5)}",
             f"vin in 0 pwl(0 {u(-1, 1)} {u(2, 8)}n {u(0, 5)} 10n {u(-1, 5)})"]
    every = nodes + ["vdd", "in", "0"]
    for k, node in enumerate(nodes):
        lines += [f"c{k} {node} 0 {u(1, 50)}f",
                  f"r{k} {node} {rng.choice(['0', 'vdd', 'in'])} {u(1, 1000)}k"]
    for k in range(int(rng.integers(1, 5))):
        d, g, s = rng.choice(every, 3)
        kind = rng.choice(["nch", "pch"])
        b = rng.choice(["0" if kind == "nch" else "vdd", s])
        lines.append(f"m{k} {d} {g} {s} {b} {kind} w={u(1, 20)}u l={u(0.5, 3)}u")
    for name, sign in (("nch nmos", 1), ("pch pmos", -1)):
        lines.append(f".model {name} (level=1 vto={sign * rng.uniform(0.2, 1):.3g} "
                     f"kp={u(10, 200)}u gamma={u(0, 1)} phi={u(0.5, 0.9)} lambda={u(0, 0.1)})")
    if rng.random() < 0.3:
        lines.append(".options method=gear maxord=1")
    lines.append(".tran 0.1n 10n" + (" uic" if rng.random() < 0.3 else ""))
    return "\n".join(lines + [".end"]) + "\n"


@pytest.mark.ngspice
@pytest.mark.parametrize("seed", range(8))
def test_random_mos_circuits_match_ngspice(seed, ngspice, tmp_path):
    ref, got, _ = run_both(ngspice, random_circuit(seed), tmp_path)
    assert_point_for_point(ref, got)


# ------------------------------------------------------------------ derivatives

def group(polarity, vto=0.7, kp=1e-4, gamma=0.4, phi=0.65, lam=0.04, w=10e-6, l=1e-6):
    return MosGroup(["m1"], [0], [1], [2], [3], [polarity], [w], [l], [1.0], [vto], [kp],
                    [gamma], [phi], [lam], [1e-14], [0.0])


def _regular(m, vbs, vgs, vds):
    """True away from the model's kinks (cutoff, saturation edge, vds = 0, the diode's
    -3 vt switch) and where ngspice's gmbs is the exact slope (bulk-source of the mode <= 0)."""
    e = m.evaluate(*(np.array([v]) for v in (vbs, vgs, vds)))
    normal = vds >= 0
    vg, vd, vb = (vgs, vds, vbs) if normal else (vgs - vds, -vds, vbs - vds)
    vgst = vg - float(e["von"][0])
    vt3 = 3 * m.vt
    return (abs(vds) > 1e-3 and abs(vgst) > 1e-3 and abs(vgst - vd) > 1e-3 and vb < -1e-3
            and abs(vbs + vt3) > 1e-3 and abs(vbs - vds + vt3) > 1e-3)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(st.sampled_from([1.0, -1.0]), st.floats(-3, 0), st.floats(-1, 5), st.floats(-1.5, 4),
       st.floats(0, 1.0), st.floats(0, 0.1))
def test_derivatives_are_exact(polarity, vbs, vgs, vds, gamma, lam):
    m = group(polarity, gamma=gamma, lam=lam)
    assume(_regular(m, vbs, vgs, vds))
    h = 1e-7

    def f(dbs=0.0, dgs=0.0, dds=0.0):
        e = m.evaluate(np.array([vbs + dbs]), np.array([vgs + dgs]), np.array([vds + dds]))
        return np.array([e["ich"][0], e["cbd"][0], e["cbs"][0]])

    e = m.evaluate(np.array([vbs]), np.array([vgs]), np.array([vds]))
    rounding = 1e-7 * abs(float(e["ich"][0]))  # what a central difference of h resolves
    for key, step in (("d_vgs", dict(dgs=h)), ("d_vds", dict(dds=h)), ("d_vbs", dict(dbs=h))):
        fd = (f(**step)[0] - f(**{k: -v for k, v in step.items()})[0]) / (2 * h)
        assert fd == pytest.approx(float(e[key][0]), rel=1e-5, abs=rounding + 1e-15), key
    fd_bd = (f(dbs=h)[1] - f(dbs=-h)[1]) / (2 * h)
    fd_bs = (f(dbs=h)[2] - f(dbs=-h)[2]) / (2 * h)
    assert fd_bd == pytest.approx(float(e["gbd"][0]), rel=1e-5, abs=1e-15)
    assert fd_bs == pytest.approx(float(e["gbs"][0]), rel=1e-5, abs=1e-15)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(st.sampled_from([1.0, -1.0]), st.lists(st.floats(-2, 4), min_size=4, max_size=4))
def test_node_jacobian_is_the_derivative_of_the_row_currents(polarity, v):
    """eval's (3, 4) derivative rows are d(row current)/d(node voltage) over (d, g, s, b)."""
    m = group(polarity)
    x = np.array(v + [0.0])
    t = polarity
    vbs, vgs, vds = t * (x[3] - x[2]), t * (x[1] - x[2]), t * (x[0] - x[2])
    assume(_regular(m, vbs, vgs, vds))

    def rows(xe):
        # no limiting: the last load sits at these voltages
        vb, vg, vd = m._voltages(xe)
        m.state0.update(vbs=vb, vgs=vg, vds=vd, von=m.evaluate(vb, vg, vd)["von"])
        return m.eval(xe)

    val, der = rows(x)
    h = 1e-7
    for j in range(4):
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        fd = (rows(xp)[0] - rows(xm)[0]) / (2 * h)
        # what a central difference of h resolves: the currents' rounding, and the node
        # voltages' differences rounded (an ulp of |x| through the largest slope)
        resolved = (1e-7 * np.abs(val).max()
                    + np.abs(der).max() * np.finfo(float).eps * np.abs(x).max() / h)
        np.testing.assert_allclose(fd, der[:, j], rtol=1e-5, atol=resolved + 1e-15)
    assert np.allclose(der.sum(axis=1), 0.0, atol=1e-12 * np.abs(der).max())  # KCL


def test_limiting_follows_devsup():
    """Spot values of DEVfetlim, DEVlimvds, DEVpnjlim worked out from devsup.c."""
    a = np.array
    assert fetlim(a([3.3]), a([0.7]), a([0.939]))[0] == pytest.approx(1.439)  # off: vto+.5
    assert fetlim(a([3.3]), a([1.439]), a([0.7]))[0] == 3.3  # middle, rising below vto+4
    assert fetlim(a([20.0]), a([5.0]), a([0.7]))[0] == pytest.approx(5.0 + 2 * 4.3 + 2)
    assert limvds(a([-111.0]), a([1.4]))[0] == -0.5
    assert limvds(a([20.0]), a([4.0]))[0] == 14.0
    v, lim = pnjlim(a([111.18]), a([-1.439]), 0.025865, 0.73)
    assert lim[0] and v[0] == pytest.approx(0.025865 * np.log(111.18 / 0.025865))
    v, lim = pnjlim(a([-5.0]), a([-1.0]), 0.025865, 0.73)
    assert lim[0] and v[0] == -3.0


# ------------------------------------------------------------------ netlist forms

TEXT = """mos forms
.param wid=10u
.subckt inv a y vdd params: wn=2u
Mn y a 0 0 NCH W={wn} L=1u
mp y a vdd vdd pch w={2*wn} l=1u m=2
.model pch PMOS level=1 vto=-0.7 kp=4e-5
.ends
x1 in out vdd inv wn=3u
m1 d g 0 0 nch W=wid L = 1u
.MODEL nch nmos(LEVEL=1 VTO=0.5 KP=1e-4 GAMMA=0.4 VT0=0.5)
vd d 0 1
.end
"""


def test_reader_writer_round_trip_and_flatten():
    with pytest.raises(NetlistError, match="VTO given twice"):
        read_text(TEXT)
    c = read_text(TEXT.replace(" VT0=0.5", ""))
    m1 = next(e for e in c.elements if e.name == "m1")
    assert (m1.kind, m1.nodes, m1.model) == ("M", ("d", "g", "0", "0"), "nch")
    assert dict(m1.params) == pytest.approx({"w": 10e-6, "l": 1e-6})
    assert set(c.models) == {"nch", "pch"}
    assert c.models["pch"].polarity == "pmos"
    assert dict(c.models["nch"].params) == pytest.approx({"vto": 0.5, "kp": 1e-4, "gamma": 0.4})
    assert read_text(write_text(c)) == c
    flat = flatten(c)
    byname = {e.name: e for e in flat.elements}
    assert byname["m.x1.mp"].nodes == ("out", "in", "vdd", "vdd")
    assert dict(byname["m.x1.mp"].params) == pytest.approx({"w": 6e-6, "l": 1e-6, "m": 2.0})
    assert read_text(write_text(flat)) == flat


def test_unknown_parameter_warns_like_ngspice():
    with pytest.warns(CnnpathWarning, match=r"\.model n: unrecognized parameter \(foo\) - "
                                            "ignored"):
        c = read_text("t\nm1 d d 0 0 n\n.model n nmos (foo=1 kf=1e-25)\nvd d 0 1\n.end\n")
    assert c.models["n"].params == ()


def test_unknown_parameter_is_one_stderr_line_and_the_run_goes_on(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "w.cir").write_text(
        "t\nm1 d g 0 0 n w=2u l=1u\nvd d 0 1\nvg g 0 2\n.model n nmos (vto=0.5 bogus=3)\n"
        ".tran 1n 5n\n.end\n")
    r = CliRunner().invoke(main, ["simulate", "w.cir", "-o", "w.raw"], prog_name="cnnpath")
    assert r.exit_code == 0, r.output
    lines = [ln for ln in r.stderr.splitlines() if "bogus" in ln]
    assert len(lines) == 1 and "unrecognized parameter (bogus)" in lines[0]
    assert (tmp_path / "w.raw").exists()


@pytest.mark.parametrize("card, message", [
    ("cgso=1e-10", "CGSO=1e-10 is not supported"),
    ("rd=10", "RD=10 is not supported"),
    ("tnom=50", "TNOM=50 is not supported"),
    ("phi=0", "PHI is not positive"),
])
def test_refused_model_parameters(card, message):
    with pytest.raises(NetlistError, match=message):
        read_text(f"t\nm1 d d 0 0 n\n.model n nmos ({card})\n.end\n")


def test_zero_capacitances_and_inert_parameters_are_accepted():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c = read_text("t\nm1 d d 0 0 n\n.model n nmos (cj=0 cgso=0 tox=0 pb=0.8 mj=0.5 "
                      "tnom=27 uo=600)\n.end\n")
    assert c.models["n"].params == ()


def test_defaults_are_ngspice_w_l_100u():
    c = read_text("t\nm1 d g 0 0 n\nvd d 0 1\nvg g 0 2\n.model n nmos (vto=1 kp=2e-5)\n.end\n")
    sim = Simulator(c)
    assert sim.system.mos.beta[0] == pytest.approx(2e-5)  # KP W/L with W = L
    x = sim.initial_state(uic=False)
    # saturation: KP/2 (W/L) (VGS - VTO)^2 = 1e-5 A drawn from vd
    assert x[sim.branch_index("vd")] == pytest.approx(-1e-5, rel=1e-6)


def test_a_kept_simulator_repeats_a_mos_run_bit_for_bit():
    """The devices' state starts afresh with each run (the operating point's junction start,
    or the UIC load), whatever the previous run left."""
    for text in (INVERTER, RING.replace(".tran 0.05n 20n uic", ".tran 0.05n 4n uic")):
        c = read_text(text)
        sim = Simulator(c)
        t = c.tran
        first = sim.tran(t.tstep, t.tstop, uic=t.uic)
        again = sim.tran(t.tstep, t.tstop, uic=t.uic)
        np.testing.assert_array_equal(first.time, again.time)
        np.testing.assert_array_equal(first.voltages, again.voltages)
