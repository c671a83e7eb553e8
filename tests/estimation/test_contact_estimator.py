"""ContactEstimator: recovery on data from its own model (an exact reference), every status
code, bad inputs, the paper's method."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

import ccrobot
from ccrobot.estimation import ContactEstimator, EstimateStatus, NoiseModel
from ccrobot.estimation.geometry import backbone_frames
from ccrobot.estimation.noise import bend_lever, bend_turn
from ccrobot.frames import Frame, Recording, Stream
from ccrobot.statics import Contact, model_arrays
from normal_contact import normal_contact

REST = np.full(8, 0.3)  # N, every cable at the rest state
LOAD = np.array([2.5, 3.5, 1.0, 0.3, 0.02, 0.02, 0.02, 0.3])  # N, a bend (C5-C7 slack)
STAMPS = {"ft": None, "gauges": None, "encoder": None}


def _frame(t, T, w, u, known=False, sat=None, **kw):
    stamps = {k: t for k in STAMPS}
    stamps.update(kw.pop("stamps", {}))
    return Frame(
        float(t),
        stamps,
        tension=np.asarray(T, float),
        capstan_travel=np.asarray(u),
        wrench=np.asarray(w, float),
        wrench_saturated=np.zeros(6, bool) if sat is None else sat,
        known_state=known,
        **kw,
    )


def _travel(dL):
    """Capstan travel that gives the cable length change dL of C1-C4 (C5-C8 slack here)."""
    return -np.asarray(dL)[:4]


@pytest.fixture(scope="module")
def model_data(dual):
    """Frames made by the estimator's own static model: a rest window, then a normal contact
    at a ring point and at a beam point of the bent robot (ideal sensors)."""
    solver = ccrobot.Solver(dual)
    m = model_arrays(dual)
    rest = solver.solve(REST)
    # capstan friction with memory from the rest state, as the estimator solves after its tare
    bent = solver.solve(LOAD, previous=rest)
    cases = []
    for s, theta, f in (
        (m.ring_start[16] + 0.4 * m.ring_length[16], 0.8, 0.30),
        (m.ring_start[7] + m.ring_length[7] + 0.35e-3, 2.5, 0.25),
    ):
        F, hit = normal_contact(solver, m, LOAD, rest, bent, s, theta, f)
        assert hit.converged
        cases.append((s, theta, F, hit))
    return rest, bent, cases


def _tared(dual, rest, **kw):
    kw.setdefault("cable_compliance", 0.0)  # the frames' travel is the model's path change
    est = ContactEstimator(dual, tare_duration=0.004, **kw)
    for k in range(4):  # the window is 4 ms long: untared until the frame at 4 ms
        e = est.update(_frame(k * 1e-3, REST, rest.sensed_wrench, np.zeros(4), known=True))
        assert e.status == EstimateStatus.UNTARED and not e.valid and not est.tared
    e = est.update(_frame(4e-3, REST, rest.sensed_wrench, np.zeros(4), known=True))
    assert est.tared and e.valid
    return est


def test_recovers_force_and_location_of_its_own_model(dual, model_data):
    """Ideal sensors and the estimator's own model: the location within 0.3 mm inside its
    95 % interval, the force within 3 mN, the material angle within 3 deg (a planted sign
    slip in the cables' wrench, the moment or the frames breaks these)."""
    rest, _, cases = model_data
    for s, theta, F, hit in cases:
        est = _tared(dual, rest)
        u = _travel(hit.cable_length_change - rest.cable_length_change)
        for k in range(4):  # re-acquire, then track
            e = est.update(_frame(0.01 + k * 1e-3, LOAD, hit.sensed_wrench, u))
        assert e.status == EstimateStatus.OK and e.valid and e.contact, e
        assert abs(e.s - s) < 0.3e-3, (e.s, s)  # m
        assert e.s_low <= s <= e.s_high
        assert e.observable
        assert np.linalg.norm(e.force - F) < 3e-3, (e.force, F)  # N
        assert np.all(e.force_std > 0) and np.all(e.force_std < 0.05)
        assert abs(math.remainder(e.theta - theta, 2 * math.pi)) < math.radians(3)
        # the tip pose of the estimated contact: the capstan friction memory comes from the
        # track's previous frames (the first one solved at a grid point), not from the rest
        # state as in the data: 0.11 mm apart here
        assert np.linalg.norm(e.T_base_tip[:3, 3] - hit.tip_pose[:3, 3]) < 0.2e-3, (
            e.T_base_tip[:3, 3] - hit.tip_pose[:3, 3]
        )  # m
        assert np.abs(e.T_base_tip[:3, :3] - hit.tip_pose[:3, :3]).max() < 0.01  # 0.6 deg


def test_no_contact_below_the_noise(dual, model_data):
    """The bent robot without a contact: status NO_CONTACT, valid, no location, and the
    tip pose of the contact-free shape."""
    rest, bent, _ = model_data
    est = _tared(dual, rest)
    u = _travel(bent.cable_length_change - rest.cable_length_change)
    e = est.update(_frame(0.01, LOAD, bent.sensed_wrench, u))
    assert e.status == EstimateStatus.NO_CONTACT and e.valid and not e.contact
    assert math.isnan(e.s) and not e.observable
    assert np.allclose(e.T_base_tip, bent.tip_pose, atol=1e-6)
    # a force of 20 sigma of the F/T noise on x is a contact
    w = np.array(bent.sensed_wrench, float)
    w[0] += 20 * NoiseModel().ft_force
    assert est.update(_frame(0.011, LOAD, w, u)).contact


def test_every_status_without_raising(dual, model_data):
    rest, bent, _ = model_data
    est = _tared(dual, rest)
    u = np.zeros(4)
    w = bent.sensed_wrench
    bad_T = LOAD.copy()
    bad_T[2] = np.nan
    cases = {
        EstimateStatus.BAD_INPUT: [
            _frame(0.02, bad_T, w, u),
            _frame(0.02, LOAD, np.full(6, np.nan), u),
            Frame(0.02, {}, tension=LOAD, capstan_travel=u),
        ],
        EstimateStatus.SATURATED: [_frame(0.02, LOAD, w, u, sat=np.eye(6, dtype=bool)[2])],
        EstimateStatus.STALE: [_frame(0.05, LOAD, w, u, stamps={"ft": 0.02})],
    }
    for status, frames in cases.items():
        for f in frames:
            e = est.update(f)
            assert e.status == status and not e.valid and e.reason, (status, e)
            assert np.all(np.isnan(e.force))
    assert "Fz" in est.update(cases[EstimateStatus.SATURATED][0]).reason


def test_implausible_inputs_are_flagged_not_estimated(dual, model_data):
    """A wrench beyond the F/T's range (a 1e6 N reading) or a gauge tension no cable can
    have (-50 N, 1e6 N) is flagged with the axis or cable, its value and the range, and
    costs no solve; an update over the time budget is flagged too."""
    rest, bent, cases = model_data
    est = _tared(dual, rest)
    u = np.zeros(4)
    w = np.array(bent.sensed_wrench, float)
    w[2] = -1e6
    e = est.update(_frame(0.02, LOAD, w, u))
    assert e.status == EstimateStatus.SATURATED and not e.valid
    assert "Fz = -1e+06 beyond the F/T range +-17" in e.reason
    for value in (-50.0, 1e6):
        T = LOAD.copy()
        T[3] = value
        e = est.update(_frame(0.02, T, bent.sensed_wrench, u))
        assert e.status == EstimateStatus.BAD_INPUT and not e.valid
        assert f"tension of C4 = {value:.4g} N: outside [-0.5, 1000] N" in e.reason
    # within range (a tension of -0.3 N is gauge noise): estimated as before
    T = LOAD.copy()
    T[7] = -0.3
    assert est.update(_frame(0.021, T, bent.sensed_wrench, u)).valid
    # a contact estimate that took longer than its budget is not presented as valid
    s, _, F, hit = cases[0]
    slow = _tared(dual, rest)
    slow.time_budget = 1e-6  # s: every update is over it
    du = _travel(hit.cable_length_change - rest.cable_length_change)
    e = slow.update(_frame(0.01, LOAD, hit.sensed_wrench, du))
    assert e.status == EstimateStatus.SOLVE_FAILED and "over the time budget 1e-06 s" in e.reason
    # the budget counts the update's CPU time, not the wall clock: an update that the machine
    # delays (here a sleep of 3x the budget inside it) is not flagged
    delayed = _tared(dual, rest)
    delayed.time_budget = 0.1  # s
    inner = delayed._update
    delayed._update = lambda fr: (time.sleep(0.3), inner(fr))[1]
    assert delayed.update(_frame(0.01, LOAD, hit.sensed_wrench, du)).valid
    with pytest.raises(ValueError, match="wrench_range"):
        ContactEstimator(dual, wrench_range=(1, 1, 1, 0, 1, 1))


def test_run_names_missing_streams(dual):
    est = ContactEstimator(dual)
    rec = Recording(
        "runtime_log", {"gauges": Stream([0.0, 0.001], {"tension": np.full((2, 8), 0.3)})}
    )
    with pytest.raises(ValueError, match="lacks /ft/wrench: "):
        list(est.run(rec))


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"method": "best"}, "method"),
        ({"grid": 2}, "grid"),
        ({"rest_force": [0, 1]}, "rest_force"),
        ({"cable_compliance": -1.0}, "cable_compliance"),
    ],
)
def test_bad_options(dual, kw, match):
    with pytest.raises(ValueError, match=match):
        ContactEstimator(dual, **kw)


