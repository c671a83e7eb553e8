"""Exit status of a static solve: one code per load case, shared by every model.

The compiled core kernel, the per-beam loop reference (:mod:`ccrobot.statics.loop`) and the
Cosserat rod (:mod:`ccrobot.baselines.rod`) all report :class:`Status` members; a result's
``status`` array holds their integer values, ``status_names`` their names, and
``load_fraction`` how much of the load the reported state belongs to.

==  ==============================  ===========================================================
 0  CONVERGED                       max |g(x) - x| < tol at the full load (rod: tip wrench and
                                    shape change of a Newton step both < tol)
 1  MAX_ITERATIONS                  the iteration budget ``max_iter`` ran out first
 2  NON_FINITE                      a NaN or inf appeared in the iterate or the map
 3  DIVERGED                        the residual ran away (> 1e6 x the best one seen; rod:
                                    its outer residual)
 4  BEAM_ANGLE_LIMIT                a beam rotated beyond ``max_beam_angle`` (core, loop)
 5  BUCKLED                         a fixed point at which a beam is past its buckling load
                                    (not a valid equilibrium; core, loop)
 6  NO_EQUILIBRIUM_ON_LOAD_PATH     the direct solve failed and load continuation stopped
                                    short of the full load (core: its step below 2^-14 of the
                                    load; 12 halvings in a row, or 96 attempts: a slow iteration or
                                    a lost branch, not a proof that no equilibrium exists):
                                    ``load_fraction`` < 1 is the lambda it reached (the last
                                    converged load level)
 7  SHOOTING_FAILED                 the rod's Newton shooting stalled (singular Jacobian or no
                                    descent in its line search) far from a solution (rod)
 8  FRICTION_RUNAWAY                with friction memory (``previous=``): no equilibrium found
                                    from the previous state (the iteration ran away, or cycled
                                    between stick and slip); no load continuation is tried,
                                    since scaling the drive from 0 would erase the memory
 9  RIM_CONTACT_FAILED              a fixed point at which no rim force holds a closing notch
                                    at zero gap (the rims cannot carry the load; core, loop,
                                    rod)
==  ==============================  ===========================================================

The core and the loop reference check, after every map evaluation: non-finite, then the
tolerance (CONVERGED, or BUCKLED if the map had to reduce a beam's axial load there), then the
runaway, then the beam angle limit, then the budget. A direct attempt that fails (other than
NON_FINITE) starts load continuation when ``continuation`` is on; its result replaces the
direct one's code (CONVERGED, or NO_EQUILIBRIUM_ON_LOAD_PATH). The rod starts continuation
after any failed direct attempt.

``load_fraction`` is 1.0 whenever the full load was applied (a direct solve, converged or
not, or a continuation that reached lambda = 1), and < 1 exactly when the status is
``NO_EQUILIBRIUM_ON_LOAD_PATH``.

The module-level integer constants (``CONVERGED``, ...) are the same values as plain ints, for
the compiled kernels (numba folds module globals into constants).
"""

from __future__ import annotations

from enum import IntEnum


class Status(IntEnum):
    """Exit status of one load case (see the module docstring for what each code means).

    Examples
    --------
    >>> Status(4).name
    'BEAM_ANGLE_LIMIT'
    >>> int(Status.NO_EQUILIBRIUM_ON_LOAD_PATH)
    6
    """

    CONVERGED = 0
    MAX_ITERATIONS = 1
    NON_FINITE = 2
    DIVERGED = 3
    BEAM_ANGLE_LIMIT = 4
    BUCKLED = 5
    NO_EQUILIBRIUM_ON_LOAD_PATH = 6
    SHOOTING_FAILED = 7
    FRICTION_RUNAWAY = 8
    RIM_CONTACT_FAILED = 9


STATUS_NAMES = {int(s): s.name.lower() for s in Status}

STATUS_REASONS = {
    Status.CONVERGED: "converged to the tolerance at the full load",
    Status.MAX_ITERATIONS: "iteration budget (max_iter) exhausted before the tolerance",
    Status.NON_FINITE: "a NaN or inf appeared in the iterate or the map",
    Status.DIVERGED: "the residual ran away (grew over 1e6 x the best residual)",
    Status.BEAM_ANGLE_LIMIT: "a beam rotated beyond max_beam_angle",
    Status.BUCKLED: "fixed point with a beam past its buckling load (no valid equilibrium)",
    Status.NO_EQUILIBRIUM_ON_LOAD_PATH: "load continuation stopped short of the full load "
                                        "(core: load step below 2^-14 of the load; 12 halvings "
                                        "in a row, or 96 attempts; see load_fraction)",
    Status.SHOOTING_FAILED: "the rod's Newton shooting stalled away from a solution",
    Status.FRICTION_RUNAWAY: "with friction memory, no equilibrium was found from the "
                             "previous state (runaway or stick-slip cycling)",
    Status.RIM_CONTACT_FAILED: "no rim force holds a closing notch at zero gap",
}

CONVERGED = int(Status.CONVERGED)
MAX_ITERATIONS = int(Status.MAX_ITERATIONS)
NON_FINITE = int(Status.NON_FINITE)
DIVERGED = int(Status.DIVERGED)
BEAM_ANGLE_LIMIT = int(Status.BEAM_ANGLE_LIMIT)
BUCKLED = int(Status.BUCKLED)
NO_EQUILIBRIUM_ON_LOAD_PATH = int(Status.NO_EQUILIBRIUM_ON_LOAD_PATH)
SHOOTING_FAILED = int(Status.SHOOTING_FAILED)
FRICTION_RUNAWAY = int(Status.FRICTION_RUNAWAY)
RIM_CONTACT_FAILED = int(Status.RIM_CONTACT_FAILED)

__all__ = ["BEAM_ANGLE_LIMIT", "BUCKLED", "CONVERGED", "DIVERGED", "FRICTION_RUNAWAY",
           "MAX_ITERATIONS", "NON_FINITE", "NO_EQUILIBRIUM_ON_LOAD_PATH", "RIM_CONTACT_FAILED",
           "SHOOTING_FAILED", "STATUS_NAMES",
           "STATUS_REASONS", "Status"]
