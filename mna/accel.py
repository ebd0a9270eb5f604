"""The accelerations' switches in one place: the front (``mna.front``), the latent rows
(``mna.latent``) and the compiled kernels (``mna.jit``).

Each is on, off, or left to its size rule (None: on from the module's ``MIN_SIZE`` unknowns;
the kernels also wait until the NumPy code has done ``jit.START_WORK``, or
``jit.START_WORK_IMPORTED`` with numba imported already). ``Accel.from_env``
reads ``CNNPATH_FRONT``, ``CNNPATH_LATENT`` and ``CNNPATH_JIT`` (``0``, ``false``, ``no``,
``off``: off; ``1``, ``true``, ``yes``, ``on``: on; anything else: the size rule); this is
the only module of the engine that reads them. ``using(accel)`` sets the switches for the
runs inside it (``cnnpath.simulate(..., accel=...)``); ``current()`` is what the engine asks.
With all three off the engine is the plain reference computation. The kernels give its
numbers bit for bit (but for a MOS circuit's LU, refactorised in a kept pivot order with
the compiled MOS load at any size: each iterate equal to rounding, so a point may converge
elsewhere inside the Newton tolerance, ``mna.refactor``); the front and the latent rows leave out updates provably below
``front.BUDGET`` of the tolerances (waveforms within 1e-12 V, docs/engine.md).
"""

import contextlib
import contextvars
import functools
import os
from dataclasses import dataclass

OFF = ("0", "false", "no", "off")
ON = ("1", "true", "yes", "on")
VARIABLES = {"front": "CNNPATH_FRONT", "latent": "CNNPATH_LATENT", "jit": "CNNPATH_JIT"}
NAMES = {v: k for k, v in VARIABLES.items()}  # environment variable -> switch


def _switch(text):
    text = (text or "").strip().lower()
    return False if text in OFF else True if text in ON else None


@dataclass(frozen=True)
class Accel:
    """Front, latent rows, compiled kernels: True (on at any size), False (off) or None (the
    size rule)."""

    front: bool | None = None
    latent: bool | None = None
    jit: bool | None = None

    @classmethod
    def from_env(cls, environ=None):
        """The switches the environment sets (``os.environ`` unless ``environ``)."""
        env = os.environ if environ is None else environ
        return cls(**{k: _switch(env.get(v)) for k, v in VARIABLES.items()})

    @classmethod
    def off(cls):
        """Every acceleration off: the reference computation."""
        return cls(False, False, False)

    def on_for(self, name, n, min_size):
        """Whether acceleration ``name`` runs for a system of ``n`` unknowns (the size rule:
        from ``min_size``)."""
        value = getattr(self, name)
        return value if value is not None else n >= min_size


_GIVEN = contextvars.ContextVar("cnnpath_accel", default=None)


def current():
    """The switches in force: those of the innermost ``using``, else the environment's (read
    at each call; the ``Accel`` of each setting is made once, the engine asks per iteration)."""
    given = _GIVEN.get()
    if given is not None:
        return given
    return _of_env(tuple(os.environ.get(v) for v in VARIABLES.values()))


@functools.lru_cache(maxsize=16)
def _of_env(values):
    """The ``Accel`` of the environment's values of ``VARIABLES``, in their order."""
    return Accel(*map(_switch, values))


def held(func):
    """``func`` run with the switches in force at its call (``using(current())``): the
    environment is read once per run, not at each of the engine's many asks."""
    @functools.wraps(func)
    def run(*args, **kwargs):
        with using(current()):
            return func(*args, **kwargs)
    return run


@contextlib.contextmanager
def using(accel):
    """Run the block with ``accel`` (an ``Accel``; None: the environment's)."""
    token = _GIVEN.set(accel)
    try:
        yield accel
    finally:
        _GIVEN.reset(token)
