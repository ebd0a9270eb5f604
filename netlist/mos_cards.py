"""The ``.model NAME NMOS|PMOS (...)`` card and the ``M`` instance's parameters (level 1).

Supported model parameters: VTO (VT0), KP, GAMMA, PHI, LAMBDA, IS, LD. Parameters that only
matter with a capacitance or with TOX (PB, MJ, MJSW, FC, JS, NSUB, NSS, TPG, U0) and the noise
parameters KF, AF are read and have no effect, as in ngspice without them. Parameters that add
charge or series resistance in ngspice's level 1 (TOX, CBD, CBS, CJ, CJSW, CGSO, CGDO, CGBO,
RD, RS, RSH) are refused when nonzero, TNOM when not 27; an unknown parameter is a warning
naming it, and ignored, as ngspice does. Instances take W, L and M (defaults 100 um, 100 um,
1, or ``.options defw= defl= defm=``).
"""

import warnings

from .errors import CnnpathWarning, NetlistError

DEFAULTS = {"vto": 0.0, "kp": 2e-5, "gamma": 0.0, "phi": 0.6, "lambda": 0.0, "is": 1e-14,
            "ld": 0.0}
"""The supported parameters and ngspice's defaults."""
INERT = ("pb", "mj", "mjsw", "fc", "js", "nsub", "nss", "tpg", "u0", "kf", "af")
"""Read without effect here (they need a capacitance, TOX, or a noise analysis)."""
REFUSED = ("tox", "cbd", "cbs", "cj", "cjsw", "cgso", "cgdo", "cgbo", "rd", "rs", "rsh")
"""Refused when nonzero: they add charge (TOX: Meyer gate capacitance) or series resistance."""
ALIASES = {"vt0": "vto", "uo": "u0"}
INSTANCE = {"w": 1e-4, "l": 1e-4, "m": 1.0}
"""Instance parameters and their defaults (ngspice's DEFW, DEFL, DEFM)."""
TYPES = ("nmos", "pmos")


def model_words(s):
    """``.model NAME TYPE (k=v ...)`` -> (name, type, text of the assignments); the
    parentheses are optional; a comma separates like a blank."""
    head = s.split(None, 3)
    if len(head) < 3:
        raise NetlistError(".model needs a name and a type (NMOS or PMOS)")
    name, kind = head[1], head[2]
    rest = head[3] if len(head) > 3 else ""
    if "(" in kind:  # ".model n nmos(vto=1)"
        kind, _, more = kind.partition("(")
        rest = "(" + more + " " + rest
    rest = rest.strip()
    if rest.startswith("("):
        if not rest.endswith(")"):
            raise NetlistError(f".model {name}: unbalanced parentheses")
        rest = rest[1:-1]
    return name, kind, rest.replace(",", " ")


def check_model(name, kind, pairs, where):
    """Validated ((name, value), ...) of a level-1 model from (name, float) pairs; warns
    (``CnnpathWarning``) about unknown parameters. ``where`` prefixes the warning."""
    if kind not in TYPES:
        raise NetlistError(f".model {name}: type {kind!r} is not supported (NMOS or PMOS)")
    out = []
    unknown = []
    for key, value in pairs:
        key = ALIASES.get(key, key)
        if key == "level":
            if value != 1:
                raise NetlistError(f".model {name}: LEVEL={value:g} is not supported "
                                   "(level 1 only)")
            continue
        if key in REFUSED:
            if value != 0:
                raise NetlistError(f".model {name}: {key.upper()}={value:g} is not supported "
                                   f"(no MOS capacitances or series resistances yet)")
            continue
        if key == "tnom":
            if value != 27:
                raise NetlistError(f".model {name}: TNOM={value:g} is not supported (27 only)")
            continue
        if key in INERT:
            continue
        if key not in DEFAULTS:
            unknown.append(key)
            continue
        if any(k == key for k, _ in out):
            raise NetlistError(f".model {name}: parameter {key.upper()} given twice")
        out.append((key, value))
    for key in unknown:
        warnings.warn(CnnpathWarning(f"{where}.model {name}: unrecognized parameter "
                                     f"({key}) - ignored"), stacklevel=2)
    values = dict(DEFAULTS, **dict(out))
    if values["phi"] <= 0:
        raise NetlistError(f".model {name}: PHI is not positive")
    if values["is"] <= 0:
        raise NetlistError(f".model {name}: IS must be positive")
    return tuple(out)


def check_instance_params(name, pairs):
    """Raise NetlistError for an instance parameter other than W, L, M."""
    for key, _ in pairs:
        if key not in INSTANCE:
            raise NetlistError(f"{name}: instance parameter {key.upper()} is not supported "
                               "(W, L, M)")


def instance_values(params, options):
    """W, L, M of an instance from its ``params``, else ``.options defw= defl= defm=``, else
    ngspice's defaults."""
    out = {k: float(options.get("def" + k, v)) for k, v in INSTANCE.items()}
    out.update(params)
    return out


def model_values(model):
    """Every supported parameter of ``model`` (a ``MosModel``), defaults filled in."""
    return dict(DEFAULTS, **dict(model.params))
