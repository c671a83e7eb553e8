"""The load-continuation schedule shared by the core kernel, the loop reference and the rod.

When a direct solve at the full load fails, the load is applied as lambda * load with lambda
in (0, 1]: lambda starts at ``CONTINUATION_FIRST_STEP``, a converged attempt moves to it and
doubles the step (at most the rest of the load), a failed one keeps lambda and halves the step.
The core and the loop reference give the path up (:func:`continuation_stops`) after
``CONTINUATION_MAX_CUTS`` halvings in a row from one converged level, or once the step is
below ``CONTINUATION_MIN_STEP`` (no equilibrium was found that close beyond the last one:
where the branch ends, or the map changes abruptly, converged levels creep toward a limit
with one success between two failures and the cuts in a row stay few), or after
``CONTINUATION_MAX_ATTEMPTS`` attempts in all. The lambda reached is each result's
``load_fraction``.
"""

from __future__ import annotations

from numba import njit

CONTINUATION_FIRST_STEP = 0.25

#: Halvings of the load step in a row from one converged level before the path is given up
#: (from the first step: down to 1/4096 of it).
CONTINUATION_MAX_CUTS = 12

#: The smallest load step tried (12 halvings of the first step, 6.1e-5 of the load): a path
#: whose step falls below it ends, whether the failures came in a row or between successes.
CONTINUATION_MIN_STEP = CONTINUATION_FIRST_STEP / 4096.0

#: Attempts in all, failures included: a bound on the cost that a normal path cannot reach (a
#: path without failures takes at most 3 attempts, 0.25, 0.75, 1; a success never counts
#: against the step bounds and doubles the step again).
CONTINUATION_MAX_ATTEMPTS = 96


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


@njit(cache=True, error_model="numpy", inline="always")
def continuation_stops(step, cuts, attempts):
    """True when a load path is given up before its next attempt: ``step`` is the next step,
    ``cuts`` the failed attempts in a row since the last converged level, ``attempts`` the
    attempts so far (see the module docstring for the three bounds).

    Examples
    --------
    >>> continuation_stops(0.25 / 2**12, 12, 30), continuation_stops(0.25 / 2**13, 1, 30)
    (False, True)
    >>> continuation_stops(0.5 / 2**13, 13, 30), continuation_stops(0.25, 0, 96)
    (True, True)
    """
    return (
        cuts > CONTINUATION_MAX_CUTS
        or step < CONTINUATION_MIN_STEP
        or attempts >= CONTINUATION_MAX_ATTEMPTS
    )
