"""ccrobot.control.inverse: reachable targets met (checked by the forward model), every status,
the constraints (pretension, limits, strain, co-tension), friction memory, a carried Jacobian,
batch == single, and bad inputs (docs/control.md, "Inverse statics")."""

from __future__ import annotations

import numpy as np
import pytest

import ccrobot
from ccrobot.control import InverseResult, InverseStatus, inverse
from ccrobot.control.gauss_newton import antagonistic_pairs

#: The antagonistic pairs of the presets (0-based): C1/C5, C2/C6, C3/C7, C4/C8.
PAIRS = np.array([[0, 4], [1, 5], [2, 6], [3, 7]])
T_START = np.array([2.0, 0.3, 0.3, 0.3, 0.3, 0.3, 1.0, 0.3])


@pytest.fixture(scope="module")
def solver(dual):
    return ccrobot.Solver(dual)


@pytest.fixture(scope="module")
def current(solver):
    return solver.solve(T_START)


def _reachable_targets(solver, current, n=6, seed=0, sigma=0.15):
    """Tip positions of the forward model at tensions near T_START (with its memory)."""
    rng = np.random.default_rng(seed)
    T = np.clip(T_START + rng.normal(0, sigma, size=(n, 8)), 0.3, 10.0)
    return solver.solve(T, previous=current.span_tensions, x0=current.state).tip_position


def _cotension(T, pairs, lo=0.3):
    return np.minimum(T[..., pairs[:, 0]], T[..., pairs[:, 1]]) - lo


def test_warm_targets_are_met_and_the_forward_model_agrees(solver, current):
    targets = _reachable_targets(solver, current)
    for p in targets:
        out = inverse(solver, p, previous=current, x0_tensions=T_START)
        assert isinstance(out, InverseResult)
        assert out.status == InverseStatus.OK, out.reason
        assert out.error_mm <= 0.05
        # the reported tip is the forward model's at the returned tensions, with the memory
        fwd = solver.solve(out.tensions, previous=current)
        np.testing.assert_allclose(fwd.tip_position, out.tip_position, atol=1e-9)  # [m]
        np.testing.assert_allclose(out.result.tip_position, out.tip_position, atol=0)
        assert np.linalg.norm(fwd.tip_position - p) * 1e3 <= 0.05
        assert np.all(out.tensions >= 0.3) and np.all(out.tensions <= 10.0)
        assert out.solves >= out.iterations >= 1


def test_cold_targets_are_met_without_pair_co_tension(solver, current):
    """From the pretension floor and straight: every reachable target met, and no pair of
    antagonists both above the floor (least co-tension) although the targets came from
    tensions with co-tension on every pair."""
    pairs = PAIRS
    targets = _reachable_targets(solver, current, seed=1)
    out = inverse(solver, targets)
    assert out.status.tolist() == [InverseStatus.OK] * len(targets)
    assert np.all(out.error_mm <= 0.05)
    assert np.all(_cotension(out.tensions, pairs) <= 1e-9)  # [N]


@pytest.mark.parametrize("name", ["single", "dual"])
def test_antagonistic_pairs_of_the_presets(name):
    """Opposite cables (180 deg apart) that end in the same segment."""
    np.testing.assert_array_equal(antagonistic_pairs(ccrobot.load_robot(name)), PAIRS)


def test_batch_equals_single(solver, current):
    targets = _reachable_targets(solver, current, n=4, seed=2).reshape(2, 2, 3)
    out = inverse(solver, targets, previous=current, x0_tensions=T_START)
    assert out.tensions.shape == (2, 2, 8) and out.status.shape == (2, 2)
    assert out.reason.shape == (2, 2) and out.jacobian.shape == (2, 2, 3, 8)
    for i in range(2):
        for k in range(2):
            one = inverse(solver, targets[i, k], previous=current, x0_tensions=T_START)
            assert int(one.status) == int(out.status[i, k])
            assert isinstance(one.reason, str)
            np.testing.assert_allclose(out.tensions[i, k], one.tensions, atol=1e-6)  # [N]
            np.testing.assert_allclose(out.error_mm[i, k], one.error_mm, atol=1e-6)  # [mm]


