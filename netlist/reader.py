"""Read the SPICE netlist subset of docs/netlist.md into a ``netlist.model.Circuit``.

Reading is three passes over the text: logical cards (comments, ``+`` continuations,
skipped blocks), scopes (top level and ``.subckt`` bodies), then cards per scope with
``.param`` cards first, so a parameter may be used above the line that defines it.
"""

import math
import os
import re
from dataclasses import fields
from pathlib import Path

from . import columns, expr, mos_cards
from .columns import Columns, unique_names
from .errors import NetlistError
from .flatten import check_instances, check_models, make_element, paused_gc
from .limits import check_memory, netlist_bytes
from .model import Circuit, Exp, MosModel, Pulse, Pwl, Sin, Subckt, Tran
from .units import is_number, parse_value

_TOK = re.compile(r"\{[^{}]*\}|=|[^\s={}]+|[{}]")
"""Card tokens: a ``{...}`` group, ``=``, or a run of other non-blank characters."""
_SRC_TOK = re.compile(r"\{[^{}]*\}|[^\s(),{}]+|[{}]")
"""Source tokens: parentheses and commas only separate."""
_IC = re.compile(r"v\s*\(\s*([^\s()=]+)\s*\)\s*=\s*(\{[^{}]*\}|[^\s{}=]+)")
_NAME = re.compile(r"[a-z_][a-z0-9_]*\Z")

SKIPPED = (".print", ".plot", ".probe", ".meas", ".measure")
"""Output cards that are read past with a note (the rawfile holds what ``.save`` lists)."""
OPTION_FLOATS = ("reltol", "abstol", "vntol", "chgtol", "trtol", "gmin", "defw", "defl", "defm")
OPTION_INTS = ("itl4", "maxord", "gminsteps", "srcsteps")
OPTION_FLAGS = ("klu", "sparse", "noopiter")
METHODS = ("trap", "gear")
WAVES = {"pulse": Pulse, "pwl": Pwl, "sin": Sin, "sine": Sin, "exp": Exp}
"""Waveform keywords of I and V sources."""


RAWFILE_HEAD = (b"Title:", b"Date:", b"Plotname:", b"Flags:", b"No. Variables:")
"""How a SPICE rawfile (ngspice's or cnnpath's, ascii or binary) begins: not a netlist."""


def read_file(path):
    """Read the netlist file at ``path``; NetlistError names the file when it cannot be read,
    when it is a rawfile (simulation output), or when reading it would need more memory than
    the machine has (``limits.check_memory``)."""
    try:
        with open(path, "rb") as f:
            head = f.read(512)
            size = os.fstat(f.fileno()).st_size
    except OSError as e:
        raise NetlistError(f"cannot read netlist: {e.strerror or e}", file=str(path)) from None
    lines = head.split(b"\n")[:len(RAWFILE_HEAD)]
    if len(lines) >= 3 and all(ln.strip().startswith(RAWFILE_HEAD) for ln in lines[:3]):
        raise NetlistError("not a SPICE netlist: this is a rawfile (simulation output; read "
                           "it with cnnpath.read_raw)", file=str(path))
    check_memory(netlist_bytes(size), f"the netlist ({size} bytes)", file=str(path))
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise NetlistError(f"cannot read netlist: {e.strerror or e}", file=str(path)) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    del data  # a large netlist: its bytes are not kept while it is read
    return read_text(text, source=str(path))


def read_text(text, source="<string>"):
    """Read netlist ``text``; ``source`` names it in error messages and ``Circuit.source``."""
    with paused_gc():
        return _Reader(source).read(text)


_SAVE_PAREN = re.compile(r"\s*([(,])\s*|\s*(\))")
_SAVE_VEC = re.compile(r"([vi])\(([^()]+)\)\Z")


