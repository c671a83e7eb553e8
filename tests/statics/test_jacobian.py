"""Solver.jacobian: against independent central differences, physical identities (mirror
symmetry, Maxwell-Betti reciprocity), the rotation convention, friction memory (stick vs
slip), batch == single and bad inputs (docs/control.md, "Jacobian")."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import ccrobot
from ccrobot.statics import Jacobian

T_BENT = np.array([3.0, 1.0, 0.5, 0.5, 0.5, 0.5, 1.0, 0.0])  # C8 at 0 N: the one-sided path


@pytest.fixture(scope="module")
def solvers(single_linear, dual):
    return {"single-linear": ccrobot.Solver(single_linear), "dual": ccrobot.Solver(dual)}


@pytest.fixture(scope="module")
def reference(single_linear, dual):
    """Independent reference solvers: tol 1e-14, every case solved alone from straight."""
    return {
        "single-linear": ccrobot.Solver(single_linear, tol=1e-14, max_iter=3000),
        "dual": ccrobot.Solver(dual, tol=1e-14, max_iter=3000),
    }


def _vee_skew(W):
    return 0.5 * np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])


def _reference_jacobian(ref, T, h=3e-3, contacts=None, lengths=None):
    """Central differences (one-sided second order below h) of single cold solves: tip
    position (3, 8) and spatial angular velocity (3, 8), and body angular velocity; the
    cable-length Jacobian (8, 8) into ``lengths`` when given."""
    R0 = ref.solve(T, contacts=contacts).tip_pose[:3, :3]
    Jp, Js, Jb = np.zeros((3, 8)), np.zeros((3, 8)), np.zeros((3, 8))
    L = [None] * 8
    for a in range(8):
        e = np.zeros(8)
        e[a] = h
        if T[a] < h:
            f = [ref.solve(T + k * e, contacts=contacts) for k in (0, 1, 2)]
            dP = (-3 * f[0].tip_pose + 4 * f[1].tip_pose - f[2].tip_pose) / (2 * h)
            L[a] = (-3 * f[0].cable_lengths + 4 * f[1].cable_lengths - f[2].cable_lengths) / (2 * h)
        else:
            fp, fm = ref.solve(T + e, contacts=contacts), ref.solve(T - e, contacts=contacts)
            dP = (fp.tip_pose - fm.tip_pose) / (2 * h)
            L[a] = (fp.cable_lengths - fm.cable_lengths) / (2 * h)
        if lengths is not None:
            lengths[:, a] = L[a]
        Jp[:, a] = dP[:3, 3]
        Js[:, a] = _vee_skew(dP[:3, :3] @ R0.T)
        Jb[:, a] = _vee_skew(R0.T @ dP[:3, :3])
    return Jp, Js, Jb


def _rel(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


@pytest.mark.parametrize("name", ["single-linear", "dual"])
def test_tip_jacobian_matches_independent_central_differences(solvers, reference, name):
    """Relative error (Frobenius) <= 1e-5 against single cold solves at tol 1e-14 (measured
    1.7e-8 / 5.3e-8 for the position, 1.4e-8 / 8.3e-8 for the rotation on single-linear /
    dual at the reference's h = 3 mN: docs/control.md)."""
    J = solvers[name].jacobian(T_BENT)
    Jl = np.zeros((8, 8))
    Jp, Js, Jb = _reference_jacobian(reference[name], T_BENT, lengths=Jl)
    assert bool(J.valid)
    assert _rel(J.cable_length, Jl) <= 1e-5  # row: the cable, column: the tension
    assert J.tip_position.shape == (3, 8) and J.tip_rotation.shape == (3, 8)
    assert _rel(J.tip_position, Jp) <= 1e-5
    assert _rel(J.tip_rotation, Js) <= 1e-5
    # the convention is the spatial one: the body angular velocity is another matrix
    assert _rel(J.tip_rotation, Jb) > 1e-2


def test_central_difference_accuracy_of_the_docs(solvers, reference):
    """docs/control.md: below 1e-7 (position) and 2e-7 (rotation) on dual at the reference
    step 3 mN (measured 5.3e-8 and 8.3e-8)."""
    J = solvers["dual"].jacobian(T_BENT)
    Jp, Js, _ = _reference_jacobian(reference["dual"], T_BENT)
    assert _rel(J.tip_position, Jp) <= 1e-7
    assert _rel(J.tip_rotation, Js) <= 2e-7


def test_the_perturbed_solves_need_few_map_evaluations(dual):
    """docs/control.md: each warm perturbed solve at 1e-12 takes 4 to 7 map evaluations on
    dual (24 beams: a 72 x 72 dG/dx for implicit differentiation)."""
    from ccrobot.statics.jacobian import TENSION_STEP, tight_solver

    solver = ccrobot.Solver(dual)
    assert 3 * solver.n_beams == 72
    tight = tight_solver(solver)
    centre = tight.solve(T_BENT)
    T = np.repeat(T_BENT[None], 16, axis=0)
    for a in range(8):
        T[2 * a, a] += TENSION_STEP
        T[2 * a + 1, a] += TENSION_STEP if T_BENT[a] < TENSION_STEP else -TENSION_STEP
    res = tight.solve(T, x0=centre.state)
    assert res.converged.all()
    assert 4 <= res.iterations.min() and res.iterations.max() <= 7


def test_z_is_weakly_controllable_on_a_bent_dual(dual):
    """docs/control.md: at C1 3 N, C2 1 N, C7 1 N the tip position's smallest singular value
    is 0.037 mm/N, the largest two above 4 mm/N."""
    J = ccrobot.Solver(dual).jacobian(np.array([3.0, 1, 0.3, 0.3, 0.3, 0.3, 1, 0.3]))
    sv = np.linalg.svd(J.tip_position * 1e3, compute_uv=False)  # [mm/N]
    assert sv[2] == pytest.approx(0.037, abs=0.0005)
    assert sv[1] > 4.0


def test_pulling_c1_bends_toward_plus_x_and_turns_about_plus_y(solvers):
    """C1 sits at +x: pulling it moves the tip to +x and turns it about +y (right hand)."""
    J = solvers["single-linear"].jacobian(np.full(8, 0.5))
    assert J.tip_position[0, 0] > 1e-5  # [m/N]
    assert J.tip_rotation[1, 0] > 1e-3  # [rad/N]


@pytest.mark.parametrize("name", ["single-linear", "dual"])
def test_antagonist_columns_are_mirror_images(solvers, name):
    """Equal tensions on all cables: the robot stays straight and symmetric under the mirror
    x -> -x, which swaps C1 (0 deg) and C5 (180 deg): their columns are mirror images (x and
    the rotation about y flip, z and the rotation about x keep)."""
    J = solvers[name].jacobian(np.full(8, 1.0))
    c1, c5 = J.tip_position[:, 0], J.tip_position[:, 4]
    scale = np.abs(c1).max()
    np.testing.assert_allclose(c5, [-c1[0], c1[1], c1[2]], atol=1e-9 * scale)
    w1, w5 = J.tip_rotation[:, 0], J.tip_rotation[:, 4]
    np.testing.assert_allclose(w5, [w1[0], -w1[1], -w1[2]], atol=1e-9 * np.abs(w1).max())


@pytest.mark.parametrize("name", ["single-linear", "dual"])
def test_maxwell_betti_reciprocity_of_frictionless_cables(name):
    """With frictionless cables (mu = 0) the tension of cable a is the generalised force
    conjugate to its path length: the statics derive from a potential U(x) - sum T_a l_a(x),
    so d l_a / d T_b = d l_b / d T_a (the matrix is symmetric). Friction (mu = 0.23) breaks
    it: the test fails if the cable-length Jacobian is transposed or mis-indexed."""
    robot = ccrobot.load_robot(name)
    frictionless = dataclasses.replace(robot, cables=dataclasses.replace(robot.cables, mu=0.0))
    T = np.array([3.0, 1.0, 0.5, 0.5, 0.5, 0.5, 1.0, 0.2])
    C = ccrobot.Solver(frictionless).jacobian(T).cable_length
    assert C.shape == (8, 8)
    assert np.abs(C - C.T).max() <= 1e-7 * np.abs(C).max()  # measured 1e-9 .. 7e-9
    C_mu = ccrobot.Solver(robot).jacobian(T).cable_length
    assert np.abs(C_mu - C_mu.T).max() > 1e-4 * np.abs(C_mu).max()  # measured 9e-4 .. 5e-3
    # pulling a cable shortens it
    assert np.all(np.diag(C) < 0)


def test_contact_jacobian_matches_central_differences(solvers, reference):
    """d p_tip / d F at s = 10 mm against a force of +-3 mN in each direction."""
    solver, ref = solvers["dual"], reference["dual"]
    J = solver.jacobian(T_BENT, contact_s=0.01, contact_theta=0.3)
    assert J.contact.shape == (3, 3) and J.tip_rotation_contact.shape == (3, 3)
    h = 3e-3
    R0 = ref.solve(T_BENT).tip_pose[:3, :3]
    for j in range(3):
        f = np.zeros(3)
        f[j] = h
        Pp = ref.solve(T_BENT, contacts=ccrobot.Contact(f, s=0.01, theta=0.3)).tip_pose
        Pm = ref.solve(T_BENT, contacts=ccrobot.Contact(-f, s=0.01, theta=0.3)).tip_pose
        np.testing.assert_allclose(
            J.contact[:, j], (Pp - Pm)[:3, 3] / (2 * h), atol=1e-5 * np.abs(J.contact).max()
        )
        w = _vee_skew((Pp - Pm)[:3, :3] @ R0.T / (2 * h))
        np.testing.assert_allclose(
            J.tip_rotation_contact[:, j], w, atol=1e-5 * np.abs(J.tip_rotation_contact).max()
        )
    # the tension Jacobian is unchanged by the zero-force probe contact
    np.testing.assert_allclose(
        J.tip_position,
        solver.jacobian(T_BENT).tip_position,
        rtol=0,
        atol=1e-8 * np.abs(J.tip_position).max(),
    )


def test_backbone_jacobian_matches_central_differences(solvers, reference):
    solver, ref = solvers["dual"], reference["dual"]
    J = solver.jacobian(T_BENT, backbone=True)
    P = solver.n_beams
    assert J.backbone.shape == (P, 3, 8)
    h = 3e-3
    for a in (0, 3):
        e = np.zeros(8)
        e[a] = h
        q = [ref.solve(T_BENT + s * e).T_base_beam_tip[:, :3, 3] for s in (1, -1)]
        np.testing.assert_allclose(
            J.backbone[..., a], (q[0] - q[1]) / (2 * h), atol=1e-5 * np.abs(J.backbone).max()
        )
    # the proximal points move less than the distal ones
    assert np.abs(J.backbone[0]).max() < np.abs(J.backbone[-1]).max()


def test_batch_equals_single(solvers):
    solver = solvers["dual"]
    rng = np.random.default_rng(3)
    T = rng.uniform(0.3, 2.5, size=(2, 3, 8))
    J = solver.jacobian(T, backbone=True, contact_s=0.02)
    assert J.tip_position.shape == (2, 3, 3, 8)
    assert J.backbone.shape == (2, 3, solver.n_beams, 3, 8)
    assert J.contact.shape == (2, 3, 3, 3) and J.valid.shape == (2, 3)
    for i in range(2):
        for k in range(3):
            one = solver.jacobian(T[i, k], backbone=True, contact_s=0.02)
            for field in ("tip_position", "tip_rotation", "backbone", "contact", "cable_length"):
                a, b = getattr(J, field)[i, k], getattr(one, field)
                np.testing.assert_allclose(a, b, rtol=0, atol=1e-7 * np.abs(b).max())


@pytest.fixture(scope="module")
def loaded(single_linear):
    """A state reached by pulling C1 in to 4 N (loading friction)."""
    solver = ccrobot.Solver(single_linear)
    T = np.array([4.0, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3])
    return solver, T, solver.solve(T)


class TestFrictionMemory:
    """A state reached by pulling C1 in (loading, solved with itself as the memory): pulling
    further slips (the loading Jacobian), paying out sticks (the tip does not move: the dead
    band of the hardware's hysteresis); the central difference is their mean."""

    def test_pulling_in_slips_like_loading(self, loaded):
        solver, T, state = loaded
        inc = solver.jacobian(T, previous=state, direction="increase").tip_position[:, 0]
        load = solver.jacobian(T).tip_position[:, 0]
        assert _rel(inc, load) < 0.005  # measured 0.00026

    def test_paying_out_sticks(self, loaded):
        solver, T, state = loaded
        dec = solver.jacobian(T, previous=state, direction="decrease").tip_position[:, 0]
        load = solver.jacobian(T).tip_position[:, 0]
        assert np.linalg.norm(dec) < 1e-6 * np.linalg.norm(load)  # measured 2e-11
        # without memory, paying out moves the tip (the unloading friction law)
        unl = solver.jacobian(T, unloading=True, direction="decrease").tip_position[:, 0]
        assert np.linalg.norm(unl) > 0.9 * np.linalg.norm(load)

    def test_central_is_the_mean_of_the_two_responses(self, loaded):
        solver, T, state = loaded
        J = {
            d: solver.jacobian(T, previous=state, direction=d).tip_position[:, 0]
            for d in ("central", "increase", "decrease")
        }
        assert _rel(J["central"], 0.5 * (J["increase"] + J["decrease"])) < 1e-3

    def test_previous_changes_the_jacobian_of_a_stuck_state(self, loaded):
        """A small pay-out (0.05 N) from the loaded state sticks: its central Jacobian with
        the memory differs from the loading one by > 3 % (measured 6.5 %); a pull (0.5 N)
        keeps slipping and matches the loading Jacobian there within 0.1 %."""
        solver, T, state = loaded
        back = T.copy()
        back[0] -= 0.05
        stuck = solver.jacobian(back, previous=state).tip_position[:, 0]
        assert _rel(stuck, solver.jacobian(back).tip_position[:, 0]) > 0.03
        pull = T.copy()
        pull[0] += 0.5
        slip = solver.jacobian(pull, previous=state).tip_position[:, 0]
        assert _rel(slip, solver.jacobian(pull).tip_position[:, 0]) < 1e-3


@pytest.mark.parametrize("direction", ["increase", "decrease"])
def test_one_sided_stencils_agree_with_central_where_the_model_is_smooth(solvers, direction):
    """Without memory (unloading friction, one smooth regime) the one-sided second-order
    derivatives equal the central one to the stencils' truncation error."""
    J = solvers["dual"].jacobian(T_BENT + 0.5, unloading=True, direction=direction)
    Jc = solvers["dual"].jacobian(T_BENT + 0.5, unloading=True)
    assert _rel(J.tip_position, Jc.tip_position) <= 1e-4  # measured 4e-8
    assert _rel(J.tip_rotation, Jc.tip_rotation) <= 1e-4


def test_a_pay_out_below_two_steps_has_no_column(solvers):
    T = np.array([2.0, 0.001, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3])
    J = solvers["dual"].jacobian(T, direction="decrease")
    assert np.isnan(J.tip_position[:, 1]).all() and np.isfinite(J.tip_position[:, 0]).all()


def test_result_is_the_solved_state(solvers):
    solver = solvers["dual"]
    J = solver.jacobian(T_BENT)
    assert isinstance(J, Jacobian)
    np.testing.assert_allclose(
        J.result.tip_position, solver.solve(T_BENT).tip_position, atol=1e-9
    )  # [m]: the solver's 1e-8 tolerance vs 1e-12


def test_a_failed_solve_gives_nan_and_valid_false(dual):
    """A state past the beam angle limit (40 N on C1, no load continuation) is invalid; the
    other case of the batch is not."""
    solver = ccrobot.Solver(dual, continuation=False)
    J = solver.jacobian(np.array([[40.0, 0, 0, 0, 0, 0, 0, 0], [0.5] * 8]))
    assert J.valid.tolist() == [False, True]
    assert J.result.status[0] == ccrobot.Status.BEAM_ANGLE_LIMIT
    assert np.isnan(J.tip_position[0]).all() and np.isnan(J.cable_length[0]).all()
    assert np.isfinite(J.tip_position[1]).all()


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"step": 0.0}, "step"),
        ({"force_step": -1.0}, "force_step"),
        ({"direction": "up"}, "direction"),
        ({"contact_s": float("nan")}, "contact_s"),
        ({"contacts": [ccrobot.Contact([0, 0, 0.01], s=0.01)] * 4, "contact_s": 0.02}, "at most 3"),
    ],
)
def test_bad_inputs_name_the_field(solvers, kwargs, match):
    with pytest.raises(ValueError, match=match):
        solvers["dual"].jacobian(T_BENT, **kwargs)


