"""A rawfile's contents as one object (``cnnpath.read_raw``): names, time, vectors by name.

Reads what ``mna.rawfile.read_raw`` reads: ngspice's rawfiles and cnnpath's, binary or ASCII,
real (not complex) plots. A run that did not finish is flagged: cnnpath marks the title of an
interrupted or failed run ``[PARTIAL: <reason>]``; a file holding fewer points than its
header announces (a run cut off while writing) is ``truncated``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cnnpath.netlist.errors import CnnpathError

from .rawfile import read_raw, split_partial

class RawData:
    """One rawfile: ``names`` and ``types`` of its vectors (``time``, ``v(node)``...,
    ``i(source)``...), ``data`` (points, vectors) in volts, amperes and seconds, ``time``
    (its first column), ``title``, ``plotname``, ``date``, ``header`` (every header field as
    text), ``partial`` (the reason a cnnpath run stopped early, else None), ``truncated``
    (fewer points than ``No. Points``) and ``complete`` (neither).

    ``raw["v(n5_5)"]``, ``raw["n5_5"]`` (a bare node name) and ``raw["i(v1)"]`` give one
    vector (names match case-insensitively); ``vectors`` maps every name to its column.
    """

    def __init__(self, path: str | Path, names: list[str], types: list[str], data: np.ndarray,
                 header: dict, announced: int):
        self.path = str(path)
        self.names = list(names)
        self.types = list(types)
        self.data = data
        self.header = header
        self.title, self.partial = split_partial(header.get("Title", ""))
        self.plotname = header.get("Plotname", "")
        self.date = header.get("Date", "")
        self.announced = int(announced)
        self.truncated = len(data) < self.announced
        self._index = {n.lower(): k for k, n in enumerate(self.names)}

    @property
    def complete(self) -> bool:
        """True when the run finished and the file holds every point its header announces."""
        return self.partial is None and not self.truncated

    @property
    def time(self) -> np.ndarray:
        """The time points (s)."""
        return self.data[:, 0]

    @property
    def vectors(self) -> dict[str, np.ndarray]:
        """Every vector by name (views into ``data``)."""
        return {n: self.data[:, k] for k, n in enumerate(self.names)}

    def _column(self, name: str) -> int | None:
        key = name.strip().lower()
        if key in self._index:
            return self._index[key]
        return self._index.get(f"v({key})")

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and self._column(name) is not None

    def __getitem__(self, name: str) -> np.ndarray:
        k = self._column(name) if isinstance(name, str) else None
        if k is None:
            shown = ", ".join(self.names[:6]) + (", ..." if len(self.names) > 6 else "")
            raise KeyError(f"no vector {name!r} in {self.path} (it has {shown})")
        return self.data[:, k]

    def __len__(self) -> int:
        return len(self.names)

    def __repr__(self) -> str:
        state = ("complete" if self.complete else
                 f"partial: {self.partial}" if self.partial else "truncated")
        end = f" to {self.time[-1]:g} s" if len(self.data) else ""
        return (f"<RawData {self.path}: {len(self.names)} vectors, {len(self.data)} points"
                f"{end}, {state}>")


def load_raw(path: str | Path) -> RawData:
    """Read the rawfile at ``path`` (CnnpathError, naming it, when it is not one)."""
    path = str(path)
    if Path(path).is_dir():
        raise CnnpathError("is a directory, not a rawfile", file=path)
    names, data, header = read_raw(path)
    return RawData(path, names, header.get("types", [""] * len(names)), np.asarray(data),
                   header, int(header["No. Points"]))
