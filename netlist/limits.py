"""Memory limits: refuse a job up front, with the estimate and the limit, before it runs out.

The estimates are per element of the flat circuit, measured with peak RSS on a 200x200 cell
array (199 601 elements): the data model costs about 0.7 KB per element, the compiled system,
its LU factors and the Newton work arrays about 1.2 KB. Recorded waveforms cost 16 bytes per
value (the list of accepted rows, then the stacked array). A netlist costs about 100 bytes of
memory per byte of text once read and compiled (about 20 bytes of text per element in the
compiler's netlists). Loading a map image costs about 32 bytes per pixel, checked from the
image header before the pixels are decoded.

A compiled array holds its cells and gates in arrays (``Circuit.blocks``): measured with peak
RSS through a 20 ns wave, 2.0 KB per cell on 300x300 and 1.7 KB on 600x600 (data model,
system, solver and work arrays together, five elements a cell); the estimate is 2.2 KB a cell,
440 bytes per element held in a block.

The limit is ``CNNPATH_MAX_MEMORY`` (bytes, SPICE suffixes allowed: ``2g``, ``500meg``) when
set, otherwise the memory the kernel reports as available (``MemAvailable``).
"""

import os

from .errors import CnnpathError
from .units import parse_value

CIRCUIT_BYTES_PER_ELEMENT = 800
ENGINE_BYTES_PER_ELEMENT = 1300
ELEMENTS_PER_CELL = 5  # C_I, I_B, J(v) and about two pass gates per cell
BLOCK_BYTES_PER_ELEMENT = 440  # elements held in arrays, everything included
RECORD_BYTES_PER_VALUE = 16
MEMORY_PER_NETLIST_BYTE = 100
MAP_BYTES_PER_PIXEL = 32  # decoded image, float64 intensity and its copy, the free mask
ENV = "CNNPATH_MAX_MEMORY"


class ResourceLimitError(CnnpathError):
    """A job would need more memory than the limit allows."""


def memory_limit():
    """The memory budget in bytes: ``$CNNPATH_MAX_MEMORY`` or the available memory (or None)."""
    text = os.environ.get(ENV, "").strip()
    if text:
        try:
            return int(parse_value(text))
        except ValueError:
            raise CnnpathError(f"{ENV}={text!r} is not a number of bytes") from None
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def engine_bytes(n_elements, n_unknowns=0, points=0, circuit=False):
    """Estimated bytes to simulate ``n_elements`` recording ``points`` rows of ``n_unknowns``.

    ``circuit=True`` adds the data model (when it is still to be built).
    """
    per = ENGINE_BYTES_PER_ELEMENT + (CIRCUIT_BYTES_PER_ELEMENT if circuit else 0)
    return int(n_elements * per + points * n_unknowns * RECORD_BYTES_PER_VALUE)


def map_bytes(shape):
    """Estimated bytes to build and simulate the array circuit of a map of ``shape``."""
    return int(ELEMENTS_PER_CELL * shape[0] * shape[1] * BLOCK_BYTES_PER_ELEMENT)


def circuit_bytes(circuit):
    """Estimated bytes to compile and simulate ``circuit`` (built, nothing recorded)."""
    held = sum(len(b) for b in circuit.blocks)
    return int(held * BLOCK_BYTES_PER_ELEMENT) + engine_bytes(len(circuit.elements))


def image_bytes(shape):
    """Estimated bytes to load a map image of ``shape`` (before any circuit is built)."""
    return int(shape[0] * shape[1] * MAP_BYTES_PER_PIXEL)


def netlist_bytes(size):
    """Estimated bytes to read and simulate a netlist of ``size`` bytes of text."""
    return int(size * MEMORY_PER_NETLIST_BYTE)


def _size(n):
    return f"{n / 1e9:.3g} GB" if n >= 1e9 else f"{n / 1e6:.3g} MB"


def check_memory(estimate, what, limit=None, file=None, error=ResourceLimitError):
    """Raise ``error`` (naming ``file``) when ``estimate`` bytes exceed the limit.

    ``what`` says what needs the memory, e.g. ``"the 80x80 array circuit"``.
    """
    limit = memory_limit() if limit is None else limit
    if limit is not None and estimate > limit:
        source = f"${ENV}" if os.environ.get(ENV, "").strip() else "available memory"
        raise error(f"{what} needs about {_size(estimate)} of memory, more than the "
                    f"limit of {_size(limit)} ({source})", file=file)
