"""Collecting the suite changes no engine state: no skip condition or module-level code loads
the compiled kernels (mna/jit.py), so which path a test exercises does not depend on which
other files were collected."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = next(p for p in Path(__file__).resolve().parents if (p / "pyproject.toml").is_file())
TESTS = ROOT / "tests"

SCRIPT = """
import json, sys
import pytest
code = pytest.main(["--collect-only", "-q", "-p", "no:cacheprovider", sys.argv[1]])
from cnnpath.mna import jit
print(json.dumps({"code": int(code), "numba": "numba" in sys.modules,
                  "kernels": jit._KERNELS is not None}))
"""


def test_collecting_the_suite_loads_no_kernels():
    out = subprocess.run([sys.executable, "-c", SCRIPT, str(TESTS)], cwd=ROOT,
                         capture_output=True, text=True, timeout=600)
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["code"] == 0, out.stdout[-2000:]
    assert not got["numba"] and not got["kernels"]