def test_noise_model_checks():
    with pytest.raises(ValueError, match="ft_force"):
        NoiseModel(ft_force=-1.0)
    n = NoiseModel()
    T = np.linspace(0, 3, 8)
    C = n.tension_covariance(T, np.zeros(8))
    assert np.allclose(np.diag(C), n.tension_std(T, np.zeros(8)) ** 2 + (n.tension_common * T) ** 2)
    # the error keeps a share of the peak load (hysteresis) back at rest
    assert np.all(
        n.tension_std(np.zeros(8), np.zeros(8), peak=T)
        >= n.tension_floor + n.tension_rel * n.tension_memory * T - 1e-15
    )


def test_paper_method_on_its_own_model(dual, model_data):
    """The paper's two-step method on ideal data from the model: step 1 gives the force
    exactly; its range-normalised cost finds the location within 0.5 mm; no interval."""
    rest, _, cases = model_data
    s, _theta, F, hit = cases[0]
    est = _tared(dual, rest, method="paper")
    u = _travel(hit.cable_length_change - rest.cable_length_change)
    e = est.update(_frame(0.01, LOAD, hit.sensed_wrench, u))
    assert e.status == EstimateStatus.OK and e.contact
    assert np.linalg.norm(e.force - F) < 1e-6  # N: F_c = F_s - sum T d exactly
    assert abs(e.s - s) < 0.5e-3, (e.s, s)
    assert math.isnan(e.s_low) and math.isnan(e.s_high)


def test_without_encoders_the_wrench_alone_locates(dual, model_data):
    """A frame with no encoder sample (a rig without them): the cable-length terms are left
    out, the estimate is still made from the six wrench components."""
    rest, _, cases = model_data
    s, _theta, F, hit = cases[0]
    est = _tared(dual, rest)
    for k in range(3):
        f = _frame(0.01 + k * 1e-3, LOAD, hit.sensed_wrench, np.zeros(4))
        f = Frame(f.time, f.stamps, tension=f.tension, wrench=f.wrench)
        e = est.update(f)
    assert e.status == EstimateStatus.OK and e.valid
    assert abs(e.s - s) < 0.3e-3 and np.linalg.norm(e.force - F) < 3e-3


def test_no_contact_reports_zero_force_and_keeps_the_residual(dual, model_data):
    """Below the contact threshold the estimate's force is zero (no phantom force); its
    covariance is the step-1 force's (how small a contact could hide) and the step-1
    residual, a biased wrench's 2 sigma on x here, goes to ``residual_force``."""
    rest, bent, _ = model_data
    est = _tared(dual, rest)
    u = _travel(bent.cable_length_change - rest.cable_length_change)
    w = np.array(bent.sensed_wrench, float)
    bias = 2 * NoiseModel().ft_force  # N: a biased F/T on x, below the threshold
    w[0] += bias
    e = est.update(_frame(0.01, LOAD, w, u))
    assert e.status == EstimateStatus.NO_CONTACT and e.valid and not e.contact
    assert np.array_equal(e.force, np.zeros(3))
    assert abs(e.residual_force[0] - bias) < 1e-4  # N: the step-1 force, bias and all
    assert np.all(np.isfinite(e.force_std)) and np.all(e.force_std > 0)
    assert np.allclose(np.sqrt(np.diag(e.force_cov)), e.force_std, rtol=1e-12)
    # what hides: a contact of sqrt(contact_chi2) sigma on x alone is called one
    sx = e.force_std[0]
    w2 = np.array(bent.sensed_wrench, float)
    w2[0] += 1.3 * math.sqrt(est.contact_chi2) * sx
    assert est.update(_frame(0.011, LOAD, w2, u)).contact
    row = e.as_row()
    assert np.array_equal(row["force"], np.zeros(3)) and "residual_force" in row


def _tip_weight(dual, rest, direction, magnitude, bias_z=0.0):
    """Frames of the model with a load ``magnitude`` [N] along ``direction`` on the tip
    face at the LOAD tensions, an axial F/T bias ``bias_z`` [N] added (a tension-error sum)."""
    solver = ccrobot.Solver(dual)
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    F = magnitude * d
    hit = solver.solve(
        LOAD, contacts=Contact(F, s=dual.length, theta=0.0, radius=0.0), previous=rest
    )
    assert hit.converged
    w = np.array(hit.sensed_wrench, float)
    w[2] += bias_z
    return F, d, w, _travel(hit.cable_length_change - rest.cable_length_change)


