"""Fit the cell's PWL law J(v) to the paper: V_L, V_H at 21 uA and Table 1's t_p(I_B).

The law has five breakpoints, (0, 0), peak (v_p, J_P), kink (v_k, J_k), valley (v_v, J_v) and
an end point at ``V_END`` on the last rising segment:

* the first segment passes through (V_L, 21 uA), so J(0) = 0 and V_L are exact, J_P = v_p 21uA/V_L;
* the last segment passes through (V_H, 21 uA), so V_H is exact;
* the falling part has a kink (two negative slopes): one falling segment fits Table 1 only to
  about 10 %.

Five free numbers theta = (v_p, v_v, f_k, J_v, f_j) with v_k = v_p + f_k (v_v - v_p) and
J_k = J_v + f_j (J_P - J_v), inside box bounds that keep the law plausible (J_P above 23 uA,
J_v >= 0, valley at least 50 mV below V_H). The residuals ln(t_p / t_p,Table 1) are computed with
the reference chain integrator (``devices/chain.py``); scipy's trust-region least squares
minimises them from a fixed start with a batched forward-difference Jacobian, so the fit is
deterministic.
"""

from dataclasses import dataclass

import numpy as np

from .cell import CellParams
from .chain import reference_tp

#: Table 1 of the paper: bias (A) and transition time t_p (s).
TABLE1_IB = np.array([18e-6, 19e-6, 20e-6, 21e-6, 22e-6, 23e-6])
TABLE1_TP = np.array([36.06e-9, 27.02e-9, 21.19e-9, 16.92e-9, 13.43e-9, 10.22e-9])
#: Stable states at the nominal bias.
VL, VH, IB0 = 0.97, 1.75, 21e-6
V_END = 2.0  # V, abscissa of the last breakpoint (J extrapolates linearly beyond it)

START = np.array([1.085, 1.5, 0.5, 8e-6, 0.5])
LOWER = np.array([VL * 23.05e-6 / IB0, 1.2, 0.05, 0.0, 0.02])
UPPER = np.array([1.3, VH - 0.05, 0.95, 17.5e-6, 0.98])
SCALE = np.array([0.1, 0.1, 0.3, 5e-6, 0.3])
MAX_EVALS = 80  # batched evaluations (one per residual or Jacobian call)


def law_from(theta, note=""):
    """CellParams for the free numbers ``theta`` (breakpoints rounded to 10 uV and 10 pA)."""
    vp, vv, fk, jv, fj = (float(x) for x in theta)
    jp = IB0 / VL * vp
    vk, jk = vp + fk * (vv - vp), jv + fj * (jp - jv)
    j_end = jv + (IB0 - jv) / (VH - vv) * (V_END - vv)
    v = tuple(round(x, 5) for x in (0.0, vp, vk, vv, V_END))
    # re-derive the currents on the rounded abscissas so V_L and V_H stay exact
    jp, j_end = IB0 / VL * v[1], jv + (IB0 - jv) / (VH - v[3]) * (V_END - v[3])
    i = tuple(round(x, 11) for x in (0.0, jp, jk, jv, j_end))
    return CellParams(j_v=v, j_i=i, ib=IB0, provisional=False, note=note)


@dataclass
class Fit:
    """Result of ``calibrate``: parameters, t_p per Table 1 bias, residuals, evaluations."""

    params: CellParams
    theta: np.ndarray
    tp: np.ndarray
    residuals: np.ndarray  # relative, (t_p - t_p,Table 1) / t_p,Table 1
    evaluations: int
    status: str

    def report(self):
        """Residual table as text lines."""
        vl, _, vh = self.params.equilibria(IB0)
        lines = [f"V_L = {vl:.4f} V (target {VL} V), V_H = {vh:.4f} V (target {VH} V)",
                 " I_B (uA)   t_p (ns)   Table 1 (ns)   residual"]
        for ib, tp, ref, r in zip(TABLE1_IB, self.tp, TABLE1_TP, self.residuals):
            lines.append(f"{ib * 1e6:8.1f}   {tp * 1e9:8.3f}   {ref * 1e9:12.2f}   {r * 100:+7.2f} %")
        lines.append(f"max |residual| = {np.nanmax(np.abs(self.residuals)) * 100:.2f} %, "
                     f"{self.evaluations} batched evaluations ({self.status})")
        return lines


def _residuals(tp):
    r = np.log(tp / TABLE1_TP)
    return np.where(np.isnan(r), 1.0, r)  # a pinned wave counts as a large miss


def calibrate(progress=None, start=START, max_evals=MAX_EVALS):
    """Fit theta to Table 1; ``progress(k, max_evals)`` after each batched evaluation."""
    count = [0]
    cache = {}

    def run(thetas):
        count[0] += 1
        tp = reference_tp([law_from(t) for t in thetas], TABLE1_IB)
        if progress is not None:
            progress(count[0], max_evals)
        return tp

    def fun(z):
        key = tuple(z)
        if key not in cache:
            cache[key] = _residuals(run([z * SCALE])[0])
        return cache[key]

    def jac(z):
        f0 = fun(z)
        steps = np.where(z + 1e-4 <= UPPER / SCALE, 1e-4, -1e-4)
        zs = z + np.diag(steps)
        rs = np.array([_residuals(tp) for tp in run(zs * SCALE)])
        return ((rs - f0) / steps[:, None]).T

    from scipy.optimize import least_squares  # the fit only: speed and plot read the tables

    res = least_squares(fun, start / SCALE, jac=jac, bounds=(LOWER / SCALE, UPPER / SCALE),
                        x_scale="jac", max_nfev=max_evals // 2, xtol=1e-6, ftol=1e-8)
    theta = res.x * SCALE
    params = law_from(theta, note=("Calibrated by `cnnpath calibrate` to V_L, V_H at 21 uA "
                                   "and Table 1 t_p (18..23 uA); see docs/cell-model.md."))
    tp = reference_tp([params], TABLE1_IB)[0]
    return Fit(params, theta, tp, tp / TABLE1_TP - 1.0, count[0] + 1, res.message)
