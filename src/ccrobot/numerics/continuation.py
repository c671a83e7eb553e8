"""The load-continuation schedule shared by the core kernel, the loop reference and the rod.

When a direct solve at the full load fails, the load is applied as lambda * load with lambda
in (0, 1]: lambda starts at ``CONTINUATION_FIRST_STEP``, a converged attempt moves to it and
doubles the step (at most the rest of the load), a failed one keeps lambda and halves the step;
at most ``CONTINUATION_MAX_STEPS`` attempts. The lambda reached is each result's
``load_fraction``.
"""

from __future__ import annotations

from numba import njit

CONTINUATION_FIRST_STEP = 0.25
CONTINUATION_MAX_STEPS = 24


@njit(cache=True, error_model="numpy")
def scale_loads(lam, tensions, ext_force, t_out, f_out):
    """t_out = lam * tensions and f_out = lam * ext_force (one load-continuation level)."""
    for a in range(tensions.shape[0]):
        t_out[a] = lam * tensions[a]
    for e in range(ext_force.shape[0]):
        for c in range(3):
            f_out[e, c] = lam * ext_force[e, c]


@njit(cache=True, error_model="numpy")
def next_load_step(lam, lam_try, step, converged):
    """(lam, step) after an attempt at ``lam_try``: a success moves to it and doubles the step
    (at most the rest of the load), a failure keeps ``lam`` and halves the step.

    Examples
    --------
    >>> next_load_step(0.0, 0.25, 0.25, True)
    (0.25, 0.5)
    >>> next_load_step(0.25, 0.75, 0.5, False)
    (0.25, 0.25)
    """
    if converged:
        return lam_try, min(2.0 * step, 1.0 - lam_try)
    return lam, 0.5 * step
