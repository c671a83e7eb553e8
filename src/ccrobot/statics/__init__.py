"""Static model: the group-parallel solver, its per-beam reference, and results."""

from ccrobot.statics.kernel import (
    CONVERGED,
    DIVERGED,
    MAX_ITERATIONS,
    NON_FINITE,
    STATUS_NAMES,
)
from ccrobot.statics.solve import Contact, StaticsResult, model_arrays, solve

__all__ = ["CONVERGED", "DIVERGED", "MAX_ITERATIONS", "NON_FINITE", "STATUS_NAMES", "Contact",
           "StaticsResult", "model_arrays", "solve"]