def test_known_load_direction_recovers_the_magnitude(dual, model_data):
    """A weight of known direction on the tip face, with an axial F/T bias of 80 mN (the
    size of the tension-error sum): with the direction given, the force is its magnitude
    along it (within 5 mN; across it < 1e-5 N) and the free-direction estimate is worse;
    the direction's standard deviation sets the covariance across it."""
    rest, _, _ = model_data
    F, d, w, u = _tip_weight(dual, rest, (0.3, -1.0, 0.2), 0.2, bias_z=0.08)
    known = _tared(dual, rest, load_direction=3 * d)  # normalised by the estimator
    free = _tared(dual, rest)
    for k in range(4):
        ek = known.update(_frame(0.01 + k * 1e-3, LOAD, w, u))
        ef = free.update(_frame(0.01 + k * 1e-3, LOAD, w, u))
    assert ek.status == EstimateStatus.OK and ek.contact
    across = ek.force - d * (d @ ek.force)
    assert np.linalg.norm(across) < 1e-5  # N
    err_known = np.linalg.norm(ek.force - F)
    err_free = np.linalg.norm(ef.force - F)
    assert err_known < 5e-3, err_known  # N
    assert err_known < err_free, (err_known, err_free)
    assert abs(ek.s - dual.length) < 1e-3  # m
    # variance along the direction from the data; across it (0.05 rad x |F|)^2
    wide = _tared(dual, rest, load_direction=d, load_direction_std=0.05)
    for k in range(4):
        ew = wide.update(_frame(0.01 + k * 1e-3, LOAD, w, u))
    P = np.eye(3) - np.outer(d, d)
    var_across = np.trace(P @ ew.force_cov @ P) / 2
    assert 0.3 * (0.05 * 0.2) ** 2 < var_across <= (0.05 * 0.2) ** 2 * 1.0001  # N^2
    for bad in ((0, 0, 0), (1, np.nan, 0), (1, 2)):
        with pytest.raises(ValueError, match="load_direction"):
            ContactEstimator(dual, load_direction=bad)


def test_sensor_covariance_moved_to_the_base_is_the_linear_maps(dual):
    """Covariance of a linear map: with the F/T 12 mm off the base origin and turned, the base
    covariance of the sensor's noise is A C A^T, A the sensor-to-base wrench map built column by
    column from the point transform (_to_base, a cross product: a second method beside the
    skew matrix of _cov_to_base); the force-moment blocks carry the lever's sign."""
    from dataclasses import replace

    from ccrobot.robot.loading import rotation_from_rpy

    T = np.eye(4)
    T[:3, :3] = rotation_from_rpy(0.3, -0.2, 0.7)
    T[:3, 3] = [4e-3, -3e-3, -12e-3]  # m
    robot = replace(dual, T_base_sensor=tuple(map(tuple, T)))
    est = ContactEstimator(robot)
    A = np.column_stack([est._to_base(e) for e in np.eye(6)])
    rng = np.random.default_rng(4)
    L = rng.normal(size=(6, 6))
    C = L @ L.T * 1e-4  # a full covariance with force-moment correlation
    np.testing.assert_allclose(est._cov_to_base(C), A @ C @ A.T, rtol=1e-12, atol=1e-18)
    # the moment of a pure sensor force about the base origin is p x F
    F = np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(est._to_base(np.r_[F, 0, 0, 0])[3:],
                               np.cross(T[:3, 3], T[:3, :3] @ F), atol=1e-15)  # fmt: skip


def test_observable_means_the_full_interval_width(dual, model_data):
    """``observable`` is "the 95 % interval is narrower than observable_width" (the width
    s_high - s_low, not the half-width): with the threshold at 0.75 of an estimate's own width
    the same frames are not observable, at 1.25 of it they are."""
    rest, _, cases = model_data
    s, _, _, hit = cases[0]
    u = _travel(hit.cable_length_change - rest.cable_length_change)

    def last(**kw):
        est = _tared(dual, rest, **kw)
        for k in range(4):
            e = est.update(_frame(0.01 + k * 1e-3, LOAD, hit.sensed_wrench, u))
        return e

    e = last()
    width = e.s_high - e.s_low
    assert e.status == EstimateStatus.OK and 0 < width < 6e-3  # m
    assert not last(observable_width=0.75 * width).observable
    assert last(observable_width=1.25 * width).observable


@pytest.mark.parametrize("factor", [1.2, 0.8])
def test_a_drive_compliance_20_percent_off_degrades_gracefully(dual, model_data, factor):
    """Frames whose travel carries the drive stretch of 0.46 mm/N, estimated with a
    compliance 20 % off: the cable lengths are then off by up to 0.3 mm. The estimate stays
    honest: a location flagged observable holds the truth in its interval (or lies within
    0.5 mm of it), the force stays within 10 mN, nothing is flagged invalid."""
    rest, _, cases = model_data
    c = 0.4624e-3  # m/N
    for s, _theta, F, hit in cases:
        dL = hit.cable_length_change - rest.cable_length_change
        u = _travel(dL - c * (LOAD - REST))  # the drive stretches before the robot moves
        est = _tared(dual, rest, cable_compliance=factor * c)
        for k in range(4):
            e = est.update(_frame(0.01 + k * 1e-3, LOAD, hit.sensed_wrench, u))
        assert e.valid and e.contact, e
        if e.observable:
            assert e.s_low <= s <= e.s_high or abs(e.s - s) < 0.5e-3, (e.s, e.s_low, e.s_high, s)
        assert np.linalg.norm(e.force - F) < 10e-3  # N
        exact = _tared(dual, rest, cable_compliance=c)
        for k in range(4):
            e0 = exact.update(_frame(0.01 + k * 1e-3, LOAD, hit.sensed_wrench, u))
        assert abs(e0.s - s) < 0.3e-3 and e0.s_low <= s <= e0.s_high  # m: the right one


@pytest.mark.parametrize("reduced_chi2", [0.5, 4.0])
def test_the_tracking_interval_is_widened_by_the_reduced_chi2(dual, reduced_chi2):
    """A quadratic profile chi2(s) = chi2_min + a (s - s*)^2 has the 95 % interval
    s* +- sqrt(3.84 / a); a fit whose reduced chi^2 chi2_min / dof exceeds 1 scales the noise
    by its square root (Birge ratio), so the interval is s* +- sqrt(3.84 r / a), r =
    max(1, chi2_min / dof): written out here, against the tracker's own window search."""
    from types import SimpleNamespace

    est = ContactEstimator(dual)
    L = est.model.length
    s_star, a, dof = 0.4 * L, 4e7, 5  # m, 1/m^2, degrees of freedom
    chi2_min = reduced_chi2 * dof

    def score(s):
        cost = chi2_min + a * (s - s_star) ** 2
        return None, SimpleNamespace(converged=np.ones(s.size, bool), cost=cost, chi2=cost)

    # the previous location at s* (the window's middle candidate, whose chi2 the tracker
    # takes for the ratio) and its sigma, m
    est._track = (s_star, 0.5e-3)
    x, lo, hi, *_ = est._follow(score, dof, L)
    half = math.sqrt(3.841 * max(1.0, reduced_chi2) / a)
    assert x == pytest.approx(s_star, abs=1e-12)  # m
    assert hi - x == pytest.approx(half, rel=1e-9) and x - lo == pytest.approx(half, rel=1e-9)


