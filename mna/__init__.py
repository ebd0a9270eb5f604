"""The transient engine: modified nodal analysis on scipy.sparse, ngspice's step control.

    from cnnpath.mna import Simulator
    sim = Simulator(circuit)
    res = sim.tran(tstep, tstop, uic=True, stop=None, crossing_level=None)
"""

from .rawfile import RawWriter, read_raw
from .simulator import Result, Simulator

__all__ = ["Simulator", "Result", "RawWriter", "read_raw"]