def test_every_status_in_one_batch(dual):
    """OK, UNREACHABLE (20 mm above the tip), STRAIN_LIMIT (10 mm down: past the 8 % strain),
    NOT_CONVERGED (a budget of 2 iterations for a cold 5 mm move) and, with a solver that
    cannot solve the start, SOLVE_FAILED; each with its reason."""
    solver = ccrobot.Solver(dual)
    start = solver.solve(T_START)
    tip = start.tip_position
    targets = np.array([tip + [0.3e-3, 0.2e-3, 0], tip + [0, 0, 0.02], [3e-3, 1e-3, 0.03]])
    out = inverse(solver, targets, previous=start, x0_tensions=T_START)
    assert out.status.tolist() == [
        InverseStatus.OK,
        InverseStatus.UNREACHABLE,
        InverseStatus.STRAIN_LIMIT,
    ]
    assert out.error_mm[1] > 15.0 and out.error_mm[2] > 5.0  # [mm]: the nearest poses
    assert np.max(out.result.peak_strain[2]) <= solver.robot.material.strain_limit
    assert "nearest" in out.reason[1] and "strain limit" in out.reason[2]
    slow = inverse(solver, tip + [5e-3, 0, -1e-3], max_iter=1)
    assert slow.status == InverseStatus.NOT_CONVERGED and "max_iter" in slow.reason
    broken = ccrobot.Solver(dual, continuation=False, max_iter=1)
    failed = inverse(broken, tip, x0_tensions=[9.0, 0.3, 0.3, 0.3, 0.3, 0.3, 9.0, 0.3])
    assert failed.status == InverseStatus.SOLVE_FAILED
    assert not bool(failed.result.converged)


def test_unreachable_returns_the_nearest_pose_scipy_finds(solver):
    """A lateral 0.58 mm step at constant z from a bent state: the nearest pose (found by
    scipy.optimize.least_squares, trf with bounds, on the same residual) lies 0.0547 mm away;
    the inverse reports UNREACHABLE within 0.004 mm of that distance."""
    from scipy.optimize import least_squares

    T0 = np.array([3.0, 1.0, 0.3, 0.3, 0.3, 0.3, 1.0, 0.3])
    target = solver.solve(T0).tip_position + np.array([0.5e-3, 0.3e-3, 0.0])
    out = inverse(solver, target, x0_tensions=T0)
    assert out.status == InverseStatus.UNREACHABLE

    def residual(T):
        return (solver.solve(T).tip_position - target) * 1e3  # [mm]

    ref = least_squares(residual, T0, bounds=(0.3, 10.0), xtol=1e-12, ftol=1e-12)
    nearest = np.linalg.norm(ref.fun)
    assert nearest == pytest.approx(0.0547, abs=0.00005)  # [mm]: unreachable at 0.05 mm
    assert nearest <= out.error_mm <= nearest + 0.004


def test_limits_and_pretension_are_respected(solver, current):
    target = _reachable_targets(solver, current, n=1, seed=4)[0]
    out = inverse(solver, target, pretension=0.5, limits=[2.2] * 8)
    assert np.all(out.tensions >= 0.5 - 1e-12) and np.all(out.tensions <= 2.2 + 1e-12)
    # a cap below what the target needs: the nearest pose within the cap
    capped = inverse(solver, target, limits=0.6)
    assert capped.status == InverseStatus.UNREACHABLE
    assert np.all(capped.tensions <= 0.6 + 1e-12) and capped.error_mm > 0.05


def test_a_lower_strain_limit_stops_the_tip_short(solver):
    """The target of 9 N on C1 strains segment A to 5.2 %; a limit of 3 % stops it."""
    T = np.array([9.0, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3])
    ref = solver.solve(T)
    assert np.max(ref.peak_strain) > 0.05
    out = inverse(solver, ref.tip_position, strain_limit=0.03)
    assert out.status == InverseStatus.STRAIN_LIMIT
    assert np.max(out.result.peak_strain) <= 0.03 and out.error_mm > 0.05
    assert inverse(solver, ref.tip_position).status == InverseStatus.OK