def test_slack_cables_negative_readings_are_not_clipped_in_the_cables_wrench(dual, model_data):
    """A bracket's error moves its two readings apart: the pulled cable reads high, its
    slack partner below zero by as much. The cables' axial sum is then right, and so is
    the step-1 force (within 1 mN, no contact called); clipping the negative reading at
    zero would leave the pulled cable's error alone in the sum (+40 mN on F_z here)."""
    rest, bent, _ = model_data
    est = _tared(dual, rest)
    u = _travel(bent.cable_length_change - rest.cable_length_change)
    T = LOAD.copy()
    T[0] += 0.06  # N: C1 reads high, its bracket partner C5 (0.02 N) reads -0.04 N
    T[4] -= 0.06
    e = est.update(_frame(0.01, T, bent.sensed_wrench, u))
    assert e.status == EstimateStatus.NO_CONTACT, e
    assert np.abs(e.residual_force).max() < 1e-3, e.residual_force  # N


def test_contact_is_held_down_to_the_release_threshold(dual, model_data):
    """Hysteresis in time: a force between the release (7.81) and the contact (16.3)
    thresholds on x is no contact when it starts, a contact while one is held, and a force
    below the release threshold ends it."""
    rest, bent, _ = model_data
    u = _travel(bent.cable_length_change - rest.cable_length_change)

    est = _tared(dual, rest)
    sx = est.update(_frame(0.01, LOAD, bent.sensed_wrench, u)).force_std[0]  # N, on x

    def frame(t, k_sigma):
        w = np.array(bent.sensed_wrench, float)
        w[0] += k_sigma * sx
        return _frame(t, LOAD, w, u)

    assert est.release_chi2 == pytest.approx(7.81) and est.contact_chi2 == pytest.approx(16.3)
    mid = math.sqrt(0.5 * (7.81 + 16.3))  # sigma: chi^2 12 on x alone
    assert not est.update(frame(0.011, mid)).contact  # not started by it
    assert est.update(frame(0.012, 10.0)).contact  # a contact of 10 sigma
    assert est.update(frame(0.013, mid)).contact  # held
    assert not est.update(frame(0.014, 1.0)).contact  # released
    assert not est.update(frame(0.015, mid)).contact  # and not restarted by the middle
    none = _tared(dual, rest, release_chi2=16.3)  # no hysteresis
    assert none.update(frame(0.012, 10.0)).contact
    assert not none.update(frame(0.013, mid)).contact
    with pytest.raises(ValueError, match="release_chi2"):
        ContactEstimator(dual, release_chi2=20.0)  # above contact_chi2


def test_force_covariance_carries_the_location_spread():
    """The force covariance of the chosen candidate plus the likelihood-weighted spread of
    the other candidates' forces about it (written out here for three candidates); an
    unconverged candidate is left out, and one converged candidate gives its own."""
    from ccrobot.estimation.candidates import force_over_candidates
    from ccrobot.estimation.locate import Scores

    cost = np.array([2.0, 0.0, 4.0])
    F = np.array([[0.10, 0.0, 0.02], [0.10, 0.0, 0.0], [0.11, 0.0, -0.03]])  # N
    C = np.stack([np.eye(3) * v for v in (1e-6, 2e-6, 3e-6)])  # N^2
    sc = Scores(cost, cost, F, C, np.zeros((3, 3)), np.zeros((3, 3, 3)), np.ones(3, bool))
    Fi, Ci = force_over_candidates(sc, 1, 2.0)
    w = np.exp(-0.5 * cost / 2.0)
    w /= w.sum()
    d = F - F[1]
    expect = C[1] + sum(w[j] * np.outer(d[j], d[j]) for j in range(3))
    np.testing.assert_array_equal(Fi, F[1])
    np.testing.assert_allclose(Ci, expect, rtol=1e-12, atol=1e-20)
    assert Ci[2, 2] > C[1, 2, 2] + 1e-4  # N^2: the axial spread over the candidates
    ok = np.array([False, True, True])
    sc2 = Scores(cost, cost, F, C, np.zeros((3, 3)), np.zeros((3, 3, 3)), ok)
    _, C2 = force_over_candidates(sc2, 1, 2.0)
    w2 = np.exp(-0.5 * cost[1:] / 2.0)
    w2 /= w2.sum()
    np.testing.assert_allclose(C2, C[1] + w2[1] * np.outer(d[2], d[2]), rtol=1e-12, atol=1e-20)
    one = Scores(cost, cost, F, C, np.zeros((3, 3)), np.zeros((3, 3, 3)), np.eye(3, dtype=bool)[1])
    np.testing.assert_array_equal(force_over_candidates(one, 1, 1.0)[1], C[1])


def test_pair_correlation_of_a_brackets_cables():
    """A bracket's two cables err apart: with correlation -1 and equal errors their sum's
    variance vanishes and their difference's doubles (covariance checked entry by entry);
    an impossible pairing is refused."""
    nz = NoiseModel(tension_pair_correlation=-1.0, tension_common=0.0, tension_rel=0.0)
    C = nz.tension_covariance(np.full(8, 1.0), np.full(8, 0.3))
    sd = nz.tension_floor
    for a, b in nz.tension_pairs:
        assert C[a, b] == pytest.approx(-(sd**2), rel=1e-12)  # N^2
        v = np.zeros(8)
        v[[a, b]] = 1.0
        assert v @ C @ v == pytest.approx(0.0, abs=1e-15)  # the sum
        v[b] = -1.0
        assert v @ C @ v == pytest.approx(4 * sd**2, rel=1e-12)  # the difference
    off = np.ones((8, 8), bool)
    for a, b in nz.tension_pairs:
        off[a, b] = off[b, a] = off[a, a] = off[b, b] = False
    assert np.all(C[off] == 0.0)
    with pytest.raises(ValueError, match="tension_pairs"):
        NoiseModel(tension_pairs=((0, 4), (4, 5)))
    with pytest.raises(ValueError, match="tension_pair_correlation"):
        NoiseModel(tension_pair_correlation=-1.5)