def save_vectors(card):
    """The vector names a ``.save`` card lists, as ngspice 39 reads them: ``v(a)`` and a bare
    ``a`` save node a, ``v(a,b)`` nodes a and b, ``i(v1)`` and ``v1#branch`` the current of
    source v1; ``all`` (and ``allv``) every vector. Ground is dropped; ``alli``, ``allp`` and
    ``@dev[param]`` are refused (device currents and parameters are not computed)."""
    out = []
    for tok in _SAVE_PAREN.sub(r"\1\2", card).split()[1:]:
        if tok in ("all", "allv"):
            out.append("all")
        elif tok in ("alli", "allp") or "@" in tok:
            raise NetlistError(f".save {tok}: device currents and parameters (alli, allp, "
                               "@dev[param]) are not supported; save node voltages v(n) and "
                               "source currents i(vname)")
        elif (m := _SAVE_VEC.match(tok)) and (m[1] == "v" or "," not in m[2]):
            out.extend(f"{m[1]}({_node(n)})" for n in m[2].split(",")
                       if n and _node(n) != "0")
        elif tok.endswith("#branch"):
            out.append(f"i({tok[:-len('#branch')]})")
        elif _node(tok) != "0":
            out.append(f"v({tok})")
    return out


def _node(name):
    return "0" if name == "gnd" else name


def _cut_dollar(s):
    """Cut a ``$`` comment: one that starts the line or follows a blank."""
    i = s.find("$")
    while i >= 0:
        if i == 0 or s[i - 1] in " \t":
            return s[:i]
        i = s.find("$", i + 1)
    return s


class _Scope:
    """Cards of the top level or of one ``.subckt`` body."""

    def __init__(self, line=0, header=None):
        self.line = line
        self.header = header
        self.cards = []


