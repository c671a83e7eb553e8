"""ccrobot.identify: batch strokes == sequential, recovery of known parameters within two
standard errors, identifiability (an exactly collinear pair is held), bad input, the robot
file round trip."""

from __future__ import annotations

import tomllib
from dataclasses import replace

import numpy as np
import pytest

from ccrobot import Solver, load_robot
from ccrobot.frames import Recording, Stream
from ccrobot.identify import (
    FitData,
    apply_parameters,
    fit_data_from_sessions,
    identify,
    parameters_from_names,
    solve_strokes,
)
from ccrobot.robot.loading import robot_from_toml_dict
from ccrobot.robot.writing import toml_from_robot


def _strokes(n=14, top=5.0):
    """Two strokes (plane A on C1, plane B on C3), each 0 -> top -> 0 N, frames (2 n,)."""
    up = np.linspace(0.2, top, n // 2)
    ramp = np.concatenate([up, up[::-1]])
    t = np.zeros((2 * len(ramp), 8))
    t[: len(ramp), 0] = ramp
    t[len(ramp) :, 2] = ramp
    t[:, :] += 0.3  # pretension
    start = np.zeros(len(t), bool)
    start[[0, len(ramp)]] = True
    unl = np.tile(np.r_[np.zeros(len(up), bool), np.ones(len(up), bool)], 2)
    return t, start, unl


def _synthetic(robot, *, seed, sigma_p=0.1e-3, sigma_a=0.1 * np.pi / 180, n=14, top=8.5):
    """FitData of ``robot`` (solved with memory, TBCM) with Gaussian tracker noise; the
    strokes reach ``top`` N, past the material's onset (E_m acts only beyond it)."""
    t, start, unl = _strokes(n, top)
    tf = np.broadcast_to([0.0, 0.0, -0.1], (len(t), 3))  # a 10 g tip weight
    sol = solve_strokes(Solver(robot, tol=1e-10), t, start=start, tip_force=tf, unloading=unl)
    assert sol.settled and np.all(sol.status == 0)
    rng = np.random.default_rng(seed)
    T = sol.tip_pose.copy()
    T[:, :3, 3] += rng.normal(0, sigma_p, (len(t), 3))
    z = T[:, :3, 2] + rng.normal(0, sigma_a, (len(t), 3))
    T[:, :3, 2] = z / np.linalg.norm(z, axis=1, keepdims=True)
    return FitData(
        t, unl, np.array(tf), T, start, np.cumsum(start) - 1, ("a", "b"), np.arange(len(t)) * 0.05
    )


def test_batch_strokes_equal_the_sequential_solve(single):
    """The Jacobi sweeps reach the frame-by-frame recursion (friction with memory) to 1e-9 m,
    on strokes with a reversal (where spans stick)."""
    t, start, unl = _strokes(12, top=6.0)
    solver = Solver(single, tol=1e-10)
    sol = solve_strokes(solver, t, start=start, unloading=unl)
    assert sol.settled and sol.sweeps > 1  # memory changed something after sweep 0
    prev, tips = None, []
    for n in range(len(t)):
        if start[n]:
            prev = None
        r = solver.solve(t[n], x0=prev, previous=prev) if prev is not None else solver.solve(t[n])
        prev = r
        tips.append(r.tip_pose)
    err = np.abs(np.array(tips)[:, :3, 3] - sol.tip_pose[:, :3, 3]).max()
    assert err < 1e-9  # m
    # the paper's law differs on the unloading half (memory matters): > 1 um somewhere
    law = solver.solve(t, unloading=unl)
    assert np.abs(law.tip_pose[:, :3, 3] - sol.tip_pose[:, :3, 3]).max() > 1e-6
    # warm restart from the solution: one sweep, nothing changes
    again = solve_strokes(solver, t, start=start, x0=sol.state, spans0=sol.span_tensions)
    assert again.sweeps == 1
    assert np.abs(again.tip_pose - sol.tip_pose).max() < 1e-12


def test_recovers_known_parameters_within_two_standard_errors(single):
    """Data from a robot with known, perturbed parameters (TBCM, friction with memory, tracker
    noise 0.1 mm / 0.1 deg): every fitted parameter within 2 reported standard errors of the
    truth, and the standard errors small enough that a wrong answer would show."""
    params = parameters_from_names(single, ["root_length", "thickness_even", "E_m"])
    x_true = np.array([0.45, 0.96, 1.15])  # dL/w (prior 0.35), even beams -4 %, E_m +15 %
    truth = apply_parameters(single, params, x_true)
    data = _synthetic(truth, seed=11)
    res = identify(
        single, data, ["root_length", "thickness_even", "E_m"], angle_sigma=np.radians(0.1)
    )
    assert res.converged, res.message
    assert not res.held
    assert not any(r["at_bound"] for r in res.summary())
    z = (res.x - x_true) / res.standard_error
    assert np.all(np.abs(z) < 2), (res.x, x_true, res.standard_error)
    # informative: each standard error below a quarter of the perturbation from the prior
    assert np.all(res.standard_error < 0.25 * np.abs(x_true - res.x_prior))
    # the prior robot errs by far more than the noise; the identified by about the noise
    assert res.residual_stats["before"]["pos_mean_mm"] > 0.5
    assert res.residual_stats["after"]["pos_mean_mm"] < 0.2  # mm (noise: 0.16 mm mean)
    assert 0.7 < res.residual_stats["residual_sigma"] < 1.3  # noise units: model is right


def test_collinear_parameters_are_held_at_the_prior(single_linear):
    """Linear material: E and the web depth scale every beam's stiffness alike (EI, GA), so
    the data cannot tell them apart: one is held at its prior and reported, the other fitted."""
    params = parameters_from_names(single_linear, ["E", "beam_depth"])
    truth = apply_parameters(single_linear, params, [1.05, 1.0])
    data = _synthetic(truth, seed=2)
    res = identify(single_linear, data, ["E", "beam_depth"], angle_sigma=np.radians(0.1))
    assert res.converged, res.message
    assert len(res.held) == 1
    name = next(iter(res.held))
    assert "not separable" in res.held[name]
    k = [p.name for p in res.parameters].index(name)
    assert res.x[k] == res.x_prior[k] and np.isnan(res.standard_error[k])
    # the fitted one carries the whole 5 % stiffness change
    j = 1 - k
    assert abs(res.x[j] - 1.05) < 2 * res.standard_error[j] + 1e-4


def test_a_value_on_its_bound_is_flagged(single):
    """Data from a robot stiffer than the bound allows: the fit stops on the bound and says
    so (its standard error does not describe it)."""
    params = parameters_from_names(single, ["thickness_even"])
    truth = apply_parameters(single, params, [1.15])
    truth = replace(truth, material=replace(truth.material, E=truth.material.E * 1.2))
    res = identify(single, _synthetic(truth, seed=4, n=8), ["thickness_even"])
    (row,) = res.summary()
    assert row["fitted"] and row["at_bound"] and row["value"] == pytest.approx(1.15)
    # the trust region stops a few 1e-9 inside a bound (seen: 1.15 - 5e-9): still on it
    (row,) = replace(res, x=np.array([1.15 - 5e-9])).summary()
    assert row["at_bound"]
    (row,) = replace(res, x=np.array([1.10])).summary()
    assert not row["at_bound"]


def test_a_fit_out_of_budget_says_it_did_not_converge(single):
    params = parameters_from_names(single, ["E_m"])
    data = _synthetic(apply_parameters(single, params, [1.3]), seed=1, n=8)
    res = identify(single, data, ["E_m"], max_evaluations=2)
    assert not res.converged
    assert "did not converge" in res.message


def _session(robot_name="single", n=40, drop=None, cables=8):
    t = np.arange(n) * 0.05
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, 2, 3] = 0.0187
    streams = {
        "tracker": Stream(t, {"T_base_tip": T}),
        "gauges": Stream(t, {"tension": np.full((n, cables), 0.3)}),
        "command": Stream(t, {"direction": np.zeros(n, np.int8)}),
    }
    if drop:
        streams.pop(drop)
    return Recording(
        "twin_session", streams, {"robot": robot_name, "tip_force_N": [0, 0, 0], "case": "x"}
    )