def test_an_ft_sensor_off_the_base_origin_gives_the_same_contact(dual):
    """The F/T 12 mm below the base origin and turned: data made by the model of that robot
    (its sensed wrench in the sensor frame) give the same location (0.3 mm, inside the
    interval) and force (3 mN) as with the sensor at the origin: the sensor-to-base map,
    not the data, carries the offset."""
    from dataclasses import replace

    from ccrobot.robot.loading import rotation_from_rpy

    T = np.eye(4)
    T[:3, :3] = rotation_from_rpy(0.2, -0.1, 0.6)
    T[:3, 3] = [3e-3, -2e-3, -12e-3]  # m
    robot = replace(dual, T_base_sensor=tuple(map(tuple, T)))
    solver = ccrobot.Solver(robot)
    m = model_arrays(robot)
    rest = solver.solve(REST)
    bent = solver.solve(LOAD, previous=rest)
    s = m.ring_start[16] + 0.4 * m.ring_length[16]
    _, R = backbone_frames(m, bent, np.array([s]))
    # toward the backbone from the surface point at material angle 0.8 (a force 0.5 rad
    # around the section from it would twist the tube by the radius x its circumferential
    # part, a friction of 0.55 |F|: beyond the friction cone the estimator assumes)
    a = 0.8 - m.ring_frame_twist[16]
    F = 0.3 * -(R[0] @ np.array([math.cos(a), math.sin(a), 0.0]))
    for _ in range(3):  # the normal at the loaded shape (a dead load along it)
        hit = solver.solve(LOAD, contacts=Contact(F, s=s, theta=0.8), previous=rest)
        _, R = backbone_frames(m, hit, np.array([s]))
        z = R[0][:, 2]
        F = 0.3 * (F - z * (z @ F)) / np.linalg.norm(F - z * (z @ F))
    hit = solver.solve(LOAD, contacts=Contact(F, s=s, theta=0.8), previous=rest)
    assert hit.converged
    est = _tared(robot, rest)
    u = _travel(hit.cable_length_change - rest.cable_length_change)
    for k in range(4):
        e = est.update(_frame(0.01 + k * 1e-3, LOAD, hit.sensed_wrench, u))
    assert e.status == EstimateStatus.OK and e.contact, e
    assert abs(e.s - s) < 0.3e-3 and e.s_low <= s <= e.s_high  # m
    assert np.linalg.norm(e.force - F) < 3e-3, (e.force, F)  # N


def test_a_wide_interval_is_not_observable(dual, model_data):
    """A contact whose location the data cannot pin: a weak force near the base (20 mN at
    2 mm, the moment arm tiny) with the cable lengths unknown (no encoders). The estimate is
    a contact with an interval wider than 6 mm, flagged not observable."""
    rest, _, _ = model_data
    solver = ccrobot.Solver(dual)
    m = model_arrays(dual)
    s = 2e-3  # m
    bent = solver.solve(LOAD, previous=rest)
    _, R = backbone_frames(m, bent, np.array([s]))
    F = 0.02 * -(R[0] @ np.array([1.0, 0.0, 0.0]))  # N, across the section
    hit = solver.solve(LOAD, contacts=Contact(F, s=s, theta=0.0), previous=rest)
    est = _tared(dual, rest)
    for k in range(4):
        f = _frame(0.01 + k * 1e-3, LOAD, hit.sensed_wrench, np.zeros(4))
        f = Frame(f.time, f.stamps, tension=f.tension, wrench=f.wrench,
                  wrench_saturated=f.wrench_saturated, known_state=False)  # fmt: skip
        e = est.update(f)
    assert e.valid and e.contact, e
    assert e.s_high - e.s_low > 6e-3, (e.s_low, e.s_high)  # m
    assert not e.observable


def test_lateral_bias_is_retared_on_frames_without_contact(dual, model_data):
    """An F/T whose lateral bias has drifted by 8 mN on x since the tare (ten seconds at
    0.8 mN/s): the no-contact frames measure it (the step-1 force on x is the bias; the
    frame that ends the tare, without the drift, counts too), and it is taken off: a
    contact's force on x is then right to 1.5 mN against the 8 mN drift; the re-tared
    axis's variance is the mean's, not the drift's since the tare."""
    from ccrobot.estimation.retare import LateralRetare

    rest, bent, cases = model_data
    s, _, F, hit = cases[0]
    u0 = _travel(bent.cable_length_change - rest.cable_length_change)
    u = _travel(hit.cable_length_change - rest.cable_length_change)
    drift = np.zeros(6)
    drift[0] = 8e-3  # N on the sensor's (= the base's) x
    est = _tared(dual, rest)
    sd_before = est.update(_frame(10.0, LOAD, bent.sensed_wrench + drift, u0)).force_std[0]
    for k in range(15):
        e = est.update(_frame(10.0 + 0.01 * (k + 1), LOAD, bent.sensed_wrench + drift, u0))
        assert not e.contact
    assert est.retare.n == 17  # the tare's last frame and 16 drifted ones
    assert est.retare.bias[0] == pytest.approx(8e-3 * 16 / 17, abs=1e-6)  # N
    nz = NoiseModel()
    assert sd_before == pytest.approx(math.hypot(nz.ft_force, nz.ft_drift_force * 10.0 - 0.0),
                                      rel=1e-3)  # fmt: skip
    # the last frame's covariance: the mean of the 16 frames before it (the tare's last
    # at 4 ms, then 10.00 ... 10.14 s) and the drift since their mean time
    t16 = np.r_[4e-3, 10.0 + 0.01 * np.arange(15)]
    want = math.sqrt(nz.ft_force**2 * (1 + 1 / 16)
                     + (nz.ft_drift_force * (e.time - t16.mean())) ** 2)  # fmt: skip
    assert e.force_std[0] == pytest.approx(want, rel=1e-3)  # N
    for k in range(4):
        e = est.update(_frame(10.2 + 1e-3 * k, LOAD, hit.sensed_wrench + drift, u))
    assert e.contact and abs(e.force[0] - F[0]) < 1.5e-3, (e.force, F)  # N
    r = LateralRetare(window=4, min_frames=2)
    assert r.lateral_variance(5.0, 3e-3, 2e-4, 0.0) == (pytest.approx(1e-6), pytest.approx(1e-6))
    r.add(4.0, [1e-3, 0.0])
    assert r.time is None and not np.any(r.bias)  # one frame is not a mean yet
    r.add(4.2, [3e-3, 0.0])
    assert r.bias[0] == pytest.approx(2e-3) and r.time == pytest.approx(4.1)
    now, tare = r.lateral_variance(5.1, 3e-3, 2e-4, 0.0)
    assert now == pytest.approx(9e-6 / 2 + (2e-4 * 1.0) ** 2) and tare == pytest.approx(1.0404e-6)


def _bracket_error(W, moment):
    """Tension errors (8,) [N] that move the cables' moment by ``moment`` (2,) [N m] and
    leave their sum alone: each bracket's pulled cable high, its partner as much low (the
    bench's hysteresis pattern)."""
    D = np.zeros((8, 4))
    for k in range(4):
        D[k, k], D[k + 4, k] = 1.0, -1.0
    a = np.linalg.lstsq(W[3:5] @ D, np.asarray(moment, float), rcond=None)[0]
    return D @ a


