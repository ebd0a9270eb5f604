"""SciPy's compiled LU modules loaded without their packages (``mna.scipy_ext``)."""

import subprocess
import sys
import textwrap

from cnnpath.mna.scipy_ext import load as compiled_module

# in a fresh process: no test has imported scipy.linalg or scipy.sparse.linalg there
SCRIPT = textwrap.dedent("""
    import sys
    import numpy as np
    from cnnpath.mna.scipy_ext import load as compiled_module
    from cnnpath.mna.linsolve import LinearSolver
    from cnnpath.mna.system import System  # noqa: F401 (the engine's own imports)

    flapack = compiled_module("scipy.linalg._flapack")
    superlu = compiled_module("scipy.sparse.linalg._dsolve._superlu")
    assert compiled_module("scipy.linalg._flapack") is flapack  # loaded once
    heavy = [m for m in sys.modules if m.startswith(("scipy.linalg", "scipy.sparse.linalg"))
             and m not in ("scipy.linalg._flapack", "scipy.sparse.linalg._dsolve._superlu")]
    assert not heavy, heavy
    a = np.array([[4.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 2.0, 5.0]])
    lu, piv, info = flapack.dgetrf(a)
    x_direct = flapack.dgetrs(lu, piv, np.ones(3))[0]

    import scipy.linalg
    import scipy.sparse
    import scipy.sparse.linalg
    assert scipy.linalg.lapack.dgetrf is flapack.dgetrf  # the same compiled function
    x_scipy = scipy.linalg.lu_solve(scipy.linalg.lu_factor(a), np.ones(3))
    assert np.array_equal(x_direct, x_scipy)
    m = scipy.sparse.csc_matrix(a)
    y = scipy.sparse.linalg.splu(m, permc_spec="NATURAL").solve(np.ones(3))
    assert np.allclose(y, x_scipy)
    print("ok")
""")


def test_loaded_without_packages_then_the_packages_import_as_usual():
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def test_a_module_without_an_extension_file_is_imported_as_usual():
    import scipy.linalg.lapack

    assert compiled_module("scipy.linalg.lapack") is scipy.linalg.lapack


def test_an_imported_module_is_taken_as_it_is():
    import scipy.sparse.linalg._dsolve._superlu as superlu

    assert compiled_module("scipy.sparse.linalg._dsolve._superlu") is superlu
