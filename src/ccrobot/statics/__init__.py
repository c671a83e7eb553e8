"""Static model: the reusable forward model (:class:`Solver`), its loads, results and exit
status, and the per-beam loop reference.

Modules: :mod:`~ccrobot.statics.solver` (Solver, solve), :mod:`~ccrobot.statics.loads`
(Contact, tensions), :mod:`~ccrobot.statics.result` (StaticsResult),
:mod:`~ccrobot.statics.status` (Status and the table of codes), :mod:`~ccrobot.statics.model`
(the robot as solver arrays), :mod:`~ccrobot.statics.loop` (the per-beam reference),
:mod:`~ccrobot.statics.strain_scale` (the strain-safe scale of a tension set); private:
``_kernel`` (compiled Algorithm 1), ``_entry`` (flat-buffer entry points), ``_layout`` (the
one definition of the flat buffers).
"""

from ccrobot.statics.jacobian import Jacobian
from ccrobot.statics.loads import Contact
from ccrobot.statics.model import ModelArrays, cable_entry_directions, model_arrays_from_robot
from ccrobot.statics.result import StaticsResult
from ccrobot.statics.solver import Solver, solve, solver_for
from ccrobot.statics.status import (
    BEAM_ANGLE_LIMIT,
    BUCKLED,
    CONVERGED,
    DIVERGED,
    FRICTION_RUNAWAY,
    MAX_ITERATIONS,
    NO_EQUILIBRIUM_ON_LOAD_PATH,
    NON_FINITE,
    RIM_CONTACT_FAILED,
    SHOOTING_FAILED,
    STATUS_NAMES,
    STATUS_REASONS,
    Status,
)
from ccrobot.statics.strain_scale import ScaleStatus, StrainSafeScale, strain_safe_scale


def model_arrays(robot) -> ModelArrays:
    """The solver arrays of ``robot`` (those of the Solver :func:`solve` uses for it)."""
    return solver_for(robot).model


__all__ = ["BEAM_ANGLE_LIMIT", "BUCKLED", "CONVERGED", "DIVERGED", "FRICTION_RUNAWAY",
           "MAX_ITERATIONS", "NON_FINITE", "NO_EQUILIBRIUM_ON_LOAD_PATH", "RIM_CONTACT_FAILED",
           "SHOOTING_FAILED", "STATUS_NAMES", "STATUS_REASONS", "Contact", "Jacobian", "ModelArrays",
           "ScaleStatus", "Solver", "StaticsResult", "Status", "StrainSafeScale",
           "cable_entry_directions", "model_arrays", "model_arrays_from_robot", "solve",
           "solver_for", "strain_safe_scale"]