def test_moments_are_retared_on_frames_without_contact(dual, model_data):
    """A slow tension error that moves the cables' moment by 0.3 mN m (each bracket's two
    readings apart, their sum unchanged), the same on the frames before a contact and during
    it, no encoders: the no-contact frames measure it and it is taken off the moments, so
    the contact is located as on ideal sensors (within 0.3 mm); with the moments left to
    the tare the same frames put it more than 0.6 mm off (1.2 mm)."""
    from ccrobot.estimation.retare import MomentRetare

    rest, bent, cases = model_data
    s, _, F, hit = cases[1]

    def frame(t, T, w):  # no encoders: the wrench alone locates (its moment)
        f = _frame(t, T, w, np.zeros(4))
        return Frame(f.time, f.stamps, tension=f.tension, wrench=f.wrench)

    errs = {}
    for retare in (True, False):
        est = _tared(dual, rest)
        # 0.3 mN m along z x F: the moment a shift of the contact along the robot makes
        lever = np.cross([0.0, 0.0, 1.0], F)[:2]
        bias = 3e-4 * lever / np.linalg.norm(lever)
        e_T = _bracket_error(est.W, bias)
        assert abs(e_T.sum()) < 1e-12 and np.allclose(est.W[3:5] @ e_T, bias)
        if not retare:
            est.moment_retare = MomentRetare(min_frames=10**6)  # never a mean: the tare's
        for k in range(16):
            e = est.update(frame(0.01 + 0.01 * k, LOAD + e_T, bent.sensed_wrench))
            assert e.valid and not e.contact
        assert (est.moment_retare.time is not None) == retare
        if retare:
            assert est.moment_retare.n == 17  # the tare's last frame and the 16 bent ones
            # the 16 bent frames' moment is W_M e less nothing: their mean over 17 frames
            want = -(est.W[3:] @ e_T) * 16 / 17
            assert np.allclose(est.moment_retare.bias, want, atol=1e-9), est.moment_retare.bias
        for k in range(4):
            e = est.update(frame(0.2 + 1e-3 * k, LOAD + e_T, hit.sensed_wrench))
        assert e.valid and e.contact
        errs[retare] = (e.s - s, e.s_low <= s <= e.s_high)
    # (the mean over 17 frames leaves 1/17 of the bias: 0.02 mN m)
    assert abs(errs[True][0]) < 0.3e-3 and errs[True][1], errs  # m
    assert abs(errs[False][0]) > 0.6e-3, errs  # m


def test_moment_retare_covariance_is_the_change_since_its_frames():
    """The re-tared moments' covariance: at the frames' own tensions and time it is the
    error model's floor about them (and the F/T's white noise, the frame's and the mean's
    over n) instead of the errors
    since the tare; the force block is untouched, the result symmetric positive definite,
    the bias taken off the moments only; before ``min_frames`` frames nothing changes."""
    from ccrobot.estimation.retare import MomentRetare

    nz = NoiseModel(tension_pair_correlation=-0.8, tension_drift=1e-3)
    ang = np.arange(8) * np.pi / 4
    W = np.zeros((6, 8))
    W[2] = 1.0
    W[3], W[4] = 1.3e-3 * np.sin(ang), -1.3e-3 * np.cos(ang)
    rest, T = np.full(8, 0.3), np.array([2.0, 2.5, 1.0, 0.3, 0.0, 0.0, 0.05, 0.3])
    C_t = nz.tension_covariance(T, rest, None, 4.0)  # 4 s after the tare
    cov = nz.wrench_covariance(4.0) + W @ C_t @ W.T
    wc = np.array([1e-3, 2e-3, 3e-3, 4e-4, -3e-4, 1e-5])
    r = MomentRetare(window=4, min_frames=2)
    r.add(4.0, [1e-4, 0.0, 0.0], T)
    w0, c0 = r.retared(wc, cov, 4.0, T, C_t, nz, W, 0.0)
    assert w0 is wc and c0 is cov  # one frame is not a mean yet
    r.add(4.0, [3e-4, -2e-4, 0.0], T)
    assert np.allclose(r.bias, [2e-4, -1e-4, 0.0]) and r.time == 4.0 and r.n == 2
    w1, c1 = r.retared(wc, cov, 4.0, T, C_t, nz, W, 0.0)
    assert np.allclose(w1[:3], wc[:3]) and np.allclose(w1[3:], wc[3:] - r.bias)
    assert np.array_equal(c1[:3, :3], cov[:3, :3])
    assert np.allclose(c1, c1.T) and np.all(np.linalg.eigvalsh(c1) > 0)
    floor = nz.tension_floor**2 * np.eye(8)
    for a, b in nz.tension_pairs:
        floor[a, b] = floor[b, a] = -0.8 * nz.tension_floor**2
    want = W[3:] @ floor @ W[3:].T + nz.ft_torque**2 * (1 + 1 / 2) * np.eye(3)  # frame + mean
    assert np.allclose(c1[3:, 3:], want, rtol=1e-9, atol=1e-18)
    assert np.trace(c1[3:, 3:]) < 0.5 * np.trace(cov[3:, 3:])  # the load since the tare gone
    assert np.allclose(c1[:3, 3:], W[:3] @ floor @ W[3:].T, atol=1e-15)


def test_a_light_distal_contact_is_called_by_its_moments(dual, model_data):
    """A contact of 8 mN at 30 mm, its force below the force test's threshold (chi^2 about
    6 against 16.3) but its moment (0.24 mN m) far above the re-tared moments' noise: the
    moments' matched test calls it, the force's test alone does not; the no-contact frames
    before it stay no contact with both."""
    rest, bent, _ = model_data
    m = model_arrays(dual)
    s, theta = 30e-3, 1.0
    _, R = backbone_frames(m, bent, np.array([s]))
    a = theta - m.ring_frame_twist[np.searchsorted(m.ring_start, s, side="right") - 1]
    F = -8e-3 * (R[0] @ np.array([math.cos(a), math.sin(a), 0.0]))
    hit = ccrobot.Solver(dual).solve(LOAD, contacts=Contact(F, s=s, theta=theta), previous=rest)
    assert hit.converged
    u0 = _travel(bent.cable_length_change - rest.cable_length_change)
    u = _travel(hit.cable_length_change - rest.cable_length_change)
    called = {}
    for level in (22.9, 1e12):
        est = _tared(dual, rest, moment_chi2=level)
        for k in range(16):
            e = est.update(_frame(0.01 + 0.01 * k, LOAD, bent.sensed_wrench, u0))
            assert e.valid and not e.contact
        e = est.update(_frame(0.2, LOAD, hit.sensed_wrench, u))
        F0 = e.residual_force
        assert float(F0 @ est._force_precision @ F0) < 16.3  # below the force test
        called[level] = e.contact
    assert called == {22.9: True, 1e12: False}, called