def test_bad_tensions_are_refused(solvers):
    with pytest.raises(ValueError, match="tensions"):
        solvers["dual"].jacobian(np.full(7, 1.0))


def test_user_contacts_are_kept_in_every_perturbed_case(solvers):
    """A contact given by the caller loads the state and every perturbation: the Jacobian
    under it is that of the loaded robot (it differs from the free one) and a batch-shaped
    contact gives each case its own load, as single calls do."""
    solver = solvers["dual"]
    c = ccrobot.Contact([0.0, 0.1, 0.0], s=0.03)
    J = solver.jacobian(T_BENT, contacts=c, contact_s=0.02)
    free = solver.jacobian(T_BENT)
    assert _rel(J.tip_position, free.tip_position) > 1e-3
    np.testing.assert_allclose(
        J.result.tip_position, solver.solve(T_BENT, contacts=c).tip_position, atol=1e-9
    )
    forces = np.array([[0.0, 0.1, 0.0], [0.05, 0.0, 0.0]])
    Jb = solver.jacobian(np.stack([T_BENT, T_BENT]), contacts=ccrobot.Contact(forces, s=0.03))
    for k in range(2):
        one = solver.jacobian(T_BENT, contacts=ccrobot.Contact(forces[k], s=0.03))
        np.testing.assert_allclose(
            Jb.tip_position[k], one.tip_position, rtol=0, atol=1e-7 * np.abs(one.tip_position).max()
        )
