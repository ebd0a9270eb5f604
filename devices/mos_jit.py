"""The numba load of ``devices.mos_kernels`` (imported only through ``load_kernel()``): one
pass over the instances doing ``MosGroup.eval``'s NumPy arithmetic element by element.
Compiled with ``cache=True``, no fastmath.

An instance may keep its last results: ``kin`` (k, 10) holds the inputs of its last
evaluation (the voltages before limiting, the state they are limited against, the threshold
read, the iterate's voltages); where all ten are the same bits, its row currents and
derivatives are left as they are in ``val`` and ``der``, and its state and flag in ``new``
and ``limited`` (kept arrays, written only for the instances evaluated; the caller fills
the two with the last load's state and flags), since a load is a function of those inputs
and the fixed parameters only."""

import math

import numpy as np
from numba import njit

MAX_EXP_ARG = 709.0


@njit(cache=True)
def _fetlim(vnew, vold, vto):
    """``devices.mosfet.fetlim`` for one instance."""
    dist = abs(vold - vto)
    on = vold >= vto
    high = on and vold >= vto + 3.5
    may = (abs(vnew - vold) > dist + 1) or (high and vnew < vto + 2) or \
        (on and not high and (vnew < vto - .5 or vnew > vto + 4)) or \
        (not on and vnew > vto + .5)
    if not may:
        return vnew
    vtsthi = abs(2 * (vold - vto)) + 2
    vtstlo = abs(vold - vto) + 1
    vtox = vto + 3.5
    delv = vnew - vold
    down = delv <= 0
    out = vnew
    if high:
        if down:
            if vnew >= vtox:
                if -delv > vtstlo:
                    out = vold - vtstlo
            else:
                out = np.maximum(vnew, vto + 2)
        elif delv >= vtsthi:
            out = vold + vtsthi
    elif on:
        if down:
            out = np.maximum(vnew, vto - .5)
        else:
            out = np.minimum(vnew, vto + 4)
    elif down:
        if -delv > vtsthi:
            out = vold - vtsthi
    else:
        vtemp = vto + .5
        if vnew <= vtemp:
            if delv > vtstlo:
                out = vold + vtstlo
        else:
            out = vtemp
    return out


@njit(cache=True)
def _limvds(vnew, vold):
    if vold >= 3.5:
        if vnew > vold:
            return np.minimum(vnew, 3 * vold + 2)
        if vnew < 3.5:
            return np.maximum(vnew, 2.0)
        return vnew
    if vnew > vold:
        return np.minimum(vnew, 4.0)
    return np.maximum(vnew, -.5)


@njit(cache=True)
def _pnjlim(vnew, vold, vt, vcrit):
    """(limited voltage, 1.0 where limited else 0.0)."""
    if vnew > vcrit and abs(vnew - vold) > vt + vt:
        if vold > 0:
            arg = (vnew - vold) / vt
            if arg > 0:
                return vold + vt * (2 + np.log(arg - 2)), 1.0
            return vold - vt * (2 + np.log(2 - arg)), 1.0
        return vt * np.log(vnew / vt), 1.0
    floor = -vold - 1 if vold > 0 else 2 * vold - 1
    if vnew < 0 and vnew < floor:
        return floor, 1.0
    return vnew, 0.0


@njit(cache=True)
def _junction(v, isat, vt, gmin):
    ev = np.exp(np.minimum(MAX_EXP_ARG, v / vt))
    if v <= -3 * vt:
        return gmin * v - isat, gmin
    return isat * (ev - 1) + gmin * v, isat * ev / vt + gmin


@njit(cache=True)
def _same_bits(a, b):
    """Whether two floats hold the same bits (a NaN never does: it is evaluated again)."""
    return a == b and (a != 0.0 or math.copysign(1.0, a) == math.copysign(1.0, b))