def test_moment_test_chi2_against_its_own_model_and_the_null():
    """The matched test: a wrench made by a contact at one grid point is fully explained
    there (Delta chi^2 = w' P w, the largest over the grid); zero gives zero; on pure noise
    the largest over 24 points exceeds 22.9 in about 0.1 % of draws or fewer (Monte Carlo,
    20 000 draws: under 0.25 %)."""
    from ccrobot.estimation.calling import moment_test_chi2

    rng = np.random.default_rng(3)
    z = np.linspace(0.0, 40e-3, 24)
    pts = np.column_stack([2e-3 * np.sin(z / 20e-3), np.zeros(24), z])  # a bent backbone
    cov = np.diag([3e-3**2] * 3 + [3e-5**2] * 3)
    F = np.array([0.02, -0.01, 0.005])
    w = np.r_[F, np.cross(pts[17], F)]
    P = np.linalg.inv(cov)
    assert moment_test_chi2(pts, w, cov) == pytest.approx(float(w @ P @ w), rel=1e-9)
    assert moment_test_chi2(pts[[3, 17]], w, cov) == pytest.approx(float(w @ P @ w), rel=1e-9)
    assert moment_test_chi2(pts, np.zeros(6), cov) == 0.0
    L = np.linalg.cholesky(cov)
    hits = sum(moment_test_chi2(pts, L @ rng.standard_normal(6), cov) > 22.9 for _ in range(20000))
    assert hits < 50, hits  # 0.25 %


def test_moments_test_takes_its_noise_level_from_the_no_contact_frames():
    """The moments' contact test's noise (MomentRetare.measured): the re-tared moments of the
    no-contact frames against their model (16 frames at a chi^2 of 1.5 of 3 whose cables'
    part the frames cannot tell from the F/T's: one scale of 0.5) scale the moments' block
    of the covariance, the force-moment block by the same factor (the cables'), the force
    block untouched, the result positive definite; before 16 frames, or at a scale of 1,
    the covariance is the model's; a noisier stretch clips at 4 (ccrobot.estimation.
    moment_noise for the F/T's and the cables' parts apart)."""
    from ccrobot.estimation.retare import MomentRetare

    rng = np.random.default_rng(5)
    G = rng.standard_normal((6, 6)) * np.r_[1e-3, 1e-3, 1e-2, 1e-4, 1e-4, 1e-5]
    cov = G @ G.T + np.diag([1e-5] * 3 + [1e-9] * 3)
    C = cov[3:, 3:]
    m = np.linalg.cholesky(C) @ np.array([math.sqrt(1.5), 0.0, 0.0])  # chi^2 1.5
    r = MomentRetare(scale_min=16)
    for k in range(15):
        r.level.observe(m, C, 0.5 * C)
        r.add(0.01 * k, np.zeros(3), np.full(8, 0.3))
    assert r.scale == 1.0 and r.measured(cov) is cov
    r.level.observe(m, C, 0.5 * C)
    r.add(0.15, np.zeros(3), np.full(8, 0.3))
    assert r.scale == pytest.approx(0.5) and r.level.scales == pytest.approx((0.5, 0.5))
    c = r.measured(cov)
    assert np.array_equal(c[:3, :3], cov[:3, :3])
    assert np.allclose(c[3:, 3:], 0.5 * cov[3:, 3:], rtol=1e-12)
    assert np.allclose(c[:3, 3:], 0.5 * cov[:3, 3:], rtol=1e-12)
    assert np.all(np.linalg.eigvalsh(c) > 0)
    for k in range(64):  # a noisier stretch: clipped at 4
        r.level.observe(m * math.sqrt(20.0), C, 0.5 * C)
        r.add(1.0 + 0.01 * k, np.zeros(3), np.full(8, 0.3))
    assert r.scale == 4.0 and r.level.scales == (4.0, 4.0)


def test_the_moments_test_is_more_sensitive_where_the_no_contact_frames_are_quieter(
    dual, model_data
):
    """On ideal sensors the re-tared moments of the no-contact frames are zero, so the
    moments' test's noise scale falls to its floor (0.25) after 16 of them: a light contact
    at 30 mm that the model's noise would not call is then called, and no contact the model's
    noise calls is lost (over forces of 2-8 mN)."""
    from ccrobot.estimation.retare import MomentRetare

    rest, bent, _ = model_data
    m = model_arrays(dual)
    s, theta = 30e-3, 1.0
    _, R = backbone_frames(m, bent, np.array([s]))
    a = theta - m.ring_frame_twist[np.searchsorted(m.ring_start, s, side="right") - 1]
    normal = -(R[0] @ np.array([math.cos(a), math.sin(a), 0.0]))
    solver = ccrobot.Solver(dual)
    u0 = _travel(bent.cable_length_change - rest.cable_length_change)
    called = {True: [], False: []}
    for f in (2e-3, 3e-3, 4e-3, 6e-3, 8e-3):
        hit = solver.solve(LOAD, contacts=Contact(f * normal, s=s, theta=theta), previous=rest)
        u = _travel(hit.cable_length_change - rest.cable_length_change)
        for adaptive in (True, False):
            est = _tared(dual, rest)
            if not adaptive:
                est.moment_retare = MomentRetare(scale_min=10**6)  # the model's noise
            for k in range(30):
                e = est.update(_frame(0.01 + 0.01 * k, LOAD, bent.sensed_wrench, u0))
                assert e.valid and not e.contact
            assert est.moment_retare.scale == (0.25 if adaptive else 1.0)
            called[adaptive].append(est.update(_frame(0.4, LOAD, hit.sensed_wrench, u)).contact)
    assert all(a or not b for a, b in zip(called[True], called[False], strict=True)), called
    assert any(a and not b for a, b in zip(called[True], called[False], strict=True)), called


def test_the_moments_test_takes_the_common_scale_of_the_no_contact_frames(
    dual, model_data, monkeypatch
):
    """The moments' contact test's null is the no-contact frames' one common scale
    (MomentNoiseLevel.measured_common), not the two parts' (which on ideal sensors both clip
    at 1/16 while the common scale clips at 0.25): every frame's test asks for the common
    scale's covariance, and the location alone for the two parts' (``contact=True``)."""
    from ccrobot.estimation.moment_noise import MomentNoiseLevel

    rest, bent, _ = model_data
    u0 = _travel(bent.cable_length_change - rest.cable_length_change)
    asked = {"common": 0, "two": 0}
    common, two = MomentNoiseLevel.measured_common, MomentNoiseLevel.measured

    def spy_common(self, cov):
        asked["common"] += 1
        return common(self, cov)

    def spy_two(self, cov, contact=False):
        asked["two"] += 0 if contact else 1
        return two(self, cov, contact)

    monkeypatch.setattr(MomentNoiseLevel, "measured_common", spy_common)
    monkeypatch.setattr(MomentNoiseLevel, "measured", spy_two)
    est = _tared(dual, rest)
    for k in range(30):
        e = est.update(_frame(0.01 + 0.01 * k, LOAD, bent.sensed_wrench, u0))
        assert e.valid and not e.contact
    level = est.moment_retare.level
    assert level.common == 0.25 and level.scales == (1 / 16, 1 / 16)
    assert asked["common"] >= 20 and asked["two"] == 0, asked


