"""The layers of pyproject.toml ([[tool.cnnpath.layers]]), checked over the code's syntax trees.

Every module of cnnpath/, netlist/, devices/, mna/ and flows/ is parsed; every import counts
(top level, inside functions, under ``TYPE_CHECKING``, relative or absolute). The graph of
imports between the project's modules must have no cycle, each module must sit in exactly one
layer and import only its own layer or layers below, the forbidden imports of
[tool.cnnpath.forbidden] must not occur, and no module may import another's private name
or read the private fields of another module's objects.
"""

import ast
import fnmatch
import tomllib
from pathlib import Path

import networkx as nx
import pytest

ROOT = Path(__file__).resolve().parent.parent
FOLDERS = {"cnnpath": "cnnpath", "netlist": "cnnpath.netlist", "devices": "cnnpath.devices",
           "mna": "cnnpath.mna", "flows": "cnnpath.flows"}


def project_modules():
    """{module name: path} of every module of the package (folders as they install)."""
    mods = {}
    for folder, package in FOLDERS.items():
        for path in sorted((ROOT / folder).glob("*.py")):
            mods[package if path.stem == "__init__" else f"{package}.{path.stem}"] = path
    return mods


def imports(name, path, mods):
    """[(imported module, imported name or None, line)] of module ``name``: every import
    statement anywhere in the file, resolved to the project's modules."""
    package = name if path.stem == "__init__" else name.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(a.name, None, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1])
                target = f"{base}.{node.module}" if node.module else base
            else:
                target = node.module
            for a in node.names:
                sub = f"{target}.{a.name}"
                out.append((sub, None, node.lineno) if sub in mods else
                           (target, a.name, node.lineno))
    return [(t, n, line) for t, n, line in out if t in mods]


@pytest.fixture(scope="module")
def graph():
    mods = project_modules()
    g = nx.DiGraph()
    g.add_nodes_from(mods)
    for name, path in mods.items():
        for target, imported, line in imports(name, path, mods):
            if target != name:
                g.add_edge(name, target, line=line, names=g.get_edge_data(
                    name, target, {}).get("names", set()) | {imported})
    return g


def config():
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["cnnpath"]


def layer_of(module, layers):
    """The index of the layer holding ``module``: the one naming it exactly, else the one
    with the longest pattern matching it."""
    found = [(len(p) + (1000 if p == module else 0), k) for k, layer in enumerate(layers)
             for p in layer["modules"] if p == module or "*" in p and fnmatch.fnmatchcase(module, p)]
    assert found, f"{module} sits in no layer of pyproject.toml"
    best = max(found)
    assert [f for f in found if f[0] == best[0]] == [best], f"{module}: two layers claim it"
    return best[1]


def test_the_module_graph_is_found(graph):
    """The parser sees the modules and their imports (a check that cannot pass on nothing)."""
    assert graph.number_of_nodes() > 70
    assert graph.has_edge("cnnpath.mna.simulator", "cnnpath.mna.transient")
    assert graph.has_edge("cnnpath.flows.solve", "cnnpath.netlist.compile_map")


def test_no_import_cycle(graph):
    cycles = [sorted(c) for c in nx.strongly_connected_components(graph) if len(c) > 1]
    detail = []
    for c in cycles:
        loop = nx.find_cycle(graph.subgraph(c))
        detail.append(f"{len(c)} modules: {', '.join(c)}; e.g. " + " -> ".join(
            f"{a} (line {graph.edges[a, b]['line']})" for a, b in loop) + f" -> {loop[0][0]}")
    assert not cycles, "import cycles:\n" + "\n".join(detail)


def test_every_import_goes_down_the_layers(graph):
    layers = config()["layers"]
    level = {m: layer_of(m, layers) for m in graph}
    up = [f"{a} ({layers[level[a]]['name']}) imports {b} ({layers[level[b]]['name']}), "
          f"line {graph.edges[a, b]['line']}"
          for a, b in graph.edges if level[b] > level[a]]
    assert not up, "imports against the layers:\n" + "\n".join(up)


def test_forbidden_imports(graph):
    forbidden = config()["forbidden"]

    def inside(module, package):
        return module == package or module.startswith(package + ".")

    bad = [f"{a} imports {b}" for a, b in graph.edges for src, targets in forbidden.items()
           if inside(a, src) for t in targets if inside(b, t)]
    assert not bad, "\n".join(bad)


def test_no_private_name_crosses_modules(graph):
    """``from x import _name`` between two of the project's modules: make it public or move it."""
    bad = [f"{a} imports {n} from {b}" for a, b, d in graph.edges(data=True)
           for n in d["names"] if n and n.startswith("_") and not n.startswith("__")]
    assert not bad, "\n".join(bad)


def private_reads(path):
    """[(line, expression)]: reads of ``obj._name`` where obj is not self or cls and no class
    of the same module sets ``self._name`` (another module's private state)."""
    tree = ast.parse(path.read_text(), str(path))
    own = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)
           and isinstance(n.value, ast.Name) and n.value.id in ("self", "cls")}
    return [(n.lineno, ast.unparse(n)) for n in ast.walk(tree)
            if isinstance(n, ast.Attribute) and n.attr.startswith("_")
            and not n.attr.startswith("__") and n.attr not in own
            and not (isinstance(n.value, ast.Name) and n.value.id in ("self", "cls"))]


def test_no_module_reads_another_modules_private_state():
    """Objects of other modules are read through their public names (properties where the
    state is private), never ``other._field``."""
    bad = [f"{name} line {line}: {text}" for name, path in project_modules().items()
           for line, text in private_reads(path)]
    assert not bad, "\n".join(bad)


def test_the_checks_catch_a_violation(tmp_path):
    """The resolution of relative imports finds an upward import in a module written for it."""
    mods = {"cnnpath.netlist.a": tmp_path / "a.py", "cnnpath.flows.speed": tmp_path / "s.py"}
    mods["cnnpath.netlist.a"].write_text("def f():\n    from ..flows.speed import _t\n")
    assert imports("cnnpath.netlist.a", mods["cnnpath.netlist.a"], mods) == [
        ("cnnpath.flows.speed", "_t", 2)]
    mods["cnnpath.flows.speed"].write_text(
        "class A:\n    def f(self, o):\n        self._k = o._k + o._j\n")
    assert private_reads(mods["cnnpath.flows.speed"]) == [(3, "o._j")]
