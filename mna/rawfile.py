"""ngspice rawfiles: a streaming writer (binary or ASCII) and a reader for both forms.

Layout (ngspice frontend/rawfile.c): header lines ``Title``, ``Date``, ``Plotname``,
``Flags``, ``No. Variables``, ``No. Points``, ``Command``, ``Variables:`` with one
``\\t<i>\\t<name>\\t<type>`` line each, then ``Binary:`` and point-major little-endian
float64 values, or ``Values:`` and per point ``<index>\\t<v0>`` followed by ``\\t<vi>`` lines.
"""

import os
import queue
import re
import threading
import time as _time
from pathlib import Path

import numpy as np

from cnnpath.netlist.errors import CnnpathError
from cnnpath.netlist.fileio import finish_temp, open_temp

_POINTS_FIELD = 20  # width reserved for the point count, patched when the file is closed


def command_line():
    """The ``Command:`` header line. Readers such as spicelib tell the dialect by it (it must
    name ngspice); ngspice's ``load`` runs the line as a command, so it is a comment there."""
    from cnnpath.version import __version__

    return f"Command: * cnnpath {__version__}, ngspice rawfile format"


def _date():
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    t = float(epoch) if epoch and epoch.strip().isdigit() else _time.time()
    return _time.strftime("%a %b %d %H:%M:%S  %Y", _time.gmtime(t))


class RawWriter:
    """Write points as they come to a temporary file; ``close`` patches the header and renames.

    Binary blocks are written by a background thread (the write releases the interpreter, so
    it overlaps the simulation); ``close`` and ``abort`` wait for it, and a write error is
    raised at the next ``add_block`` or at ``close``. ``abort`` removes the temporary file. With ``partial`` at close (True or the reason, e.g.
    ``"failed"``), the title says ``[PARTIAL: <reason>]`` (default reason: interrupted).
    """

    def __init__(self, path, title, names, types, ascii=False, plotname="Transient Analysis"):
        self.path = Path(path)
        self.ascii = ascii
        self.names, self.types = list(names), list(types)
        self.count = 0
        self.f, self.tmp = open_temp(self.path, "w+b")  # read back by close(partial=True)
        self.title = title
        self.plotname = plotname
        self._write_header(title)
        self._queue = None
        self._thread = None
        self._error = None

    def _write_header(self, title, partial=False):
        reason = partial if isinstance(partial, str) else "interrupted"
        lines = [f"Title: {partial_title(title, reason) if partial else title}",
                 f"Date: {_date()}", f"Plotname: {self.plotname}", "Flags: real",
                 f"No. Variables: {len(self.names)}"]
        head = "\n".join(lines) + "\n"
        self._points_offset = len(head.encode()) + len("No. Points: ")
        head += f"No. Points: {self.count:<{_POINTS_FIELD}d}\n"
        head += command_line() + "\n"
        head += "Variables:\n"
        head += "".join(f"\t{i}\t{n}\t{t}\n" for i, (n, t) in enumerate(zip(self.names, self.types)))
        head += "Values:\n" if self.ascii else "Binary:\n"
        self.f.seek(0)
        self.f.write(head.encode())
        self._header_len = self.f.tell()

    def add(self, row):
        """Append one point (time first)."""
        row = np.asarray(row, dtype="<f8")
        if self.ascii:
            self.count += 1  # counted first: a point cut short is then dropped by readers
            parts = [f"{self.count - 1}\t{row[0]:.15e}\n"] + [f"\t{v:.15e}\n" for v in row[1:]]
            self.f.write("".join(parts).encode())
            self.f.write(b"\n")
        else:
            self.add_block(row[None, :])

    def add_block(self, rows):
        """Append several points at once (binary: one write)."""
        rows = np.ascontiguousarray(rows, dtype="<f8")
        if self.ascii:
            for r in rows:
                self.add(r)
        else:
            self._start()
            self._check()
            self._queue.put(rows)

    def add_points(self, points):
        """Append (t, x) points (x the unknowns, in variable order after time) as one block."""
        rows = np.empty((len(points), len(self.names)))
        rows[:, 0] = [p[0] for p in points]
        for k, p in enumerate(points):
            rows[k, 1:] = p[1]
        self.add_block(rows)

    def _start(self):
        if self._thread is None:
            self._queue = queue.Queue(maxsize=2)  # at most two blocks waiting: bounded memory
            self._thread = threading.Thread(target=self._drain, name="rawfile", daemon=True)
            self._thread.start()

    def _drain(self):
        while True:
            rows = self._queue.get()
            if rows is None:
                return
            if self._error is None:
                try:
                    self.f.write(memoryview(rows).cast("B"))
                except BaseException as e:  # kept for the caller's thread
                    self._error = e

    def _join(self):
        """Wait until every queued block is written."""
        if self._thread is not None:
            self._queue.put(None)
            self._thread.join()
            self._thread = None

    def _check(self):
        if self._error is not None:
            raise self._error

    def _whole_points(self):
        """Binary: the points written so far, from the file size (an interrupted write leaves
        a partial point, which is cut off)."""
        self.f.flush()
        size = os.fstat(self.f.fileno()).st_size - self._header_len
        n = size // (8 * len(self.names))
        self.f.truncate(self._header_len + n * 8 * len(self.names))
        return n

    def close(self, partial=False):
        """Finish the file (header patched) and move it into place."""
        self._join()
        if self._error is not None:
            self.abort()  # no half-written output
            self._check()
        if not self.ascii:
            self.count = self._whole_points()
        body_start = self._header_len
        if partial:
            # the title changes length: rewrite header + body into a new temp file
            self.f.flush()
            self.f.seek(body_start)
            body = self.f.read()
            self.f.seek(0)
            self.f.truncate()
            self._write_header(self.title, partial=partial)
            self.f.write(body)
        self.f.seek(self._points_offset)
        self.f.write(f"{self.count:<{_POINTS_FIELD}d}".encode())
        self.f.close()
        finish_temp(self.tmp, self.path)

    def abort(self):
        try:
            self._join()
            self.f.close()
        finally:
            try:
                os.unlink(self.tmp)
            except OSError:
                pass


