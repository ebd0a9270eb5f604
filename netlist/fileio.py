"""Atomic output files: write to a temporary name in the target folder, rename when complete."""

import contextlib
import os
import tempfile
from pathlib import Path

from .errors import CnnpathError


def _umask_mode():
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def finish_temp(tmp, path):
    """Give a finished temporary file the usual permissions and move it over ``path``."""
    os.chmod(tmp, _umask_mode())
    os.replace(tmp, path)


def _cannot_write(path, e):
    return CnnpathError(f"cannot write: {e.strerror or e}", file=str(path))


def check_writable(path):
    """Raise CnnpathError now if ``path`` cannot be written later (folder missing, a directory)."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise CnnpathError("cannot write: is a directory", file=str(path))
    if not folder.is_dir():
        why = "not a directory" if folder.exists() else "no such directory"
        raise CnnpathError(f"cannot write: {why} {str(folder)!r}", file=str(path))
    if not os.access(folder, os.W_OK | os.X_OK):
        raise CnnpathError(f"cannot write: folder {str(folder)!r} is not writable", file=str(path))


def open_temp(path, mode="w", **kw):
    """``(file, temp name)``: a new temporary file beside ``path`` (CnnpathError if impossible)."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=folder)
    except OSError as e:
        raise _cannot_write(path, e) from None
    return os.fdopen(fd, mode, **kw), tmp


@contextlib.contextmanager
def atomic_output(path, mode="w", **kw):
    """Open a temporary file beside ``path``; on success rename it over ``path``.

    On any exception (including KeyboardInterrupt) the temporary file is removed, so the
    target is either absent, untouched, or complete.
    """
    f, tmp = open_temp(path, mode, **kw)
    try:
        with f:
            yield f
        try:
            finish_temp(tmp, path)
        except OSError as e:
            raise _cannot_write(path, e) from None
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_text_atomic(path, text):
    """Write ``text`` to ``path`` atomically."""
    with atomic_output(path, "w") as f:
        f.write(text)


def write_bytes_atomic(path, data):
    """Write ``data`` to ``path`` atomically."""
    with atomic_output(path, "wb") as f:
        f.write(data)
