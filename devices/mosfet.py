"""Level-1 (Shichman-Hodges) MOSFETs as one group, following ngspice 39's mos1load.c.

Every instance is evaluated at once. The drain current has body effect (GAMMA, PHI) and
channel-length modulation (LAMBDA) and swaps source and drain when VDS < 0; the bulk-drain
and bulk-source junctions are ideal diodes (IS) with GMIN across them. No charge is stored:
without TOX ngspice has no gate capacitance, and the reader refuses the junction and overlap
capacitances. Voltages are in the device's own polarity (times TYPE, +1 NMOS, -1 PMOS).

The group is stateful as ngspice's device is: each load limits the new junction voltages
against the last load's (DEVfetlim, DEVlimvds, DEVpnjlim), the first load of a time point
extrapolates the voltages of the last two accepted points, the first load of an operating
point starts from VBS=-1, VGS=VTO, VDS=0 (MODEINITJCT), and an iterate whose load limited a
junction voltage is not converged. ``eval`` returns the device currents linearised at the
limited voltages and taken at the iterate, so a Newton update solves the same equations as
ngspice's companion model. For the system a MOSFET is three current rows over the inputs
(d, g, s, b): the channel (d to s), the bulk-drain diode (b to d) and the bulk-source diode
(b to s).
"""

import math

import numpy as np

from cnnpath.netlist.errors import NetlistError
from cnnpath.netlist.mos_cards import instance_values, model_values

from .mos_kernels import PARAMETERS, load_size, stamp_kernel

BOLTZ = 1.38064852e-23
CHARGE = 1.6021766208e-19
KOVERQ = BOLTZ / CHARGE
REFTEMP = 27.0 + 273.15
TEMP = 300.15  # ngspice's default circuit and nominal temperature (K)
MAX_EXP_ARG = 709.0

# per instance, what a load leaves for the next: its limited voltages and threshold
_STATE = ("vbs", "vgs", "vds", "von")
_VOLTAGES = _STATE[:3]
# the NumPy load evaluates the instances whose inputs moved apart when they are at most this
# fraction of all (gathering and scattering them costs more than a whole load above it)
PARTIAL = 0.125


def thermal_voltage():
    """kT/q at TEMP (ngspice's CONSTKoverQ times the temperature)."""
    return TEMP * KOVERQ


def temperature_parameters(polarity, vto, gamma, phi):
    """(tPhi, tVbi, tVto) of mos1temp.c at TEMP = TNOM (same arithmetic, so the few ulps of
    its round trip are kept)."""
    vtnom = TEMP * KOVERQ
    kt1 = BOLTZ * TEMP
    egfet1 = 1.16 - (7.02e-4 * TEMP * TEMP) / (TEMP + 1108)
    arg1 = -egfet1 / (kt1 + kt1) + 1.1150877 / (BOLTZ * (REFTEMP + REFTEMP))
    fact1 = TEMP / REFTEMP
    pbfact1 = -2 * vtnom * (1.5 * math.log(fact1) + CHARGE * arg1)
    pbfact = pbfact1  # the instance temperature is the nominal one
    phio = (phi - pbfact1) / fact1
    tphi = fact1 * phio + pbfact
    tvbi = vto - polarity * (gamma * np.sqrt(phi)) + polarity * .5 * (tphi - phi)
    tvto = tvbi + polarity * gamma * np.sqrt(tphi)
    return tphi, tvbi, tvto


def fetlim(vnew, vold, vto):
    """DEVfetlim: limit the change of a gate voltage near the threshold ``vto``.

    Only the instances the limiting may move are evaluated (a step larger than the small
    threshold, or a new voltage outside the window of its region); the others keep ``vnew``."""
    dist = np.abs(vold - vto)
    on = vold >= vto
    high = on & (vold >= vto + 3.5)
    may = (np.abs(vnew - vold) > dist + 1) | (high & (vnew < vto + 2)) | \
        (on & ~high & ((vnew < vto - .5) | (vnew > vto + 4))) | (~on & (vnew > vto + .5))
    idx = np.flatnonzero(may)
    if idx.size == len(vnew):
        return _fetlim(vnew, vold, vto)
    out = vnew.copy()
    if idx.size:
        out[idx] = _fetlim(vnew[idx], vold[idx], vto[idx])
    return out