_PARTIAL = re.compile(r"\s*\[PARTIAL: ([^\]]*)\]\s*$")


def partial_title(title, reason):
    """The title of a run that stopped early for ``reason`` (``split_partial`` reads it)."""
    return f"{title}  [PARTIAL: {reason}]"


def split_partial(title):
    """(title, reason) of a header title: the reason a cnnpath run stopped early, or None."""
    m = _PARTIAL.search(title)
    return (title[:m.start()], m.group(1)) if m else (title, None)


def read_header(path):
    """Parse a rawfile's header: (names, fields, n_vars, n_points, data offset, binary);
    ``fields`` maps each header key to its text, and ``"types"`` to the variables' types
    (``time``, ``voltage``, ``current``)."""
    path = str(path)
    try:
        f = open(path, "rb")
    except OSError as e:
        raise CnnpathError(f"cannot read rawfile: {e.strerror}", file=path) from None
    head, names = {}, []
    with f:
        while True:
            line = f.readline()
            if not line:
                raise CnnpathError("not an ngspice rawfile (no Binary:/Values: line)", file=path)
            key, _, val = line.decode("latin-1").partition(":")
            key = key.strip()
            if key == "Variables":
                try:
                    nvar = int(head["No. Variables"])
                    rows = [f.readline().decode("latin-1").split() for _ in range(nvar)]
                    names = [r[1] for r in rows]
                    head["types"] = [r[2] if len(r) > 2 else "" for r in rows]
                except (KeyError, ValueError, IndexError):
                    raise CnnpathError("rawfile header lacks a valid variable list", file=path) from None
            elif key in ("Binary", "Values"):
                try:
                    nvar, npts = int(head["No. Variables"]), int(head["No. Points"])
                except (KeyError, ValueError):
                    raise CnnpathError("rawfile header lacks the variable/point counts",
                                       file=path) from None
                if "complex" in head.get("Flags", ""):
                    raise CnnpathError("complex rawfiles are not supported", file=path)
                if nvar < 1 or npts < 0 or len(names) != nvar:
                    raise CnnpathError(f"rawfile header lists {len(names)} variables and "
                                       f"{npts} points for 'No. Variables: {nvar}'", file=path)
                return names, head, nvar, npts, f.tell(), key == "Binary"
            else:
                head[key] = val.strip()


def read_raw(path, mmap=False):
    """Read an ngspice rawfile (binary or ASCII, real). Returns (names, data (P, N), header).

    With ``mmap`` a binary file's values are memory-mapped instead of read (for frames of
    large runs); a truncated file yields its whole points only.
    """
    path = str(path)
    names, header, nvar, npts, offset, binary = read_header(path)
    if binary:
        size = Path(path).stat().st_size
        npts = min(npts, max(size - offset, 0) // (8 * nvar))
        if npts == 0:
            return names, np.zeros((0, nvar)), header
        if mmap:
            return names, np.memmap(path, dtype="<f8", mode="r", offset=offset,
                                    shape=(npts, nvar)), header
        with open(path, "rb") as f:
            f.seek(offset)
            data = np.fromfile(f, dtype="<f8", count=npts * nvar).reshape(npts, nvar)
        return names, data, header
    with open(path, "rb") as f:
        f.seek(offset)
        vals = f.read().decode("latin-1").split()
    stride = nvar + 1  # each point: its index, then the values
    npts = min(npts, len(vals) // stride)
    try:
        arr = np.array(vals[: npts * stride], dtype=float).reshape(npts, stride)[:, 1:]
    except ValueError:
        raise CnnpathError("malformed values in ASCII rawfile", file=path) from None
    return names, arr, header
