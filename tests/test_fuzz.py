"""Fuzzing the readers: random and mutated netlists, mutated map files.

The netlist reader (and the flattener behind it) may only raise NetlistError, with a
``file:line:`` message; the map loader may only raise MapError naming the file. Small
example counts here; ``benchmarks/fuzz.py`` runs the same targets for minutes.
"""

import pytest
from fuzzing import SOURCE, any_netlists, check_map, check_netlist, map_files, mutated_netlists
from hypothesis import HealthCheck, given, settings

from netlist.errors import NetlistError
from netlist.reader import read_text

FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FAST
@given(any_netlists())
def test_reader_raises_only_netlist_errors_with_a_line(text):
    check_netlist(text)


@FAST
@given(mutated_netlists())
def test_mutated_reference_netlists(text):
    check_netlist(text)


@FAST
@given(map_files())
def test_map_loader_raises_only_map_errors(case):
    check_map(*case)


# Inputs that escaped (RecursionError) or were accepted as inf before the fixes.
FOUND = {
    "tran-overflow": "t\nr1 a 0 1k\n.tran 1n 1e999\n.end\n",
    "value-overflow": "t\nr1 a 0 1e400\n.end\n",
    "nested-parentheses": "t\n.param p=" + "(" * 2000 + "1" + ")" * 2000 + "\n.end\n",
    "long-sum": "t\nb1 a 0 i=" + "v(a)+" * 5000 + "1\n.end\n",
    "many-minus": "t\n.param p=" + "-" * 5000 + "1\n.end\n",
}


@pytest.mark.parametrize("name", list(FOUND))
def test_found_cases_are_clean_errors(name):
    with pytest.raises(NetlistError, match=rf"^{SOURCE}:\d+: "):
        read_text(FOUND[name], source=SOURCE)