@njit(cache=True)
def load(init, xfact, x_ext, nodes, par, s0vbs, s0vgs, s0vds, s0von, s1vbs, s1vgs, s1vds,
         s1von, s2vbs, s2vgs, s2vds, s2von, vt, gmin, new, limited, val, der, kin, keep):
    """One load: ``init`` 0 (from the iterate), 1 (junction start) or 2 (prediction with
    ``xfact``); ``nodes`` (k, 4): the d, g, s, b unknowns; ``par`` (k, 9): the columns of
    ``mos_kernels.PARAMETERS``; s0*, s1*, s2*: the states (vbs, vgs, vds, von) of the last
    load and the two last accepted points; writes the load's state into ``new`` (4, k),
    ``limited`` (k,), the row currents ``val`` (3k,) and ``der`` (3k, 4).
    (Two stacked arrays rather than thirteen: each argument costs the call its dispatch, each
    array the pass a stream of memory.)
    ``kin`` (k, 10): each instance's inputs at its last evaluation, rewritten for the
    instances evaluated (not by a junction start, which the caller follows with ``keep``
    False). With ``keep`` True, ``val``, ``der``, ``new`` and ``limited`` hold the last
    load's rows, state and flags, and an instance whose inputs are those bits keeps them
    there (an element copy of the state per kept instance costs more than the caller's
    copy of the whole array). Returns how many instances did."""
    return _load(init, xfact, x_ext, nodes, par, s0vbs, s0vgs, s0vds, s0von, s1vbs, s1vgs,
                 s1vds, s1von, s2vbs, s2vgs, s2vds, s2von, vt, gmin, new, limited, val, der,
                 kin, keep)


@njit(cache=True)
def load_stamp(init, xfact, x_ext, nodes, par, s0vbs, s0vgs, s0vds, s0von, s1vbs, s1vgs,
               s1vds, s1von, s2vbs, s2vgs, s2vds, s2von, vt, gmin, new, limited, val, der,
               kin, keep, pos, neg, f, slots, take, npos, jac):
    """``load``, then in the same call the rows' residual and their Jacobian data, each in the
    order of the NumPy code it replaces. ``f`` (n,) = M @ val for the incidence M of the
    rows (M[pos_r, r] = 1, M[neg_r, r] = -1, ground -1 left out, 0.0 where pos_r = neg_r): in
    ascending r from 0.0, as the column-sorted CSR product adds each row's entries. ``jac``
    (nnz,): ``mna.stamp_jit.scatter(jac, slots, der.ravel(), take, npos)`` into zeros. Both
    are set to zeros here (a fresh zero array costs the caller more)."""
    reused = _load(init, xfact, x_ext, nodes, par, s0vbs, s0vgs, s0vds, s0von, s1vbs, s1vgs,
                   s1vds, s1von, s2vbs, s2vgs, s2vds, s2von, vt, gmin, new, limited, val, der,
                   kin, keep)
    f[:] = 0.0
    jac[:] = 0.0
    for r in range(val.shape[0]):
        v = val[r]
        p, q = pos[r], neg[r]
        if p >= 0 and p == q:  # the two entries merged into one: 1.0 + -1.0
            f[p] += v * 0.0
            continue
        if p >= 0:
            f[p] += v
        if q >= 0:
            f[q] += v * -1.0
    flat = der.reshape(-1)
    for j in range(npos):
        jac[slots[j]] += flat[take[j]]
    for j in range(npos, slots.shape[0]):
        jac[slots[j]] += flat[take[j]] * -1.0
    return reused