def _fetlim(vnew, vold, vto):
    """``fetlim`` evaluated for every instance."""
    vtsthi = np.abs(2 * (vold - vto)) + 2
    vtstlo = np.abs(vold - vto) + 1
    vtox = vto + 3.5
    delv = vnew - vold
    on = vold >= vto
    high = on & (vold >= vtox)
    down = delv <= 0
    out = vnew.copy()
    c = high & down & (vnew >= vtox) & (-delv > vtstlo)
    out[c] = (vold - vtstlo)[c]
    c = high & down & (vnew < vtox)
    out[c] = np.maximum(vnew, vto + 2)[c]
    c = high & ~down & (delv >= vtsthi)
    out[c] = (vold + vtsthi)[c]
    mid = on & ~high
    c = mid & down
    out[c] = np.maximum(vnew, vto - .5)[c]
    c = mid & ~down
    out[c] = np.minimum(vnew, vto + 4)[c]
    c = ~on & down & (-delv > vtsthi)
    out[c] = (vold - vtsthi)[c]
    vtemp = vto + .5
    up = ~on & ~down
    c = up & (vnew <= vtemp) & (delv > vtstlo)
    out[c] = (vold + vtstlo)[c]
    c = up & (vnew > vtemp)
    out[c] = vtemp[c]
    return out


def limvds(vnew, vold):
    """DEVlimvds: limit the change of a drain-source voltage."""
    big = vold >= 3.5
    rise = vnew > vold
    return np.where(big, np.where(rise, np.minimum(vnew, 3 * vold + 2),
                                  np.where(vnew < 3.5, np.maximum(vnew, 2), vnew)),
                    np.where(rise, np.minimum(vnew, 4), np.maximum(vnew, -.5)))


def pnjlim(vnew, vold, vt, vcrit):
    """DEVpnjlim: (limited junction voltage, True where it was limited)."""
    lim = (vnew > vcrit) & (np.abs(vnew - vold) > vt + vt)
    if lim.any():
        with np.errstate(divide="ignore", invalid="ignore"):
            arg = (vnew - vold) / vt
            pos = vold > 0
            up = np.log(np.where(lim & pos & (arg > 0), arg - 2, 1.0))
            down = np.log(np.where(lim & pos & (arg <= 0), 2 - arg, 1.0))
            a = np.where(arg > 0, vold + vt * (2 + up), vold - vt * (2 + down))
            b = vt * np.log(np.where(lim & ~pos, vnew / vt, 1.0))
        out = np.where(lim, np.where(pos, a, b), vnew)
    else:  # nothing forward-biased moved far: the common case
        out = vnew
    floor = np.where(vold > 0, -vold - 1, 2 * vold - 1)
    low = ~lim & (vnew < 0) & (vnew < floor)
    out = np.where(low, floor, out)
    return out, lim | low


def junction(v, isat, vt, gmin):
    """Ideal diode with GMIN across it: (current, conductance), as mos1load.c."""
    ev = np.exp(np.minimum(MAX_EXP_ARG, v / vt))
    off = v <= -3 * vt
    g = np.where(off, gmin, isat * ev / vt + gmin)
    i = np.where(off, gmin * v - isat, isat * (ev - 1) + gmin * v)
    return i, g


def channel(vgs, vds, vbs, beta, lam, gamma, tphi, tvbi, polarity):
    """Shichman-Hodges drain current in normal mode (vds >= 0 after the swap):
    (cdrain, gm, gds, gmbs, von)."""
    sphi = np.sqrt(tphi)
    with np.errstate(invalid="ignore"):
        sarg = np.where(vbs <= 0, np.sqrt(np.maximum(tphi - vbs, 0.0)),
                        np.maximum(0, sphi - vbs / (sphi + sphi)))
        arg = np.where(sarg <= 0, 0.0, gamma / np.where(sarg <= 0, 1.0, sarg + sarg))
    von = tvbi * polarity + gamma * sarg
    vgst = vgs - von
    on = vgst > 0
    betap = beta * (1 + lam * vds)
    sat = vgst <= vds
    cdrain = np.where(sat, betap * vgst * vgst * .5, betap * vds * (vgst - .5 * vds))
    gm = np.where(sat, betap * vgst, betap * vds)
    gds = np.where(sat, lam * beta * vgst * vgst * .5,
                   betap * (vgst - vds) + lam * beta * vds * (vgst - .5 * vds))
    gmbs = gm * arg  # ngspice's: gamma / (2 sarg), the exact slope for vbs <= 0 only
    return (np.where(on, cdrain, 0.0), np.where(on, gm, 0.0), np.where(on, gds, 0.0),
            np.where(on, gmbs, 0.0), von)


