"""What the chip did on one path problem, as one word: the ``outcome`` of a solve (``solve``,
``cnnpath.solve``, sweep and bench results).

``OUTCOMES`` is the whole set, each with its meaning; ``outcome`` is the one place that
decides which applies. docs/controller.md and docs/bench.md list the same words.
"""

OUTCOMES = {
    "optimal": "reached the target on a path as short as the optimum",
    "longer": "reached the target on a longer path than the optimum",
    "spurious-wave": "some step's winner was already switched when the target's stimulus "
                     "began: a wave from a cell other than the target (a cell with no low "
                     "state) led the walk, whether or not it reached the target",
    "no-path": "no neighbour of the robot's cell switched before the timeout: no path found",
    "loop": "the robot came back to a cell in the same controller state (map programmed, "
            "target): the walk repeats a cycle and never reaches the target",
    "timeout": "the walk reached the controller's iteration limit before the target",
    "too-large": "not run: the map's larger side exceeds --max-side",
    "error": "the solve failed, or its path is shorter than the optimum (see the error column)",
}

# the controller's reasons for stopping short of the target (``SolveResult.reason``) and their
# outcomes
REASONS = {"no path": "no-path", "loop": "loop", "iteration limit": "timeout"}

# relative tolerance of "as short as the optimum" (scenario optima carry 8 decimals)
REL_TOL = 1e-6


def outcome(reached, reason=None, length=None, optimal=None, error=None, spurious=False):
    """The outcome word of one solve: ``reached`` and the controller's ``reason`` (None,
    one of ``REASONS``), the path's ``length`` against ``optimal``; ``error``
    a failure message (a solve that raised); ``spurious``: some winner had switched before
    the stimulus (``SolveResult.spurious_steps``)."""
    if error is not None:
        return "error"
    if spurious:
        return "spurious-wave"
    if not reached:
        return REASONS.get(reason, "error")
    if optimal is None or length is None:
        return "error"
    tol = REL_TOL * max(optimal, 1.0)
    if length < optimal - tol:
        return "error"
    return "optimal" if length <= optimal + tol else "longer"