@njit(cache=True)
def _load(init, xfact, x_ext, nodes, par, s0vbs, s0vgs, s0vds, s0von, s1vbs, s1vgs, s1vds,
          s1von, s2vbs, s2vgs, s2vds, s2von, vt, gmin, new, limited, val, der, kin, keep):
    """``load``'s work (shared with ``load_stamp``)."""
    reused = 0
    k = nodes.shape[0]
    for i in range(k):
        t = par[i, 0]
        vsi = x_ext[nodes[i, 2]]
        xbs = t * (x_ext[nodes[i, 3]] - vsi)
        xgs = t * (x_ext[nodes[i, 1]] - vsi)
        xds = t * (x_ext[nodes[i, 0]] - vsi)
        if init == 1:
            vbs, vgs, vds, lim = -1.0, t * par[i, 1], 0.0, 1.0
        else:
            if init == 2:
                ovbs, ovgs, ovds = s1vbs[i], s1vgs[i], s1vds[i]
                vbs = (1 + xfact) * ovbs - xfact * s2vbs[i]
                vgs = (1 + xfact) * ovgs - xfact * s2vgs[i]
                vds = (1 + xfact) * ovds - xfact * s2vds[i]
            else:
                ovbs, ovgs, ovds = s0vbs[i], s0vgs[i], s0vds[i]
                vbs, vgs, vds = xbs, xgs, xds
            von = s0von[i]
            if keep and _same_bits(kin[i, 0], vbs) and _same_bits(kin[i, 1], vgs) and \
                    _same_bits(kin[i, 2], vds) and _same_bits(kin[i, 3], ovbs) and \
                    _same_bits(kin[i, 4], ovgs) and _same_bits(kin[i, 5], ovds) and \
                    _same_bits(kin[i, 6], von) and _same_bits(kin[i, 7], xbs) and \
                    _same_bits(kin[i, 8], xgs) and _same_bits(kin[i, 9], xds):
                reused += 1  # its rows, state and flag are the last load's, in place
                continue
            kin[i, 0], kin[i, 1], kin[i, 2], kin[i, 3], kin[i, 4] = vbs, vgs, vds, ovbs, ovgs
            kin[i, 5], kin[i, 6], kin[i, 7], kin[i, 8], kin[i, 9] = ovds, von, xbs, xgs, xds
            vds_in = vds
            vgd = vgs - vds
            if ovds >= 0:
                vgs = _fetlim(vgs, ovgs, von)
                vds = _limvds(vgs - vgd, ovds)
            else:
                vgd_r = _fetlim(vgd, ovgs - ovds, von)
                vds = -_limvds(-(vgs - vgd_r), -ovds)
                vgs = vgd_r + vds
            if vds >= 0:
                vbs, lim = _pnjlim(vbs, ovbs, vt, par[i, 2])
            else:
                vbd_r, lim = _pnjlim(vbs - vds_in, ovbs - ovds, vt, par[i, 2])
                vbs = vbd_r + vds
        # MosGroup.evaluate
        vbd = vbs - vds
        vgd = vgs - vds
        cbs, gbs = _junction(vbs, par[i, 3], vt, gmin)
        cbd, gbd = _junction(vbd, par[i, 3], vt, gmin)
        normal = vds >= 0
        mode = 1.0 if normal else -1.0
        cvgs = vgs if normal else vgd
        cvds = vds * mode
        cvbs = vbs if normal else vbd
        # channel()
        tp = par[i, 7]
        gam = par[i, 6]
        sphi = np.sqrt(tp)
        if cvbs <= 0:
            sarg = np.sqrt(np.maximum(tp - cvbs, 0.0))
        else:
            sarg = np.maximum(0.0, sphi - cvbs / (sphi + sphi))
        arg = 0.0 if sarg <= 0 else gam / (sarg + sarg)
        von = par[i, 8] * t + gam * sarg
        vgst = cvgs - von
        cdrain = gm = gds = gmbs = 0.0
        if vgst > 0:
            bt = par[i, 4]
            la = par[i, 5]
            betap = bt * (1 + la * cvds)
            if vgst <= cvds:
                cdrain = betap * vgst * vgst * .5
                gm = betap * vgst
                gds = la * bt * vgst * vgst * .5
            else:
                cdrain = betap * cvds * (vgst - .5 * cvds)
                gm = betap * cvds
                gds = betap * (vgst - cvds) + la * bt * cvds * (vgst - .5 * cvds)
            gmbs = gm * arg
        if normal:
            dgs_, dbs_, dds_ = gm, gmbs, gds
        else:
            dgs_, dbs_, dds_ = -gm, -gmbs, gm + gds + gmbs
        ich = mode * cdrain
        # MosGroup.eval: linearised at the limited voltages, taken at the iterate
        new[0, i], new[1, i], new[2, i], new[3, i] = vbs, vgs, vds, von
        limited[i] = lim != 0.0
        dbs, dgs, dds = xbs - vbs, xgs - vgs, xds - vds
        val[i] = t * (ich + dgs_ * dgs + dds_ * dds + dbs_ * dbs)
        val[k + i] = t * (cbd + gbd * (dbs - dds))
        val[2 * k + i] = t * (cbs + gbs * dbs)
        der[i, 0], der[i, 1], der[i, 3] = dds_, dgs_, dbs_
        der[i, 2] = -(dgs_ + dds_ + dbs_)
        der[k + i, 0], der[k + i, 1], der[k + i, 2], der[k + i, 3] = -gbd, 0.0, 0.0, gbd
        der[2 * k + i, 0], der[2 * k + i, 1] = 0.0, 0.0
        der[2 * k + i, 2], der[2 * k + i, 3] = -gbs, gbs
    return reused