def test_bad_sessions_are_refused_naming_the_session(single):
    with pytest.raises(ValueError, match="missing stream /tracker"):
        fit_data_from_sessions([_session(drop="tracker")], single)
    with pytest.raises(ValueError, match="recorded on robot 'dual'"):
        fit_data_from_sessions([_session("dual")], single)
    with pytest.raises(ValueError, match="more than one robot"):
        fit_data_from_sessions([_session("dual"), _session("single")], single)
    with pytest.raises(ValueError, match="usable tracker frames"):
        fit_data_from_sessions([_session(n=5)], single)
    with pytest.raises(ValueError, match="no sessions"):
        fit_data_from_sessions([], single)


def test_parameter_names_are_checked(single, dual):
    assert [p.name for p in parameters_from_names(dual, ["root_length", "E_m"])] == [
        "root_length:A",
        "root_length:B",
        "E_m",
    ]
    for bad, msg in (
        ("stiffness", "unknown kind"),
        ("root_length:C", "segment 'C'"),
        ("E_m:A", "one value for the robot"),
        ("root_length,root_length", "twice"),
    ):
        with pytest.raises(ValueError, match=msg):
            parameters_from_names(dual, bad.split(","))
    with pytest.raises(ValueError, match="superelastic"):
        parameters_from_names(load_robot("single-linear"), ["E_m"])
    p = parameters_from_names(single, ["beam_depth"])
    with pytest.raises(ValueError, match="must lie in"):
        apply_parameters(single, p, [3.0])


