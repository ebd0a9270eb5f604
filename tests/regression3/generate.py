"""Netlists of the third fidelity round, generated: 1000 to 5000 elements of each kind and
mixes, ``X`` arrays, powers and roots at 0, floating nodes and capacitor-only cut sets,
oscillators. ``CASES`` maps a case name to its netlist text; each is sized to run in a few
seconds in ngspice and in cnnpath.

``python tests/regression3/generate.py DIR`` writes them as DIR/<name>.cir.
"""

import sys
from pathlib import Path

PULSE = "pulse(0 1 1n 2n 2n 20n 60n)"


def deck(title, lines, tran, options=""):
    """Netlist text: title, element lines, options, the .tran card."""
    out = [title, *lines]
    if options:
        out.append(f".options {options}")
    return "\n".join(out + [f".tran {tran}", ".end", ""])


def method(m):
    return "method=gear maxord=2" if m == "gear" else ""


def rc_chain(n, m):
    lines = [f"v1 n0 0 {PULSE}"]
    for k in range(n):
        lines += [f"r{k} n{k} n{k + 1} {100 + k % 7 * 10}",
                  f"c{k} n{k + 1} 0 {0.1 + k % 3 * 0.05}p"]
    return deck(f"rc chain of {2 * n} elements", lines, "0.5n 40n", method(m))


def mesh_lines(n, r="1k", c="0.2p", cap=True):
    lines = []
    for i in range(n):
        for j in range(n):
            if i + 1 < n:
                lines.append(f"rv{i}_{j} m{i}_{j} m{i + 1}_{j} {r}")
            if j + 1 < n:
                lines.append(f"rh{i}_{j} m{i}_{j} m{i}_{j + 1} {r}")
            if cap:
                lines.append(f"c{i}_{j} m{i}_{j} 0 {c}")
    return lines


def rc_mesh(n, m):
    lines = [f"v1 in 0 {PULSE}", "r0 in m0_0 100", f"rl m{n - 1}_{n - 1} 0 10k", *mesh_lines(n)]
    return deck(f"rc mesh {n}x{n}", lines, "0.5n 40n", method(m))


def r_mesh(n):
    lines = [f"v1 in 0 {PULSE}", "r0 in m0_0 100", f"rl m{n - 1}_{n - 1} 0 1k",
             *mesh_lines(n, cap=False)]
    return deck(f"resistor mesh {n}x{n}", lines, "1n 40n")


def isrc_array(n):
    lines = []
    for k in range(n):
        lines += [f"r{k} a{k} {f'a{k + 1}' if k + 1 < n else 0} 1k", f"c{k} a{k} 0 0.5p",
                  f"i{k} 0 a{k} pulse(0 {1 + k % 5}u {1 + k % 9}n 1n 1n 10n 50n)"]
    lines.append("ib 0 a0 dc 2u")
    return deck(f"{n} current sources", lines, "0.5n 30n")


def vsrc_array(n):
    lines = []
    for k in range(n):
        lines += [f"v{k} s{k} 0 pulse(0 {0.5 + k % 4 * 0.25} {1 + k % 7}n 1n 1n 8n 40n)",
                  f"r{k} s{k} o{k} 1k", f"c{k} o{k} {f'o{k + 1}' if k + 1 < n else 0} 1p"]
    return deck(f"{n} voltage sources", lines, "0.5n 30n")


LOADS = {  # one B load per node, by kind
    "sigmoid": "I=20u/(1+exp(-20*(V({a})-0.5)))",
    "power": "I=1m*V({a})*abs(V({a}))^(p-1)",
    "pwl": "I=pwl(V({a}), 0,0, 0.3,5u, 0.6,1u, 1,20u)",
    "diode": "I=1e-12*(exp(V({a})/0.05)-1)",
    "minmax": "I=min(max(V({a})*20u, -5u), 8u)+2u*abs(V({a})-0.4)",
}