def test_friction_memory_changes_the_answer(solver):
    """From C1 pulled to 6 N, a target of the loading model at 4.5 N: with the memory of the
    6 N state the cables must be paid out past the dead band, so the answer differs from a
    memoryless (loading) inverse's, and only the memory answer meets the target when applied
    from the 6 N state, as the hardware would see it."""
    bent = np.array([6.0, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3])
    state = solver.solve(bent)
    target = solver.solve(np.array([4.5, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3])).tip_position
    mem = inverse(solver, target, previous=state, x0_tensions=bent)
    load = inverse(solver, target, x0_tensions=bent)
    assert mem.status == load.status == InverseStatus.OK
    assert np.abs(mem.tensions - load.tensions).max() > 0.05  # [N] (measured 0.072)
    hit = solver.solve(mem.tensions, previous=state).tip_position
    miss = solver.solve(load.tensions, previous=state).tip_position
    assert np.linalg.norm(hit - target) * 1e3 <= 0.05  # [mm]
    assert np.linalg.norm(miss - target) * 1e3 > 0.1  # [mm]


def test_a_carried_jacobian_tracks_a_circle_in_few_solves(solver, current):
    """Each step of a 5 mm circle (40 points, tip z free) from the last result, with its
    Jacobian: all OK in 2.0 solves a step on average (docs/control.md)."""
    c = current.tip_position
    out = inverse(solver, c + [2.5e-3, 0, 0], previous=current, x0_tensions=T_START, axes="xy")
    solves = []
    for k in range(1, 41):
        a = 2 * np.pi * k / 40
        out = inverse(
            solver,
            c + 2.5e-3 * np.array([np.cos(a), np.sin(a), 0.0]),
            previous=out.result,
            x0_tensions=out.tensions,
            jacobian=out.jacobian,
            axes="xy",
        )
        assert out.status == InverseStatus.OK and out.error_mm <= 0.05
        solves.append(int(out.solves))
    assert np.mean(solves) <= 2.5


def test_a_rotation_target_is_met(solver, current):
    T = T_START + np.array([0.4, 0.3, 0, 0.2, 0, 0, -0.3, 0])
    ref = solver.solve(T)
    out = inverse(
        solver, ref.tip_position, target_rotation=ref.tip_pose[:3, :3], x0_tensions=T_START
    )
    assert out.status == InverseStatus.OK, out.reason
    assert out.rotation_error_deg <= 0.1 and out.error_mm <= 0.05
    assert out.jacobian.shape == (6, 8)
    # a Jacobian from Solver.jacobian is accepted in place of the first one
    J = solver.jacobian(T_START)
    again = inverse(
        solver,
        ref.tip_position,
        target_rotation=ref.tip_pose[:3, :3],
        x0_tensions=T_START,
        jacobian=J,
    )
    assert again.status == InverseStatus.OK


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"target_position": [np.nan, 0, 0.04]}, "target_position"),
        ({"target_position": [0, 0.04]}, r"target_position has shape \(2,\)"),
        ({"target_position": "far"}, "target_position"),
        ({"limits": 0.2}, r"limits\[C1\] = 0.2 N: must exceed the pretension 0.3 N"),
        ({"limits": [5.0] * 7}, "limits"),
        ({"pretension": -1.0}, "pretension"),
        ({"pretension": ["a"] * 8}, "pretension"),
        ({"tol_mm": True}, "tol_mm"),
        ({"strain_limit": 0.0}, "strain_limit"),
        ({"tol_mm": 0.0}, "tol_mm"),
        ({"max_iter": 0}, "max_iter"),
        ({"effort_weight": 2.0}, "effort_weight"),
        ({"axes": "xq"}, "axes"),
        ({"target_rotation": np.ones((3, 3))}, "rotation matrix"),
        ({"target_rotation": np.eye(2)}, "target_rotation has shape"),
        ({"x0_tensions": [1.0, 2.0]}, "x0_tensions"),
        ({"previous": "state"}, "previous"),
        ({"jacobian": np.zeros((2, 8))}, "jacobian"),
        ({"jacobian": np.full((3, 8), np.nan)}, "jacobian"),
    ],
)
def test_bad_inputs_name_the_field(solver, kwargs, match):
    args = {"target_position": [0.0, 0.0, 0.04], **kwargs}
    target = args.pop("target_position")
    with pytest.raises(ValueError, match=match):
        inverse(solver, target, **args)


def test_solver_must_be_a_solver(dual):
    with pytest.raises(ValueError, match="solver"):
        inverse(dual, [0, 0, 0.04])
