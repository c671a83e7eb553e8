"""Small compiled numerics shared by the static solvers (core kernel, loop reference, rod):
Anderson-accelerated fixed points, the load-continuation schedule, a small dense linear solve
and the wrench of point forces expressed at a frame."""

from ccrobot.numerics.continuation import (
    CONTINUATION_FIRST_STEP,
    CONTINUATION_MAX_ATTEMPTS,
    CONTINUATION_MAX_CUTS,
    CONTINUATION_MIN_STEP,
    continuation_stops,
    next_load_step,
    scale_loads,
)
from ccrobot.numerics.dense import solve_linear_in_place
from ccrobot.numerics.fixed_point import anderson_step
from ccrobot.numerics.wrench import add_point_force, wrench_at_frame

__all__ = ["CONTINUATION_FIRST_STEP", "CONTINUATION_MAX_ATTEMPTS", "CONTINUATION_MAX_CUTS",
           "CONTINUATION_MIN_STEP", "add_point_force", "anderson_step", "continuation_stops",
           "next_load_step", "scale_loads", "solve_linear_in_place", "wrench_at_frame"]