def bsrc_array(n, kind, p=1.5):
    lines = [f".param p={p}", f"v1 in 0 {PULSE}"]
    for k in range(n):
        prev = "in" if k == 0 else f"a{k - 1}"
        lines += [f"r{k} {prev} a{k} 2k", f"c{k} a{k} 0 0.2p",
                  f"b{k} a{k} 0 " + LOADS[kind].format(a=f"a{k}")]
    return deck(f"{n} B sources ({kind})", lines, "0.5n 30n")


def bv_array(n):
    lines = [f"v1 in 0 {PULSE}", "r0 in a0 1k", "c0 a0 0 0.5p"]
    for k in range(n):
        lines += [f"b{k} d{k} 0 V=0.5*V(a{k})+0.2*V(a{k})*V(a{k})", f"r{k + 1} d{k} a{k + 1} 1k",
                  f"c{k + 1} a{k + 1} 0 0.5p"]
    return deck(f"{n} B voltage sources", lines, "0.5n 30n")


def g_chain(n):
    lines = [f"v1 in 0 {PULSE}", "r0 in a0 1k", "c0 a0 0 0.2p"]
    for k in range(n):
        lines += [f"g{k} 0 a{k + 1} a{k} 0 0.9m", f"r{k + 1} a{k + 1} 0 1k",
                  f"c{k + 1} a{k + 1} 0 0.2p"]
    return deck(f"vccs chain of {n}", lines, "0.5n 30n")


MODELS = [".model nch nmos (level=1 vto=0.5 kp=100u lambda=0.02)",
          ".model pch pmos (level=1 vto=-0.5 kp=50u lambda=0.02)"]


def inverter_chain(n, m):
    lines = [*MODELS, "vdd vdd 0 1.8", "vin a0 0 pulse(0 1.8 1n 1n 1n 10n 40n)"]
    for k in range(n):
        lines += [f"mn{k} a{k + 1} a{k} 0 0 nch w=2u l=1u",
                  f"mp{k} a{k + 1} a{k} vdd vdd pch w=4u l=1u",
                  f"c{k} a{k + 1} 0 5f"]
    return deck(f"inverter chain of {n}", lines, "0.25n 5n", method(m))


def x_array(n, body, ports=2, params="", extra=()):
    lines = [".subckt cell a b" + (f" params: {params}" if params else ""), *body, ".ends",
             *extra, f"v1 n0 0 {PULSE}"]
    for k in range(n):
        over = f" k={1 + k % 4 * 0.5}" if params else ""
        lines.append(f"x{k} n{k} n{k + 1} cell{over}")
    lines.append(f"rend n{n} 0 10k")
    return lines


def x_cases():
    rc = x_array(1100, ["r1 a b 100", "c1 b 0 0.1p"])
    inner = x_array(1100, ["r1 a m {100*k}", "c1 m 0 0.1p", "r2 m b 50"], params="k=1")
    nested = [".subckt half a b", "r1 a b 100", "c1 b 0 0.1p", ".ends",
              *x_array(700, ["x1 a m half", "x2 m b half"])]
    bbody = x_array(1100, ["r1 a b 200", "c1 b 0 0.1p", "b1 b 0 I={k*5u}*V(b)*abs(V(b))"],
                    params="k=1")
    mos = x_array(350, ["mn b a 0 0 nch w=2u l=1u", "mp b a vdd vdd pch w=4u l=1u", "c1 b 0 5f"],
                  extra=[*MODELS, "vdd vdd 0 1.8"])
    vsrc = x_array(500, ["v1 a m 0", "r1 m b 100", "c1 b 0 0.1p"])
    vccs = x_array(1000, ["r1 a b 100", "c1 b 0 0.1p", "g1 b 0 a 0 10u"])
    return {
        "x_vsrc_500": deck("instances with a voltage source (branch currents)", vsrc,
                           "0.5n 30n"),
        "x_vccs_1000": deck("instances with a vccs", vccs, "0.5n 30n"),
        "x_rc_1100": deck("1100 instances of an rc cell", rc, "0.5n 30n"),
        "x_internal_params_1100": deck("instances with internal nodes and parameters", inner,
                                       "0.5n 30n"),
        "x_nested_700": deck("nested instances", nested, "0.5n 30n"),
        "x_bsource_1100": deck("instances with a B source", bbody, "0.5n 30n"),
        "x_mos_350": deck("instances of an inverter", mos, "0.2n 12n"),
    }


