"""benchmarks/mutants.py's list of deliberate bugs is well formed and up to date: each
mutant's snippet is found exactly once in its file, changes it, and its guards name test
files (and test functions) that exist. Running the mutants is the script's job (slow)."""

import importlib.util
import re
from pathlib import Path

ROOT = next(p for p in Path(__file__).resolve().parents if (p / "pyproject.toml").is_file())


def _mutants():
    spec = importlib.util.spec_from_file_location("mutants", ROOT / "benchmarks" / "mutants.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_every_snippet_is_found_once_and_every_guard_exists():
    mod = _mutants()
    names = [m.name for m in mod.MUTANTS]
    assert len(names) == len(set(names)) and len(names) >= 18
    problems = []
    for m in mod.MUTANTS:
        n = mod.snippet_count(ROOT, m)
        if n != 1:
            problems.append(f"{m.name}: snippet found {n} times in {m.file}")
        if m.old == m.new or not m.tests or not m.why:
            problems.append(f"{m.name}: no change, no guard or no reason")
        for node in m.tests:
            path, _, rest = node.partition("::")
            test_file = ROOT / path
            if not test_file.is_file() or not path.startswith("tests/"):
                problems.append(f"{m.name}: no test file {path}")
                continue
            func = re.sub(r"\[.*\]$", "", rest)
            if func and not re.search(rf"^def {re.escape(func)}\(", test_file.read_text(), re.M):
                problems.append(f"{m.name}: no test {func} in {path}")
    assert not problems, "\n".join(problems)


def test_a_mutant_is_applied_to_a_copy_that_is_what_gets_imported(tmp_path):
    """The copy the script makes is what ``cnnpath`` imports there, mutated."""
    mod = _mutants()
    m = next(x for x in mod.MUTANTS if x.file.startswith("mna/"))
    slot = tmp_path / "tree"
    mod._copy(slot)
    assert not (slot / ".git").exists()
    path = slot / m.file
    path.write_text(path.read_text().replace(m.old, m.new))
    assert mod._imports_from(slot, m) is None
    assert mod.snippet_count(slot, m) == 0