@pytest.mark.parametrize("name", ["single", "dual", "single-linear"])
def test_robot_file_round_trip(name):
    r = load_robot(name)
    r = replace(
        r,
        segments=(
            replace(
                r.segments[0],
                beam_thickness_factors=tuple(1 + 0.01 * np.sin(np.arange(r.segments[0].n_beams))),
                rim_radius=1.6e-3,
            ),
            *r.segments[1:],
        ),
        T_base_sensor=tuple(map(tuple, _pose())),
    )
    back = robot_from_toml_dict(tomllib.loads(toml_from_robot(r, ["a comment", "two"])))
    a, b = np.array(_flat(r)), np.array(_flat(back))
    assert a.shape == b.shape
    assert np.allclose(a, b, rtol=1e-11, atol=1e-15)
    assert back.name == r.name and back.material.model == r.material.model


def _pose():
    from ccrobot.robot.loading import rotation_from_rpy

    T = np.eye(4)
    T[:3, :3] = rotation_from_rpy(0.1, -0.2, 0.3)
    T[:3, 3] = (1e-3, 2e-3, -5e-3)
    return T


def _flat(r):
    out = [
        r.outer_diameter,
        r.tip_cap_length,
        r.material.E,
        r.material.nu,
        r.material.E_m,
        r.material.eps_onset,
        r.cables.mu,
        r.cables.pitch_radius,
        *r.cables.angles,
        *np.ravel(r.T_base_sensor),
    ]
    for s in r.segments:
        out += [
            s.n_beams,
            s.beam_height,
            s.beam_thickness,
            s.beam_depth,
            s.ring_length,
            s.gap,
            s.twist,
            s.root_length,
            *(s.beam_thickness_factors or [0]),
            s.rim_radius or 0,
        ]
    return out


def test_tracker_noise_floor_of_the_mean_tip_error():
    """The floor docs/identify.md quotes: a perfect model scored on the simulated tracker (0.1 mm
    RMS per axis) errs by the mean of a chi(3) distance, 0.1 mm * sqrt(8 / pi) = 0.160 mm."""
    from ccrobot.twin.sensors import measure_tip_pose

    T = np.tile(np.eye(4), (40000, 1, 1))
    meas = measure_tip_pose(T, rng=np.random.default_rng(0))
    mean = np.linalg.norm(meas[:, :3, 3], axis=1).mean()
    assert mean == pytest.approx(0.1e-3 * np.sqrt(8 / np.pi), rel=0.01)
    assert round(mean * 1e3, 2) == 0.16  # mm


def test_a_trial_step_where_frames_fail_does_not_poison_the_warm_start(single):
    """The optimiser may try a point where frames do not solve (here E_m and the onset at
    their lower bounds): that evaluation fails frames, and the next one, back at the prior,
    must solve every frame again, as from cold (the failed frames' states and span tensions
    are not its warm start). Before the fix every later evaluation failed ~60 % of the
    frames of the bench sessions and the fit ended at its start, unconverged."""
    from ccrobot.identify.fit import _Model

    names = ["E_m", "eps_onset"]
    params = parameters_from_names(single, names)
    data = _synthetic(single, seed=6, n=8)
    model = _Model(single, params, data, position_sigma=0.1e-3, angle_sigma=np.radians(1.0))
    good = np.array([1.0, 1.0])
    first = model.solve(good, keep=True)
    assert np.all(first.status == 0)
    bad = model.solve(np.array([p.lower for p in params]), keep=True)
    assert np.count_nonzero(bad.status) > 0  # the trial step's region: frames fail there
    again = model.solve(good, keep=True)
    assert np.all(again.status == 0) and model.last_failed == 0
    assert np.abs(again.tip_pose - first.tip_pose).max() < 1e-9  # m