def power_at_zero(n, law, p):
    """B loads that are powers or roots of a node voltage starting at 0 V (no uic)."""
    lines = [f".param p={p}", "i1 0 in pulse(0 50u 2n 5n 5n 20n 60n)", "rin in 0 20k"]
    for k in range(n):
        prev = "in" if k == 0 else f"a{k - 1}"
        lines += [f"r{k} {prev} a{k} 1k", f"c{k} a{k} 0 0.2p",
                  f"b{k} a{k} 0 I=" + law.format(a=f"a{k}")]
    return deck(f"powers at zero: {law}", lines, "0.5n 30n")


POWER_LAWS = {
    "signed_p": ("1m*V({a})*abs(V({a}))^(p-1)", (1.5, 2.0, 2.5, 3.0)),
    "plain_p": ("1m*V({a})^(p)", (2.0, 3.0)),
    "root_half": ("1m*abs(V({a}))^(1/2)", (1,)),
    "root_third": ("1m*abs(V({a}))^(p/3)", (1,)),
    "root_smooth": ("1m*V({a})*sqrt(V({a})*V({a})+1e-6)", (1,)),
}


def cutset_chain(n, m, dc=0.0):
    """Series capacitors: every {f_k, g_k} is joined to the rest by capacitors only."""
    lines = [f"v1 in 0 dc {dc} pulse({dc} {dc + 1} 1n 2n 2n 20n 60n)", "rin in a0 100"]
    for k in range(n):
        lines += [f"c{k} a{k} f{k} 0.5p", f"cf{k} f{k} 0 0.2p", f"r{k} f{k} g{k} 500",
                  f"cg{k} g{k} a{k + 1} 0.3p", f"ra{k} a{k + 1} 0 20k"]
    return deck(f"capacitor-only cut sets, {5 * n} elements", lines, "0.5n 30n", method(m))


def floating_mesh(n, m):
    """A resistor mesh tied to the driven net by capacitors only, with a B load."""
    lines = [f"v1 in 0 dc 0.5 pulse(0.5 1.5 1n 2n 2n 20n 60n)", "r0 in d 100", "rd d 0 10k",
             "ck d m0_0 1p", f"ck2 d m{n - 1}_{n - 1} 1p", *mesh_lines(n, r="2k", c="0.1p")]
    mid = f"m{n // 2}_{n // 2}"
    lines.append(f"bx {mid} 0 I=1u*V({mid})*abs(V({mid}))")
    return deck(f"floating {n}x{n} mesh", lines, "0.5n 30n", method(m))


def relaxation(n, gain, m, tstop="3u"):
    """``n`` relaxation oscillators: a sigmoid comparator with hysteresis and an RC."""
    lines = [".subckt osc c params: rr=10k", f"b1 0 o I=1m/(1+exp(-{gain}*(V(p)-V(c))))",
             "ro o 0 1k", "co o 0 0.5p", "r1 o c {rr}", "c1 c 0 50p", "r2 o p 10k",
             "r3 p ref 10k", "vref ref 0 0.5", ".ends"]
    for k in range(n):  # each leaves its unstable operating point by a kick of its own
        lines += [f"x{k} c{k} osc rr={10 + k % 5}k",
                  f"i{k} 0 c{k} pulse(0 {10 + k % 3}u {5 + k % 4}n 1n 1n 20n 1)"]
    return deck(f"{n} relaxation oscillators, gain {gain}", lines, f"5n {tstop}",
                "method=gear maxord=2" if m == "gear" else "")


def ring(stages, copies, m):
    lines = [*MODELS, "vdd vdd 0 1.8", f".subckt ring {' '.join(f'n{k}' for k in range(stages))}"]
    for k in range(stages):
        lines += [f"mn{k} n{(k + 1) % stages} n{k} 0 0 nch w=2u l=1u",
                  f"mp{k} n{(k + 1) % stages} n{k} vdd vdd pch w=4u l=1u",
                  f"c{k} n{(k + 1) % stages} 0 {20 + k}f"]
    lines.append(".ends")
    for j in range(copies):
        lines.append(f"x{j} " + " ".join(f"r{j}_{k}" for k in range(stages)) + " ring")
        lines.append(f".ic v(r{j}_0)=1.8")
    return deck(f"{copies} ring oscillators of {stages}", lines, "0.1n 6n uic", method(m))


