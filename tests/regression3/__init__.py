"""Large and awkward netlists run live against ngspice 39 (``tests/mna/test_regression3.py``)."""
