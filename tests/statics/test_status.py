"""Status codes: every code, honest residuals, raise_for_status.

Conventions: see tests/statics/cases.py (SI inside; beam index i is 0-based).
"""

from __future__ import annotations

import numpy as np
import pytest

import ccrobot
from ccrobot.baselines.rod import solve_rod
from ccrobot.statics import (
    BEAM_ANGLE_LIMIT,
    BUCKLED,
    CONVERGED,
    DIVERGED,
    MAX_ITERATIONS,
    NO_EQUILIBRIUM_ON_LOAD_PATH,
    NON_FINITE,
    SHOOTING_FAILED,
    STATUS_NAMES,
    Status,
)
from ccrobot.statics import loop as statics_loop
from statics.cases import (
    tensions,
)

# max_beam_angle 0.39 rad: below the 0.40 rad at which a notch's rims close (the rims cap a
# beam's rotation there, so a wider limit could never be reached)
STATUS_OPTS = dict(max_iter=5, continuation=False, max_beam_angle=0.39, tol=1e-10)


def test_converged_max_iterations_and_beam_angle_limit_in_one_batch(single):
    """One batch, shared options (5 iterations, no continuation, 0.39 rad beam limit):
    0.5 N converges in 4 iterations; 7 N needs 10 (its solution has beams below 0.39 rad);
    20 N has an equilibrium with beams at 0.40 rad (closed notches), beyond the limit
    (BEAM_ANGLE_LIMIT, which
    the lumped codes before Status called "diverged"). Every non-converged element reports a
    residual >= tol, and raise_for_status raises."""
    t = np.array([tensions(C1=0.5), tensions(C1=7.0), tensions(C1=20.0)])
    res = ccrobot.solve(single, t, **STATUS_OPTS)
    np.testing.assert_array_equal(res.status, [CONVERGED, MAX_ITERATIONS, BEAM_ANGLE_LIMIT])
    assert list(res.status_names) == ["converged", "max_iterations", "beam_angle_limit"]
    assert STATUS_NAMES == {0: "converged", 1: "max_iterations", 2: "non_finite", 3: "diverged",
                            4: "beam_angle_limit", 5: "buckled",
                            6: "no_equilibrium_on_load_path", 7: "shooting_failed",
                            8: "friction_runaway", 9: "rim_contact_failed"}
    assert res.residual[0] < 1e-10
    assert np.all(res.residual[1:] >= 1e-10)
    assert res.iterations[1] == 5
    with pytest.raises(RuntimeError, match="2 of 3"):
        res.raise_for_status()
    # the codes are honest: with the defaults both hard cases have a solution, the 7 N one
    # inside the beam limit, the 20 N one beyond it
    full = ccrobot.solve(single, t[1:])
    assert np.all(full.converged)
    assert np.abs(full.state[0, :, 2]).max() < 0.39 < np.abs(full.state[1, :, 2]).max()
    assert ccrobot.solve(single, t[:1], **STATUS_OPTS).raise_for_status().converged.all()


# One case per code with the shared options above (continuation off): 0.5 N converges; 7 N
# runs out of iterations; a 1e300 N tip force overflows the beam's axial response; a 120 N
# compressive tip load with a 1 uN lateral imperfection buckles the column and the residual
# runs away; 20 N has its equilibrium beyond the 0.39 rad limit; 1e300 N of cable tension
# reaches a fixed point only with a beam past buckling.
STATUS_CASES = {
    "converged": (tensions(C1=0.5), [0.0, 0.0, 0.0], CONVERGED),
    "max_iterations": (tensions(C1=7.0), [0.0, 0.0, 0.0], MAX_ITERATIONS),
    "non_finite": (np.zeros(8), [1e300, 0.0, 0.0], NON_FINITE),
    "diverged": (np.zeros(8), [-1e-6, 0.0, -120.0], DIVERGED),
    "beam_angle_limit": (tensions(C1=20.0), [0.0, 0.0, 0.0], BEAM_ANGLE_LIMIT),
    "buckled": (tensions(C1=1e300), [0.0, 0.0, 0.0], BUCKLED),
}


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
def test_every_status_code_in_one_batch(single):
    """Every code of the core's direct solve in one batch, the same codes from the per-beam
    loop reference; NO_EQUILIBRIUM_ON_LOAD_PATH (which needs continuation on) from the same
    options with continuation, and SHOOTING_FAILED from the rod (its own code)."""
    t = np.array([c[0] for c in STATUS_CASES.values()])
    tip_force = np.array([c[1] for c in STATUS_CASES.values()])
    want = [c[2] for c in STATUS_CASES.values()]
    res = ccrobot.solve(single, t, tip_force=tip_force, **STATUS_OPTS)
    np.testing.assert_array_equal(res.status, want)
    assert list(res.status_names) == list(STATUS_CASES)
    loop = ccrobot.solve(single, t, tip_force=tip_force, method="loop", **STATUS_OPTS)
    np.testing.assert_array_equal(loop.status, want)
    np.testing.assert_array_equal(res.load_fraction, 1.0)  # the full load was applied
    with_continuation = dict(STATUS_OPTS, continuation=True)
    path = ccrobot.solve(single, tensions(C1=9.0), **with_continuation)
    assert path.status == NO_EQUILIBRIUM_ON_LOAD_PATH
    assert 0.0 < path.load_fraction < 1.0
    loop_path = ccrobot.solve(single, tensions(C1=9.0), method="loop", **with_continuation)
    assert loop_path.status == NO_EQUILIBRIUM_ON_LOAD_PATH
    assert loop_path.load_fraction == path.load_fraction
    seen = set(res.status.tolist()) | {int(path.status)}
    # FRICTION_RUNAWAY needs a previous result (tests/statics/test_friction_memory.py);
    # RIM_CONTACT_FAILED guards the rim-force solve, which no preset load makes fail
    assert seen == set(Status) - {Status.SHOOTING_FAILED, Status.FRICTION_RUNAWAY,
                                  Status.RIM_CONTACT_FAILED}