def _same_bits(x, y):
    """Whether two float arrays hold the same bits."""
    return x.shape == y.shape and np.array_equal(x.view(np.int64), y.view(np.int64))


def pack(group):
    """(nodes (k, 4): d, g, s, b; parameters (k, 9): ``PARAMETERS``) of the compiled load, a
    row per instance (two streams of memory rather than thirteen); nodes int32 when they
    fit."""
    nodes = np.stack([group.d, group.g, group.s, group.b], axis=1)
    if nodes.size and nodes.max() < 2 ** 31:
        nodes = nodes.astype(np.int32)
    return (np.ascontiguousarray(nodes),
            np.ascontiguousarray(np.stack([getattr(group, n) for n in PARAMETERS], axis=1)))


class MosGroup:
    """All level-1 MOSFETs: per instance ``d, g, s, b`` unknowns (-1 ground) and parameter
    arrays; ``pos``, ``neg``, ``vin`` list the three current rows per instance (channel,
    bulk-drain, bulk-source) in the form the system stamps."""

    def __init__(self, names, d, g, s, b, polarity, w, l, m, vto, kp, gamma, phi, lam,
                 isat, ld, gmin=1e-12):
        self.instances = list(names)
        self.d, self.g, self.s, self.b = (np.asarray(a, np.int64) for a in (d, g, s, b))
        f = [np.asarray(a, float) for a in (polarity, w, l, m, vto, kp, gamma, phi, lam, isat,
                                             ld)]
        self.type, self.w, self.l, self.m, self.vto, self.kp, self.gamma, self.phi, \
            self.lam, self.isat, self.ld = f
        self.gmin = gmin
        self.vt = thermal_voltage()
        self.tphi, self.tvbi, self.tvto = temperature_parameters(self.type, self.vto,
                                                                  self.gamma, self.phi)
        self.beta = self.kp * self.m * self.w / (self.l - 2 * self.ld)
        self.sat_cur = self.m * self.isat
        self.vcrit = self.vt * np.log(self.vt / (math.sqrt(2) * self.m * self.isat))
        k = len(self.instances)
        self.names = [f"{n}:{part}" for part in ("channel", "bd", "bs") for n in self.instances]
        self.pos = np.concatenate([self.d, self.b, self.b])
        self.neg = np.concatenate([self.s, self.d, self.s])
        self.vin = np.tile(np.stack([self.d, self.g, self.s, self.b], axis=1), (3, 1))
        self._k = k
        self.state0 = {name: np.zeros(k) for name in _STATE}
        self.state1 = {name: np.zeros(k) for name in _STATE}
        self.state2 = {name: np.zeros(k) for name in _STATE}
        self.init = None  # ("jct",) or ("pred", xfact) for the next load only
        self.limited = np.zeros(k, bool)

    # ``loader(loads, ahead=0.0)`` -> the compiled load or None (``devices.mos_kernels.
    # load_kernel`` with the engine's switch, handed down by ``use_kernel``); None: the NumPy
    # load only
    kernel_loader = None
    _packed = None  # (nodes (k, 4), parameters (k, 9)) of the compiled load, on its first use

    # (pos, neg, slots, take, npos, n, nnz): the rows' residual and Jacobian data the compiled
    # load forms in the same call (``fuse_stamps``), None: not formed by the load
    _stamps = None
    _fused = None  # (val, der, residual, Jacobian data) of the last compiled load with them
    # each instance's inputs at its last evaluation (k, 10: the voltages it limited, the
    # state it limited them against, the threshold it read, the iterate's voltages; after
    # a NumPy load the ten arrays of its instances, held); the
    # row currents (3k,) and derivatives (3k, 4) of the last load, kept and rewritten in
    # place for the instances evaluated; and that load's (new state (4, k), limited) where
    # ``_kin`` holds every instance's inputs, else None
    _kin = None
    _rows = None
    _kept = None
    reused = 0  # instances that kept their last results, summed over the loads

    def fuse_stamps(self, n, nnz, pos, neg, slots, take, npos):
        """Let the compiled load also form the rows' residual part (n,) and Jacobian data
        (nnz,), as ``mos_jit.load_stamp`` defines them; ``fused_residual`` and
        ``fused_jacobian`` then hand them out for that load's ``val`` and ``der``."""
        self._stamps = (pos, neg, slots, take, npos, n, nnz)

    def fused_residual(self, val):
        """The residual part the compiled load formed with ``val``, else None."""
        f = self._fused
        return f[2] if f is not None and f[0] is val else None

    def fused_jacobian(self, der):
        """The Jacobian data the compiled load formed with ``der``, else None. Handed out
        once: the caller may add to the array, and a second call gives None (the data is
        then formed anew from ``der``)."""
        f = self._fused
        if f is None or f[1] is not der or f[3] is None:
            return None
        self._fused = f[:3] + (None,)
        return f[3]

    def use_kernel(self, loader):
        """Take the compiled load from ``loader(loads)`` when it gives one (the engine's)."""
        self.kernel_loader = loader

    def expect(self, loads):
        """The run ahead does at least ``loads`` loads (a lower bound): the loader may take
        the compiled load now rather than after the NumPy code has done them."""
        if self.kernel_loader is not None and loads > 0:
            self.kernel_loader(0.0, ahead=loads * load_size(self._k))

    def __len__(self):
        return self._k

    def structural_zeros(self):
        """(3k, 4) bool: the entries of ``eval``'s derivative array that are zero at every
        load (the bulk-drain row's gate and source columns, the bulk-source row's drain and
        gate columns)."""
        k = self._k
        zero = np.zeros((3 * k, 4), bool)
        zero[k:2 * k, 1:3] = True
        zero[2 * k:, 0:2] = True
        return zero

    # ------------------------------------------------------------ states
    def start_transient(self, x_ext=None):
        """The histories at t = 0 are the operating point's last load (dctran.c), or with
        ``x_ext``, the UIC vector, a load at its voltages (MOS1getic, then MODEINITJCT
        under UIC: no limiting)."""
        if x_ext is not None:
            vbs, vgs, vds = self._voltages(x_ext)
            s0 = self.state0
            s0["vbs"], s0["vgs"], s0["vds"] = vbs, vgs, vds
            s0["von"] = self.evaluate(vbs, vgs, vds)["von"]
            self.init = None
        for name in _STATE:
            self.state1[name] = self.state0[name].copy()
            self.state2[name] = self.state0[name].copy()

    def accept(self):
        """An accepted time point: its last load becomes the newest history."""
        self.state2 = self.state1
        self.state1 = {name: v.copy() for name, v in self.state0.items()}

    def entry_state(self):
        """What the next load reads besides the iterate: how it starts (``init``) and the three
        states' arrays, held, not copied (a load or an accepted point replaces an array,
        never changes one)."""
        return self.init, tuple(st[name] for st in (self.state0, self.state1, self.state2)
                                for name in _STATE)

    @staticmethod
    def same_entry(a, b):
        """Whether two ``entry_state`` states are the same bit for bit (-0.0 is not 0.0)."""
        return a[0] == b[0] and all(x is y or _same_bits(x, y) for x, y in zip(a[1], b[1]))

    def exit_state(self):
        """What the last load left for the next: its state and which instances it limited."""
        return tuple(self.state0[name] for name in _STATE), self.limited

    def restore(self, left):
        """Take up an ``exit_state`` again, as if the load that left it had just run."""
        arrays, self.limited = left
        self.state0 = dict(zip(_STATE, arrays))
        self.init = None

    # ------------------------------------------------------------ evaluation
    def _voltages(self, x_ext):
        t = self.type
        vs = x_ext[self.s]
        return t * (x_ext[self.b] - vs), t * (x_ext[self.g] - vs), t * (x_ext[self.d] - vs)

    def _inputs(self, vx, init):
        """(v, old): the voltages this load limits (the iterate's ``vx``, or with ``init``
        ("pred", xfact) the extrapolation of the last two accepted points) and the state
        they are limited against (the last load's, or the newest accepted point's)."""
        if init is None:
            return vx, tuple(self.state0[name] for name in _VOLTAGES)
        xfact = init[1]
        old = tuple(self.state1[name] for name in _VOLTAGES)
        return tuple((1 + xfact) * o - xfact * self.state2[name]
                     for o, name in zip(old, _VOLTAGES)), old

    def _limit(self, vbs, vgs, vds, old, von, idx=None):
        """(vbs, vgs, vds, limited) of the instances ``idx`` (None: all) after limiting these
        voltages against the state ``old`` (vbs, vgs, vds) and threshold ``von``."""
        ovbs, ovgs, ovds = old
        vcrit = self.vcrit if idx is None else self.vcrit[idx]
        vds_in = vds
        vgd = vgs - vds
        vgdo = ovgs - ovds
        fwd = ovds >= 0
        vgs_f = fetlim(vgs, ovgs, von)
        vds_f = limvds(vgs_f - vgd, ovds)
        vgd_r = fetlim(vgd, vgdo, von)
        vds_r = -limvds(-(vgs - vgd_r), -ovds)
        vds = np.where(fwd, vds_f, vds_r)
        vgs = np.where(fwd, vgs_f, vgd_r + vds_r)
        vbs_n, lim_n = pnjlim(vbs, ovbs, self.vt, vcrit)
        # as mos1load.c: VBD from the voltages before the FET limiting
        vbd_r, lim_r = pnjlim(vbs - vds_in, ovbs - ovds, self.vt, vcrit)
        normal = vds >= 0
        vbs = np.where(normal, vbs_n, vbd_r + vds)
        return vbs, vgs, vds, np.where(normal, lim_n, lim_r)

    def evaluate(self, vbs, vgs, vds, idx=None):
        """Device equations at these (polarity-normalised) voltages of the instances ``idx``
        (None: all): a dict with the channel current ``ich`` (d to s) and its derivatives
        ``d_vgs``, ``d_vds``, ``d_vbs``, the diode currents ``cbd``, ``cbs`` (bulk to drain,
        source), their conductances ``gbd``, ``gbs``, and the threshold ``von``."""
        sat_cur, beta, lam, gamma, tphi, tvbi, typ = (
            a if idx is None else a[idx] for a in (self.sat_cur, self.beta, self.lam,
                                                   self.gamma, self.tphi, self.tvbi, self.type))
        vbd = vbs - vds
        vgd = vgs - vds
        cbs, gbs = junction(vbs, sat_cur, self.vt, self.gmin)
        cbd, gbd = junction(vbd, sat_cur, self.vt, self.gmin)
        normal = vds >= 0
        mode = np.where(normal, 1.0, -1.0)
        cdrain, gm, gds, gmbs, von = channel(np.where(normal, vgs, vgd), vds * mode,
                                             np.where(normal, vbs, vbd), beta, lam, gamma,
                                             tphi, tvbi, typ)
        # normal: ich = cdrain(vgs, vds, vbs); reverse: ich = -cdrain(vgd, -vds, vbd)
        d_vgs = np.where(normal, gm, -gm)
        d_vbs = np.where(normal, gmbs, -gmbs)
        d_vds = np.where(normal, gds, gm + gds + gmbs)
        return dict(ich=mode * cdrain, d_vgs=d_vgs, d_vds=d_vds, d_vbs=d_vbs, cbd=cbd,
                    cbs=cbs, gbd=gbd, gbs=gbs, von=von)

    def eval(self, x_ext):
        """Row currents (3k,) and their derivatives (3k, 4) over (d, g, s, b) at the iterate
        ``x_ext`` (ground last), linearised at this load's limited voltages. An instance whose
        inputs (``_inputs``, the threshold ``von`` it reads, the iterate's voltages) are the
        bits of its last evaluation keeps that evaluation's results. The two arrays are new
        objects at each load but may share the kept rows the next load rewrites: read them
        before the next load (the engine does; a caller keeping them copies)."""
        kernel = None if self.kernel_loader is None else self.kernel_loader(load_size(self._k))
        if kernel is not None:
            return self._eval_compiled(kernel, x_ext)
        self._fused = None
        vx = self._voltages(x_ext)
        init, self.init = self.init, None
        k = self._k
        if init is not None and init[0] == "jct":  # the operating point's junction start
            lim = (np.full(k, -1.0), self.type * self.tvto, np.zeros(k), np.ones(k, bool))
            self._kept = None
            return self._keep(self._evaluated(vx, lim), None)
        v, old = self._inputs(vx, init)
        von = self.state0["von"]
        key = v + old + (von,) + vx  # held, not copied: no load changes these arrays
        idx = None if self._kept is None else np.flatnonzero(self._moved(key))
        if idx is None or idx.size > k * PARTIAL:
            return self._keep(self._evaluated(vx, self._limit(*v, old, von)), key)
        new, limited = (a.copy() for a in self._kept)
        val, der = self._rows
        if idx.size:
            part = self._evaluated(tuple(a[idx] for a in vx), self._limit(
                *(a[idx] for a in v), tuple(a[idx] for a in old), von[idx], idx), idx)
            rows = np.concatenate([idx, idx + k, idx + 2 * k])
            new[:, idx], limited[idx], val[rows], der[rows] = part
        self.reused += k - idx.size
        return self._keep((new, limited, val, der), key)

    def _moved(self, key):
        """(k,) bool: where the ten inputs ``key`` are not the bits of the kept ones (``_kin``:
        the NumPy load's ten arrays, or the compiled load's (k, 10) array)."""
        kept = self._kin if isinstance(self._kin, tuple) else self._kin.T
        moved = np.zeros(self._k, bool)
        for a, b in zip(key, kept):
            moved |= a.view(np.int64) != b.view(np.int64)
        return moved

    def _evaluated(self, vx, limited, idx=None):
        """(new state (4, m), limited flags, row currents (3m,), derivatives (3m, 4)) of the
        instances ``idx`` (None: all), at the iterate's voltages ``vx`` and the limited
        voltages and flags ``limited``."""
        vbs, vgs, vds, lim = limited
        e = self.evaluate(vbs, vgs, vds, idx)
        dbs, dgs, dds = vx[0] - vbs, vx[1] - vgs, vx[2] - vds
        t = self.type if idx is None else self.type[idx]
        ich = e["ich"] + e["d_vgs"] * dgs + e["d_vds"] * dds + e["d_vbs"] * dbs
        cbd = e["cbd"] + e["gbd"] * (dbs - dds)
        cbs = e["cbs"] + e["gbs"] * dbs
        val = np.concatenate([t * ich, t * cbd, t * cbs])
        m = len(vbs)
        der = np.zeros((3 * m, 4))
        gv, dv, bv = e["d_vgs"], e["d_vds"], e["d_vbs"]
        der[:m, 0], der[:m, 1], der[:m, 3] = dv, gv, bv
        der[:m, 2] = -(gv + dv + bv)
        der[m:2 * m, 0], der[m:2 * m, 3] = -e["gbd"], e["gbd"]
        der[2 * m:, 2], der[2 * m:, 3] = -e["gbs"], e["gbs"]
        return np.stack([vbs, vgs, vds, e["von"]]), lim, val, der

    def _keep(self, out, key):
        """Take up a load's results (new state (4, k), limited flags, row currents,
        derivatives; ``key``: its instances' inputs, None after a junction start, whose
        results are not kept for reuse): the state and flags, then (val, der) as new
        objects over the kept rows."""
        new, self.limited, val, der = out
        for j, name in enumerate(_STATE):
            self.state0[name] = new[j]
        self._rows = (val, der)
        if key is not None:
            self._kin, self._kept = key, (new, self.limited)
        return val.view(), der.view()

    def _eval_compiled(self, kernel, x_ext):
        """``eval`` by the compiled load (``devices.mos_kernels``): the same numbers."""
        init, self.init = self.init, None
        mode, xfact = (0, 0.0) if init is None else (1, 0.0) if init[0] == "jct" \
            else (2, float(init[1]))
        k = self._k
        if self._packed is None:  # the kernel's node and parameter arrays, stacked once
            self._packed = pack(self)
        nodes, par = self._packed
        s0, s1, s2 = self.state0, self.state1, self.state2
        if self._kin is None:
            self._kin = np.empty((k, 10))
        elif isinstance(self._kin, tuple):  # the NumPy load's ten arrays
            self._kin = np.stack(self._kin, axis=1)
        keep = self._kept is not None and mode != 1
        if keep:  # the kept instances' results stay where they are
            val, der = self._rows
            new, limited = (a.copy() for a in self._kept)
        else:
            val, der = np.empty(3 * k), np.empty((3 * k, 4))
            new, limited = np.empty((4, k)), np.empty(k, bool)
        args = (mode, xfact, np.ascontiguousarray(x_ext, float), nodes, par,
                s0["vbs"], s0["vgs"], s0["vds"], s0["von"], s1["vbs"], s1["vgs"], s1["vds"],
                s1["von"], s2["vbs"], s2["vgs"], s2["vds"], s2["von"], self.vt, self.gmin,
                new, limited, val, der, self._kin, keep)
        stamp = None if self._stamps is None else stamp_kernel()
        if stamp is None:
            self._fused = None
            self.reused += kernel(*args)
        else:
            pos, neg, slots, take, npos, n, nnz = self._stamps
            f, jac = np.empty(n), np.empty(nnz)  # zeros in the call
            self.reused += stamp(*args, pos, neg, f, slots, take, npos, jac)
        self._kept = None
        out = self._keep((new, limited, val, der), None if mode == 1 else self._kin)
        if stamp is not None:
            self._fused = out + (f, jac)
        return out

    def converged(self):
        """False when the last load limited a junction voltage (ngspice's CKTnoncon).

        MOS1convTest has no effect in ngspice 39: CKTconvTest returns OK whether a device
        failed or not, and NIiter overwrites CKTnoncon with that return value, so only the
        limiting flag of the load and the node test decide."""
        return not self.limited.any()