def test_the_end_faces_reach_takes_the_last_located_shapes_bend(dual, model_data, monkeypatch):
    """A tracked tip load asks the end face's reach (:func:`~ccrobot.estimation.tipface.
    face_reach`, through :func:`~ccrobot.estimation.priors.tip_position_std`) with the notch
    angles of the shape it located last (the bend lever at the tip), which widens the
    reach beyond the straight robot's."""
    import ccrobot.estimation.tracking as tr
    from ccrobot.estimation.tipface import face_reach

    rest, _, _ = model_data
    F, d, w, u = _tip_weight(dual, rest, (0.3, -1.0, 0.2), 0.2, bias_z=0.03)
    real, seen, held = tr.tip_position_std, [], {}

    def spy(noise, theta, length, weights, radius):
        sigma = real(noise, theta, length, weights, radius)
        est = held["est"]
        reach = face_reach(dual, noise, theta, est._beam_mid)
        assert radius + 3.0 * sigma == reach  # (the tracking's reach is face_reach's)
        seen.append((np.array(theta), est._prev[0][:, 2].copy(), reach))
        return sigma

    monkeypatch.setattr(tr, "tip_position_std", spy)
    est = held["est"] = _tared(dual, rest)
    for k in range(4):
        e = est.update(_frame(0.01 + k * 1e-3, LOAD, w, u))
    assert e.status == EstimateStatus.OK and e.contact and seen
    for theta, prev, reach in seen:
        np.testing.assert_array_equal(theta, prev)
        assert reach > face_reach(dual, est.noise) + 0.1e-3, reach  # m: the bend's lever


def test_a_known_direction_keeps_the_winner_beside_the_end_face(dual, model_data, monkeypatch):
    """The side-or-end-face mixture (``ccrobot.estimation.tipface``) is the free
    direction's: a known direction holds the force alike at side and end face, and its
    estimate is the winner's with the candidates' spread, as without the mixture; a free
    direction at the tip weighs the two hypotheses."""
    import ccrobot.estimation.tracking as tr

    rest, _, _ = model_data
    F, d, w, u = _tip_weight(dual, rest, (0.3, -1.0, 0.2), 0.2, bias_z=0.03)
    calls = []
    real = tr.side_or_face

    def counted(*a, **k):
        out = real(*a, **k)
        calls.append(out is not None)  # (None: no end face beside side candidates)
        return out

    monkeypatch.setattr(tr, "side_or_face", counted)
    for direction, want in ((d, False), (None, True)):
        calls.clear()
        est = _tared(dual, rest, load_direction=direction)
        for k in range(4):
            e = est.update(_frame(0.01 + k * 1e-3, LOAD, w, u))
        assert e.status == EstimateStatus.OK and e.contact
        assert any(calls) is want, (direction, calls)


def test_a_load_known_to_hang_from_the_tip(dual, model_data):
    """``load_site="tip"``: a load on the tip's end face whose component along the tip's
    tangent (0.45 |F|) lies far outside the side's friction cone (0.17), direction free:
    the end face's candidate alone, s = L with the interval [L, L], the force inside its
    own 95 % ellipsoid and within 5 % of |F| (the GLS on these frames: 6 mN, the shape
    solved from the estimator's own warm start; a side's cone in place of the end face's
    prior holds the tangential force to 0.17 |F|: 95 mN off); with the direction known as
    well, the known direction's estimate. Bad values named."""
    rest, _, _ = model_data
    bent = ccrobot.Solver(dual).solve(LOAD, previous=rest)
    t_tip = np.asarray(bent.tip_pose)[:3, 2]
    side = np.cross(t_tip, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    F, d, w, u = _tip_weight(dual, rest, 0.45 * t_tip + math.sqrt(1 - 0.45**2) * side, 0.2)
    assert d @ t_tip == pytest.approx(0.45, abs=1e-12)
    tip = _tared(dual, rest, load_site="tip")
    both = _tared(dual, rest, load_site="tip", load_direction=d)
    known = _tared(dual, rest, load_direction=d)
    for k in range(4):
        frame = _frame(0.01 + k * 1e-3, LOAD, w, u)
        et, eb, ek = (e.update(frame) for e in (tip, both, known))
    assert et.status == EstimateStatus.OK and et.contact and et.valid and et.observable
    assert et.s == et.s_low == et.s_high == dual.length
    err = et.force - F
    assert np.linalg.norm(err) < 0.05 * 0.2, err  # N
    assert err @ np.linalg.solve(et.force_cov, err) < 7.815  # chi^2, 3 dof, 95 %
    assert eb.s == dual.length and np.linalg.norm(eb.force - ek.force) < 0.5e-3  # N
    for bad in ("side", "TIP", 1.0, True, ["tip"]):
        with pytest.raises(ValueError, match="load_site"):
            ContactEstimator(dual, load_site=bad)
    with pytest.raises(ValueError, match="load_site"):
        ContactEstimator(dual, method="paper", load_site="tip")


def test_the_end_faces_position_prior_has_no_friction_lever(dual, model_data, monkeypatch):
    """The friction's lever (``NoiseModel.position_std``'s ``radius`` term) is a side
    contact's, whose tangential force acts on the tube's surface R off the backbone; the
    end face's load acts at its centre, on the backbone: the end face's candidates are
    scored with the position prior without it, the side's with it (a bent robot, where
    the lever is not zero)."""
    from ccrobot.estimation.candidates import CandidateCache

    rest, _, _ = model_data
    F, d, w, u = _tip_weight(dual, rest, (0.3, -1.0, 0.2), 0.2, bias_z=0.03)
    real, seen = CandidateCache.score, []

    def spy(self, s, result, model, wc, cov, fhat, f2, pos_std, *rest_args):
        touch = est._touch_theta  # the surface's turn is counted from the touch-down shape
        seen.append((np.array(s), np.asarray(result.state)[..., 2].copy(), np.array(pos_std),
                     None if touch is None else np.array(touch)))  # fmt: skip
        return real(self, s, result, model, wc, cov, fhat, f2, pos_std, *rest_args)

    est = _tared(dual, rest)  # (its constructor warms the kernels with dummy priors)
    monkeypatch.setattr(CandidateCache, "score", spy)
    for k in range(4):
        e = est.update(_frame(0.01 + k * 1e-3, LOAD, w, u))
    assert e.status == EstimateStatus.OK and e.contact
    nz, mid, R = est.noise, est._beam_mid, dual.outer_diameter / 2
    faces = sides = 0
    for s, theta, pos, touch in seen:
        th = theta.reshape(s.size, -1)
        lever = bend_lever(s, th, mid)
        turn = bend_turn(s, th if touch is None else th - touch, mid)
        with_lever = nz.position_std(s, lever, turn, R)
        without = nz.position_std(s, lever, 0.0, R)
        face = s >= est._tip_face
        np.testing.assert_allclose(pos, np.where(face, without, with_lever), rtol=1e-12)
        assert np.all(with_lever[face] > without[face] + 1e-6)  # m: the lever is there
        faces, sides = faces + int(face.sum()), sides + int((~face).sum())
    assert faces and sides, (faces, sides)