def test_the_reason_is_right_for_each_failure(single):
    """The specific reason, checked against the state: BEAM_ANGLE_LIMIT leaves a beam beyond
    the limit; DIVERGED has a residual 1e6 x larger than an earlier one while every beam is
    inside the limit; BUCKLED reports no residual (its map step was safeguarded)."""
    t = np.array([c[0] for c in STATUS_CASES.values()])
    tip_force = np.array([c[1] for c in STATUS_CASES.values()])
    res = ccrobot.solve(single, t, tip_force=tip_force, **STATUS_OPTS)
    k = list(STATUS_CASES)
    assert np.abs(res.state[k.index("beam_angle_limit"), :, 2]).max() > 0.39
    assert np.abs(res.state[k.index("diverged"), :, 2]).max() <= 0.39
    assert res.residual[k.index("diverged")] > 1e-10
    assert res.residual[k.index("buckled")] == np.inf


def test_load_fraction_is_below_one_exactly_for_no_equilibrium_on_the_load_path(single):
    """A sweep of tensions with continuation on and a tight iteration budget: some cases are
    solved directly, some through continuation, some not at all (with 6 iterations per
    attempt: 0-7 N directly, 8 N through continuation, 9-18 N not; with 8 every case
    converges since the continuation's bound is on its step rather than on 24 attempts)."""
    t = np.linspace(0.0, 30.0, 31)[:, None] * tensions(C1=1.0)
    res = ccrobot.solve(single, t, max_iter=6)
    short = res.load_fraction < 1.0
    np.testing.assert_array_equal(short, res.status == NO_EQUILIBRIUM_ON_LOAD_PATH)
    assert short.any() and (~short).any() and res.converged.any()
    assert np.all((res.load_fraction >= 0.0) & (res.load_fraction <= 1.0))


def test_raise_for_status_names_the_reason(single):
    t = np.array([tensions(C1=0.5), tensions(C1=20.0)])
    res = ccrobot.solve(single, t, **STATUS_OPTS)
    with pytest.raises(RuntimeError, match=r"1 of 2 .*beam_angle_limit: a beam rotated beyond "
                                           r"max_beam_angle.*first at index \(1,\)"):
        res.raise_for_status()


def test_the_status_enum_is_shared_by_core_loop_and_rod(single):
    """One Status type: the loop reference returns its members, the rod reports the same
    values for the same situations (running out of iterations; continuation short of the
    load), and the rod's own SHOOTING_FAILED is a member too."""
    assert statics_loop.Status is Status
    core = ccrobot.solve(single, tensions(C1=7.0), max_iter=1, continuation=False)
    rod = solve_rod(single, {"C1": 7.0}, max_iter=1, continuation=False)
    assert Status(int(core.status)) is Status(int(rod.status)) is Status.MAX_ITERATIONS
    rod_path = solve_rod(single, {"C1": 7.0}, max_iter=1)
    assert rod_path.status == Status.NO_EQUILIBRIUM_ON_LOAD_PATH
    assert 0.0 <= rod_path.load_fraction < 1.0
    assert solve_rod(single, {"C1": 2.0}).load_fraction == 1.0
    assert Status(SHOOTING_FAILED).name == "SHOOTING_FAILED"


def test_a_buckled_element_never_reports_a_converged_residual(single):
    res = ccrobot.solve(single, tensions(C1=1e300), continuation=False)
    assert res.status == BUCKLED
    assert res.residual >= 1e-10


def test_one_absurd_load_does_not_raise_for_the_batch(single):
    tip_force = np.zeros((2, 3))
    tip_force[1, 0] = 2.4e8  # [N]
    res = ccrobot.solve(single, np.zeros((2, 8)), tip_force=tip_force)
    assert res.status[0] == CONVERGED and res.status[1] != CONVERGED


def test_raise_for_status_passes_for_an_all_converged_batch(single):
    res = ccrobot.solve(single, np.linspace(0, 3, 4)[:, None] * np.eye(8)[0])
    assert res.raise_for_status() is res


# --------------------------------------------------------------------------------------