def group_mosfets(elements, models, index_of, options=None, source=None):
    """The ``MosGroup`` of the M elements (None when there are none). ``models`` maps a name
    to its ``netlist.model.MosModel``; ``index_of(node) -> unknown index (-1 ground)``;
    ``options`` the circuit's (gmin, defw, defl, defm); ``source`` names the file in errors."""
    options = options or {}

    def error(e, message):
        return NetlistError(f"{e.name}: {message}", file=source, line=e.line or None)

    if not elements:
        return None
    cols = {k: [] for k in ("polarity", "w", "l", "m", "vto", "kp", "gamma", "phi", "lambda",
                            "is", "ld")}
    nodes = [[], [], [], []]
    for e in elements:
        model = models.get(e.model)
        if model is None:
            raise error(e, f"unknown model {e.model!r} (no .model card)")
        inst = instance_values(e.params, options)
        values = model_values(model)
        if not inst["l"] - 2 * values["ld"] > 0:
            raise error(e, "effective channel length L - 2*LD is not positive")
        if not (inst["w"] > 0 and inst["m"] > 0):
            raise error(e, "W and M must be positive")
        cols["polarity"].append(1.0 if model.polarity == "nmos" else -1.0)
        for k in ("w", "l", "m"):
            cols[k].append(float(inst[k]))
        for k in ("vto", "kp", "gamma", "phi", "lambda", "is", "ld"):
            cols[k].append(float(values[k]))
        for j in range(4):
            nodes[j].append(index_of(e.nodes[j]))
    c = cols
    return MosGroup([e.name for e in elements], *nodes, c["polarity"], c["w"], c["l"], c["m"],
                    c["vto"], c["kp"], c["gamma"], c["phi"], c["lambda"], c["is"], c["ld"],
                    gmin=float(options.get("gmin", 1e-12)))