def mix(n, m):
    """Every kind at once: an RC mesh, B loads, current and voltage sources, instances,
    MOSFETs, a floating pair."""
    lines = [*MODELS, "vdd vdd 0 1.8", f"v1 in 0 {PULSE}", "r0 in m0_0 200",
             *mesh_lines(n), ".subckt cell a b", "r1 a b 500", "c1 b 0 0.1p", ".ends"]
    for i in range(n):
        lines += [f"b{i} m{i}_{i} 0 I=10u*V(m{i}_{i})*abs(V(m{i}_{i}))",
                  f"i{i} 0 m{i}_{n - 1 - i} pulse(0 2u {1 + i % 5}n 1n 1n 10n 50n)",
                  f"x{i} m{n - 1}_{i} t{i} cell", f"rt{i} t{i} 0 20k"]
    lines += [f"vb bias 0 pulse(0 1.8 3n 1n 1n 10n 40n)", "rb bias m0_1 1k",
              "mn1 q m0_2 0 0 nch w=2u l=1u", "mp1 q m0_2 vdd vdd pch w=4u l=1u", "cq q 0 10f",
              f"cfa m{n - 1}_0 fl 1p", "cfb fl 0 1p"]
    return deck(f"a mix of every kind on a {n}x{n} mesh", lines, "0.5n 30n", method(m))


def build():
    cases = {}
    for m in ("trap", "gear"):
        for n in (500, 1250, 2500):
            cases[f"rc_chain_{2 * n}_{m}"] = rc_chain(n, m)
        for n in (24, 32, 40):
            cases[f"rc_mesh_{n}_{m}"] = rc_mesh(n, m)
        for n in (300, 700):
            cases[f"cutset_{5 * n}_{m}"] = cutset_chain(n, m)
        cases[f"cutset_dc_{m}"] = cutset_chain(250, m, dc=1.0)
        cases[f"floating_mesh_24_{m}"] = floating_mesh(24, m)
        cases[f"relax_4_{m}"] = relaxation(4, 5, m)
        cases[f"ring_11x30_{m}"] = ring(11, 30, m)
        cases[f"mix_20_{m}"] = mix(20, m)
    cases["mix_32_trap"] = mix(32, "trap")
    cases["inverters_350_trap"] = inverter_chain(350, "trap")
    for n in (24, 40):
        cases[f"r_mesh_{n}"] = r_mesh(n)
    for n in (400, 1000):
        cases[f"isrc_{n}"] = isrc_array(n)
    for n in (350, 800):
        cases[f"vsrc_{n}"] = vsrc_array(n)
    for kind in LOADS:
        cases[f"bsrc_{kind}_400"] = bsrc_array(400, kind)
    cases["bsrc_v_400"] = bv_array(400)
    cases["vccs_400"] = g_chain(400)
    cases.update(x_cases())
    for name, (law, ps) in POWER_LAWS.items():
        for p in ps:
            cases[f"pow_{name}_{p:g}"] = power_at_zero(120 if "root" in name else 350, law, p)
    cases["relax_2_gain10_trap"] = relaxation(2, 10, "trap", tstop="2u")
    for name in ("x_rc_1100", "x_internal_params_1100", "vsrc_350", "isrc_400",
                 "bsrc_sigmoid_400", "pow_signed_p_1.5", "bsrc_v_400"):
        cases[f"{name}_gear"] = gear(cases[name])
    return cases


def gear(text):
    """``text`` run with gear, order 2, instead of trap."""
    return text.replace("\n.tran ", "\n.options method=gear maxord=2\n.tran ")


CASES = build()

if __name__ == "__main__":
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    for name, text in CASES.items():
        (out / f"{name}.cir").write_text(text)
    print(len(CASES), "netlists written to", out)
