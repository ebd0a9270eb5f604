"""Make the cell-model figures: ``python3 docs/figures_cell.py`` (writes docs/figures/).

cell-tp.png: t_p(I_B) of the shipped law (engine points, reference-integrator curve) against
Table 1. cell-jv.png: J(v) with the I_B lines of Table 1 and the equilibria marked.
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cnnpath.devices.calibrate import TABLE1_IB, TABLE1_TP  # noqa: E402
from cnnpath.devices.cell import load_params  # noqa: E402
from cnnpath.devices.chain import reference_tp  # noqa: E402
from cnnpath.flows.speed import measure_tp  # noqa: E402

OUT = Path(__file__).with_name("figures")


def plot_tp(p, path):
    dense = np.linspace(17.5e-6, 23.5e-6, 25)
    curve = reference_tp([p], dense)[0]
    engine = np.array([measure_tp(p, ib) for ib in TABLE1_IB])
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    ax.plot(dense * 1e6, curve * 1e9, "-", color="0.5", label="model, reference integrator")
    ax.plot(TABLE1_IB * 1e6, engine * 1e9, "o", mfc="none", ms=8, label="model, circuit engine")
    ax.plot(TABLE1_IB * 1e6, TABLE1_TP * 1e9, "kx", ms=7, label="paper, Table 1")
    ax.set_xlabel("I_B (uA)")
    ax.set_ylabel("t_p (ns)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_jv(p, path):
    v = np.linspace(0.0, 2.0, 801)
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    ax.plot(v, p.J(v) * 1e6, "k-", lw=1.5, label="J(v)")
    for ib in TABLE1_IB:
        vl, vm, vh = p.equilibria(ib)
        ax.axhline(ib * 1e6, color="tab:blue", lw=0.6, alpha=0.6)
        ax.plot([vl, vh], [ib * 1e6] * 2, "o", color="tab:blue", ms=4)
        ax.plot([vm], [ib * 1e6], "o", mfc="white", color="tab:blue", ms=4)
    (vp, jp), (vv, jv) = p.peak, p.valley
    ax.annotate("J_P", (vp, jp * 1e6), textcoords="offset points", xytext=(4, 4))
    ax.annotate("valley", (vv, jv * 1e6), textcoords="offset points", xytext=(-10, 6))
    ax.axvline(p.vw, color="tab:red", lw=0.8, ls="--", label="V_W")
    ax.set_xlim(0, 2.0)
    ax.set_ylim(0, 30)
    ax.set_xlabel("v (V)")
    ax.set_ylabel("current (uA)")
    ax.set_title("I_B = 18..23 uA: stable (filled) and unstable (open) states", fontsize=9)
    ax.legend(loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    OUT.mkdir(exist_ok=True)
    params = load_params()
    plot_tp(params, OUT / "cell-tp.png")
    plot_jv(params, OUT / "cell-jv.png")
    print(f"wrote {OUT / 'cell-tp.png'} and {OUT / 'cell-jv.png'}")