class _Reader:
    def __init__(self, source):
        self.source = source
        self.notes = []
        self.params = {}
        self.numbers = {}
        self.models = {}

    def error(self, message, line=None):
        return NetlistError(message, file=self.source, line=line)

    # ------------------------------------------------------------ pass 1 and 2

    def cards(self, lines):
        """Logical cards ``[line, text]`` (lower case) after the title, up to ``.end``."""
        cards = []
        control = 0
        for number in range(1, len(lines)):
            s = lines[number]
            if ";" in s:
                s = s[:s.index(";")]
            if "$" in s:
                s = _cut_dollar(s)
            s = s.strip()
            if not s or s[0] == "*":
                continue
            s = s.lower()
            if control:
                if s.split(None, 1)[0] == ".endc":
                    control = 0
                continue
            if s[0] == "+":
                if not cards:
                    raise self.error("continuation line with nothing to continue", number + 1)
                cards[-1][1] += " " + s[1:]
                continue
            if s[0] == ".":
                word = s.split(None, 1)[0]
                if word == ".end":
                    break
                if word == ".control":
                    control = number + 1
                    self.notes.append(f"line {number + 1}: .control block skipped")
                    continue
            cards.append([number + 1, s])
        if control:
            raise self.error("unclosed .control block (no .endc)", control)
        return cards

    def scopes(self, cards):
        """Split cards into the top scope and ``.subckt`` scopes (name -> scope)."""
        top = _Scope()
        defs = {}
        stack = []
        for card in cards:
            line, s = card
            if s[0] == "." and (s.startswith(".subckt") or s.startswith(".ends")):
                words = s.split()
                if words[0] == ".subckt":
                    if len(words) < 2:
                        raise self.error(".subckt needs a name", line)
                    if words[1] in defs or any(d.header[1] == words[1] for d in stack):
                        raise self.error(f"subcircuit {words[1]!r} defined twice", line)
                    stack.append(_Scope(line, (line, words[1], s)))
                    continue
                if words[0] == ".ends":
                    if not stack:
                        raise self.error(".ends without .subckt", line)
                    scope = stack.pop()
                    name = scope.header[1]
                    if len(words) > 1 and words[1] != name:
                        raise self.error(f".ends {words[1]} closes .subckt {name}", line)
                    defs[name] = scope
                    continue
            (stack[-1] if stack else top).cards.append(card)
        if stack:
            raise self.error(f"unclosed .subckt {stack[-1].header[1]} (no .ends)",
                             stack[-1].line)
        return top, defs

    # ------------------------------------------------------------ values

    def value(self, tok, keep=frozenset(), bare=False):
        """A float, or (inside a subckt, using its params ``keep``) a folded AST."""
        if tok[0] == "{" or (bare and not is_number(tok)):
            text = tok[1:-1] if tok[0] == "{" else tok
            if tok[0] == "{" and (len(tok) < 2 or tok[-1] != "}"):
                raise NetlistError(f"unbalanced braces in {tok!r}")
            ast = expr.fold(expr.parse(text, self.params, expr.PARAM), self.params, keep)
            if ast[0] == "num":
                return ast[1]
            if expr.nodes_of(ast):
                raise NetlistError(f"{{{text}}}: only B sources may use node voltages")
            return ast
        return self.number_token(tok)

    def number_token(self, tok):
        """A plain SPICE number (memoised: large netlists repeat a few values)."""
        v = self.numbers.get(tok)
        if v is None:
            try:
                v = self.numbers[tok] = parse_value(tok)
            except ValueError:
                raise NetlistError(f"malformed number {tok!r}") from None
        return v

    def dc_value(self, tok, keep):
        """A source's DC value: a constant, or inside a subckt an AST of its parameters."""
        return self.value(tok, keep) if keep else self.number(tok, "DC value")

    def number(self, tok, what):
        v = self.value(tok)
        if not isinstance(v, float):
            raise NetlistError(f"{what} must be a constant, got {tok!r}")
        return v

    def pairs(self, toks):
        """``[params:] k=v ...`` -> [(k, token)], names checked, no repeats."""
        out = []
        i = 1 if toks and toks[0] == "params:" else 0
        while i < len(toks):
            if i + 2 >= len(toks) or toks[i + 1] != "=" or toks[i + 2] == "=":
                raise NetlistError(f"expected name=value, found {' '.join(toks[i:i + 3])!r}")
            name, tok = toks[i], toks[i + 2]
            if not _NAME.match(name) or name in expr.FUNCTIONS or name == "pwl":
                raise NetlistError(f"bad parameter name {name!r}")
            if any(name == k for k, _ in out):
                raise NetlistError(f"parameter {name!r} given twice")
            out.append((name, tok))
            i += 3
        return out

    # ------------------------------------------------------------ elements

    def element(self, line, s, keep):
        kind = s[0].upper()
        if kind in "RC":
            if "{" not in s:
                toks = s.split()
                if len(toks) == 4:  # the common case, kept short: grids have 10^4 of these
                    a, b = toks[1], toks[2]
                    return make_element(toks[0], kind, ("0" if a == "gnd" else a,
                                                        "0" if b == "gnd" else b),
                                        self.number_token(toks[3]), line=line)
            else:
                toks = _TOK.findall(s)
            return self.simple(line, kind, toks, 2, keep)
        if kind == "G":
            toks = _TOK.findall(s) if "{" in s else s.split()
            return self.simple(line, kind, toks, 4, keep)
        if kind == "X":
            return self.instance(line, s, keep)
        if kind in "IV":
            return self.waveform_source(line, kind, s, keep)
        if kind == "B":
            return self.bsource(line, s, keep)
        if kind == "M":
            return self.mosfet(line, s, keep)
        raise NetlistError(f"unknown element type {s[0]!r} in {s.split()[0]!r}")

    def simple(self, line, kind, toks, n_nodes, keep):
        name = toks[0]
        if len(toks) < n_nodes + 2:
            raise NetlistError(f"{name}: expected {n_nodes} nodes and a value")
        if len(toks) > n_nodes + 2:
            raise NetlistError(f"{name}: unexpected {toks[n_nodes + 2]!r}")
        nodes = tuple(_node(n) for n in toks[1:n_nodes + 1])
        return make_element(name, kind, nodes, self.value(toks[n_nodes + 1], keep), line=line)

    def waveform_source(self, line, kind, s, keep=frozenset()):
        toks = _without_ac(_SRC_TOK.findall(s))
        name = toks[0]
        if len(toks) < 4:
            raise NetlistError(f"{name}: expected 2 nodes and a value or waveform")
        rest = toks[3:]
        dc, wave, i = None, None, 0
        if rest[0] == "dc":
            if len(rest) < 2:
                raise NetlistError(f"{name}: DC needs a value")
            dc, i = self.dc_value(rest[1], keep), 2
        elif rest[0] not in WAVES:
            dc, i = self.dc_value(rest[0], keep), 1
        if i < len(rest):
            shape = rest[i]
            if shape not in WAVES:
                raise NetlistError(f"{name}: unexpected {shape!r}")
            label = WAVES[shape].__name__.upper()
            args = [self.number(t, f"{label} value") for t in rest[i + 1:]]
            wave = _wave(name, WAVES[shape], label, args)
            if dc is None:
                dc = _wave_at_zero(wave)
        return make_element(name, kind, (_node(toks[1]), _node(toks[2])), dc, wave, line=line)

    def bsource(self, line, s, keep):
        parts = s.split(None, 3)
        name = parts[0]
        rest = parts[3].strip() if len(parts) == 4 else ""
        body = rest[1:].lstrip()
        if not rest or rest[0] not in "iv" or not body.startswith("="):
            raise NetlistError(f"{name}: expected 2 nodes and I=expression or V=expression")
        # ngspice deletes every brace of a B expression (they group nothing: {a+b}*2 is
        # a+b*2) and substitutes the parameters; the B-source parser reads the rest
        text = body[1:].replace("{", " ").replace("}", " ").strip()
        ast = expr.fold(expr.parse(text, self.params), self.params, keep)
        return make_element(name, "B", (_node(parts[1]), _node(parts[2])), ex=ast,
                            btype=rest[0].upper(), line=line)

    def instance(self, line, s, keep):
        if "=" in s or "{" in s or "params:" in s:
            toks = _TOK.findall(s.replace("params:", " params: "))
        else:
            toks = s.split()
        k = _split_params(toks)
        name = toks[0]
        if k < 2:
            raise NetlistError(f"{name}: expected nodes and a subcircuit name")
        params = tuple((p, self.value(tok, keep, bare=True)) for p, tok in self.pairs(toks[k:]))
        return make_element(name, "X", tuple([_node(n) for n in toks[1:k - 1]]),
                            subckt=toks[k - 1], params=params, line=line)

    def mosfet(self, line, s, keep):
        """``Mname d g s b model [W=..] [L=..] [M=..]``."""
        toks = _TOK.findall(s)
        k = _split_params(toks)
        name = toks[0]
        if k != 6:
            raise NetlistError(f"{name}: expected 4 nodes (d g s b) and a model name"
                               + (f", found {' '.join(toks[1:k])!r}" if k > 1 else ""))
        params = tuple((p, self.value(tok, keep, bare=True)) for p, tok in self.pairs(toks[k:]))
        mos_cards.check_instance_params(name, params)
        return make_element(name, "M", tuple(_node(n) for n in toks[1:5]), params=params,
                            model=toks[5], line=line)

    def model_card(self, line, s):
        """A ``.model`` card (top level or a .subckt body: one name space)."""
        name, kind, rest = mos_cards.model_words(s)
        toks = _TOK.findall(rest)
        pairs = [(p, self.number(tok, f".model {name} value"))
                 for p, tok in self.pairs(toks)]
        params = mos_cards.check_model(name, kind, pairs, f"{self.source}:{line}: ")
        model = MosModel(name, kind, params, line=line)
        old = self.models.get(name)
        if old is not None and old != model:
            raise NetlistError(f".model {name} defined twice")
        self.models[name] = model

    # ------------------------------------------------------------ scopes

    def subckt(self, scope):
        line, name, s = scope.header
        toks = _TOK.findall(s.replace("params:", " params: "))
        k = _split_params(toks)
        ports = tuple(toks[2:k])
        if "0" in ports or "gnd" in ports:
            raise self.error(f".subckt {name}: ground cannot be a port", line)
        if len(set(ports)) != len(ports):
            raise self.error(f".subckt {name}: repeated port", line)
        defaults = []
        keep = set()
        try:
            for p, tok in self.pairs(toks[k:]):
                defaults.append((p, self.value(tok, frozenset(keep), bare=True)))
                keep.add(p)
        except NetlistError as e:
            raise self.error(e.message, line) from None
        body = []
        card = None
        try:
            for card in scope.cards:
                if card[1].startswith(".param"):
                    self.param_card(card[0], card[1], defaults, keep)
            keep = frozenset(keep)
            for card in scope.cards:
                c_line, c = card
                if c[0] == ".":
                    word = c.split(None, 1)[0]
                    if word == ".param":
                        continue
                    if word == ".model":
                        self.model_card(c_line, c)
                        continue
                    if word in SKIPPED or word == ".save":  # ngspice ignores .save there
                        self.notes.append(f"line {c_line}: {word} skipped")
                        continue
                    raise NetlistError(f"{word} is not allowed inside .subckt {name}")
                body.append(self.element(c_line, c, keep))
        except NetlistError as e:
            self.place(e, card)
            raise
        _check_unique(body, self.source)
        return Subckt(name, ports, tuple(body), tuple(defaults))

    def param_card(self, line, s, defaults=None, keep=None):
        for p, tok in self.pairs(_TOK.findall(s)[1:]):
            if defaults is None:
                self.params[p] = self.value(tok, bare=True)
            else:
                if p in keep:
                    raise NetlistError(f"parameter {p!r} given twice")
                defaults.append((p, self.value(tok, frozenset(keep), bare=True)))
                keep.add(p)

    def place(self, e, card):
        """Give NetlistError ``e`` this card's file and line unless it has a place already."""
        if e.line is None and card is not None:
            e.file, e.line = self.source, card[0]

    def read(self, text):
        lines = text.split("\n")
        title = lines[0].lstrip("\ufeff").strip()
        lines = [ln.rstrip("\r") for ln in lines]
        top, defs = self.scopes(self.cards(lines))
        del lines  # the cards hold what is read (lower case): not kept twice
        card = None
        try:
            for card in top.cards:
                if card[1].startswith(".param"):
                    self.param_card(card[0], card[1])
        except NetlistError as e:
            self.place(e, card)
            raise
        subckts = {name: self.subckt(scope) for name, scope in defs.items()}
        elements = []
        self.tran = None
        self.options = {}
        self.ic = {}
        self.saves = []
        empty = frozenset()
        element = self.element
        cols = Columns(self.number_token)
        cards = top.cards
        i = 0
        try:
            while True:
                i = cols.take_cards(cards, i)  # simple lines into columns
                if i == len(cards):
                    break
                card = cards[i]
                if card[1][0] == ".":
                    self.control(card[0], card[1])
                else:
                    cols.cut()
                    elements.append(element(card[0], card[1], empty))
                i += 1
        except NetlistError as e:
            self.place(e, card)
            raise
        circuit = Circuit(title=title, elements=tuple(elements), subckts=subckts,
                          params=dict(self.params), tran=self.tran, options=self.options,
                          ic=self.ic, saves=tuple(dict.fromkeys(self.saves)),
                          models=dict(self.models), notes=tuple(self.notes),
                          source=self.source, blocks=cols.blocks(),
                          block_nodes=cols.node_names if cols.count else None)
        return self.checked(circuit, cols.count >= columns.COLUMNS_FROM)

    def checked(self, circuit, keep_columns):
        """``circuit`` with unique element names and valid instances; its columns written
        out as elements unless ``keep_columns``."""
        if not keep_columns or not unique_names(circuit):
            circuit = circuit.expanded()
        _check_unique(circuit.elements, self.source)
        check_instances(circuit)
        check_models(circuit)
        return circuit

    # ------------------------------------------------------------ dot cards

    def control(self, line, s):
        word = s.split(None, 1)[0]
        if word == ".param":
            return
        if word == ".tran":
            self.tran_card(s)
        elif word == ".ic":
            self.ic_card(s)
        elif word in (".options", ".option", ".opt"):
            self.options_card(line, s)
        elif word == ".save":
            self.saves.extend(save_vectors(s))
        elif word == ".model":
            self.model_card(line, s)
        elif word in SKIPPED:
            self.notes.append(f"line {line}: {word} skipped")
        else:
            raise NetlistError(f"unsupported control line {word}")

    def tran_card(self, s):
        toks = _TOK.findall(s)[1:]
        uic = bool(toks) and toks[-1] == "uic"
        if uic:
            toks = toks[:-1]
        if not 2 <= len(toks) <= 4:
            raise NetlistError(".tran needs TSTEP TSTOP [TSTART [TMAX]] [UIC]")
        values = [self.number(t, ".tran value") for t in toks]
        if self.tran is not None:
            raise NetlistError("second .tran card")
        self.tran = Tran(*values, uic=uic)

    def ic_card(self, s):
        body = s[3:]
        matches = list(_IC.finditer(body))
        leftover = _IC.sub(" ", body).strip()
        if leftover or not matches:
            raise NetlistError(f".ic expects v(node)=value ..., found {leftover or body!r}")
        for m in matches:
            self.ic[_node(m.group(1))] = self.number(m.group(2), ".ic value")

    def options_card(self, line, s):
        """Options as ngspice 39 reads them: a bad value is reported and the option keeps its
        default (not fatal); an integer option rounds (itl4=20.5 is 21); unknown options and
        flags are noted and ignored."""
        toks = _TOK.findall(s)[1:]
        i = 0
        while i < len(toks):
            name = toks[i]
            has_value = i + 1 < len(toks) and toks[i + 1] == "="
            if has_value and i + 2 >= len(toks):
                raise NetlistError(f"option {name}= needs a value")
            tok = toks[i + 2] if has_value else None
            i += 3 if has_value else 1
            shown = name if tok is None else f"{name}={tok}"
            known = name in OPTION_FLAGS + OPTION_FLOATS + OPTION_INTS + ("method",)
            value = None if tok is None or not known else self.option_value(name, tok)
            if name in OPTION_FLAGS and tok is None:
                self.options[name] = True
            elif value is not None:
                self.options[name] = value
            elif known:
                self.notes.append(f"line {line}: option {shown} ignored (bad value; ngspice "
                                  "keeps the default)")
            else:
                self.notes.append(f"line {line}: option {shown} ignored (not supported)")

    def option_value(self, name, tok):
        """The value of a known option, or None when ngspice would reject it."""
        if name == "method":
            return tok if tok in METHODS else None
        try:
            v = self.number(tok, f"option {name}")
        except NetlistError:
            return None
        if name in OPTION_INTS:
            return int(math.floor(v + 0.5))
        return v if name in OPTION_FLOATS else None


def _without_ac(toks):
    """Source tokens without ``AC [mag [phase]]`` (AC analysis is not run; ngspice ignores it
    in a transient); a source given only AC gets the DC value 0, as in ngspice."""
    if "ac" not in toks[3:]:
        return toks
    i = toks.index("ac", 3)
    j = i + 1
    while j < len(toks) and j < i + 3 and (is_number(toks[j]) or toks[j][0] == "{"):
        j += 1
    out = toks[:i] + toks[j:]
    return out if len(out) > 3 else out + ["0"]


def _split_params(toks):
    """Index of the first ``params:`` or ``name =`` token (or len(toks))."""
    for i in range(1, len(toks)):
        if toks[i] == "params:" or (i + 1 < len(toks) and toks[i + 1] == "="):
            return i
    return len(toks)


def _wave(name, cls, label, args):
    """The wave ``cls`` of source ``name`` from its values, their count checked (PULSE 2 to
    8, SIN and EXP 2 to 6, PWL time-value pairs with increasing times)."""
    if cls is Pwl:
        if not args or len(args) % 2:
            raise NetlistError(f"{name}: PWL needs time-value pairs, got {len(args)} values")
        points = tuple(zip(args[0::2], args[1::2]))
        expr.check_increasing([t for t, _ in points], f"{name}: PWL times")
        return Pwl(points)
    most = len(fields(cls))
    if not 2 <= len(args) <= most:
        raise NetlistError(f"{name}: {label} takes 2 to {most} values, got {len(args)}")
    return cls(*args)


def _wave_at_zero(wave):
    """The DC level of a source given none: its wave at t = 0 (SIN: VO + VA sin(PHASE),
    EXP: V1, their values before TD and TD1)."""
    if isinstance(wave, Pulse):
        return wave.v1
    if isinstance(wave, Sin):
        return wave.vo + wave.va * math.sin(wave.phase * math.pi / 180.0)
    if isinstance(wave, Exp):
        return wave.v1
    points = wave.points
    if 0.0 <= points[0][0]:
        return points[0][1]
    if 0.0 >= points[-1][0]:
        return points[-1][1]
    return expr.pwl_value(0.0, points)


def _check_unique(elements, source):
    seen = set()
    for e in elements:
        if e.name in seen:
            raise NetlistError(f"element {e.name} defined twice", file=source, line=e.line)
        seen.add(e.name)
