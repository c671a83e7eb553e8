"""The estimator a bench session gets: the rig's drive compliance from the robot file, the
known load direction, the tension noise from the calibration's held-out errors; nothing from
the session's truth."""

from __future__ import annotations

import numpy as np
import pytest

import ccrobot
from ccrobot.bench.perception import (
    estimator_for_session,
    load_direction_for_session,
    noise_for_session,
)
from ccrobot.frames import Recording, Stream
from ccrobot.robot.loading import robot_from_toml_dict
from ccrobot.robot.writing import toml_from_robot


def _rec(**meta):
    return Recording("twin_session", {"truth": Stream([0.0], {"travel": np.zeros(1)})}, meta)


def test_drive_compliance_comes_from_the_robot_file_not_the_truth(tmp_path):
    """The session's truth metadata names another drive: the estimator takes the robot
    file's compliance (preset 0.4624 mm/N, a file with 0.25 mm/N gives 0.25 mm/N)."""
    import tomllib

    truth = {"drive": {"compliance": 9e-3, "free_length": 1.0}}
    rec = _rec(robot="dual", truth=truth)
    assert estimator_for_session(rec).cable_compliance == pytest.approx(0.4624e-3, rel=1e-12)
    doc = tomllib.loads(toml_from_robot(ccrobot.load_robot("dual")))
    doc["cables"]["drive_compliance_mm_per_N"] = 0.25
    robot = robot_from_toml_dict(doc)
    assert robot.cables.drive_compliance == pytest.approx(0.25e-3, rel=1e-12)  # m/N
    est = estimator_for_session(rec, robot=robot)
    assert est.cable_compliance == pytest.approx(0.25e-3, rel=1e-12)


def test_load_direction_of_a_session():
    rec = _rec(gravity=[0.0, -1.0, 0.0])
    assert np.array_equal(load_direction_for_session(rec, "gravity"), [0.0, -1.0, 0.0])
    assert np.array_equal(load_direction_for_session(rec, (1, 0, 0)), [1.0, 0.0, 0.0])
    assert load_direction_for_session(rec, None) is None
    with pytest.raises(ValueError, match="no gravity direction"):
        load_direction_for_session(_rec(), "gravity")
    with pytest.raises(ValueError, match="'gravity' or three numbers"):
        load_direction_for_session(rec, "down")
    est = estimator_for_session(rec, load_direction="gravity")
    assert np.allclose(est.load_direction, [0.0, -1.0, 0.0])


def test_noise_from_the_calibrations_held_out_errors():
    """A session read through the hysteresis-aware calibration gets that calibration's
    held-out tension errors as its noise model: smaller than the linear one's (the
    hysteresis it removes); the figures of docs/perception.md section 4 (drive unit 0)."""
    assert noise_for_session(_rec()) is None
    hyst = noise_for_session(_rec(tension_calibration={"kind": "linear_hyst", "unit_seed": 0}))
    lin = noise_for_session(_rec(tension_calibration={"kind": "linear", "unit_seed": 0}))
    # the reference sensor's 20 mN white noise taken off; the two cables of a bracket err
    # apart (a negative correlation: they cancel in the axial sum); the own error grows
    # with the time since the tare
    assert hyst.tension_floor == pytest.approx(0.0229, abs=0.0005)  # N
    assert hyst.tension_rel == pytest.approx(0.0036, abs=0.0001)
    assert hyst.tension_common == pytest.approx(0.0025, abs=0.001)
    assert hyst.tension_pair_correlation == pytest.approx(-0.743, abs=0.01)
    assert hyst.tension_pairs == ((0, 4), (1, 5), (2, 6), (3, 7))
    assert hyst.tension_drift == pytest.approx(0.86e-3, abs=0.02e-3)  # N/s: 52 mN a minute
    assert lin.tension_floor == pytest.approx(0.0839, abs=0.0005)  # N
    assert lin.tension_rel == pytest.approx(0.0, abs=0.0001)
    assert lin.tension_common == pytest.approx(0.0295, abs=0.001)
    assert lin.tension_pair_correlation == pytest.approx(-0.99, abs=1e-9)  # clipped
    assert lin.tension_drift == pytest.approx(1.79e-3, abs=0.02e-3)  # N/s
    # the perception protocols' calibration: the gauges' quadratic nonlinearity and Dahl
    # hysteresis, fitted on calibration sessions with bench strokes (six 30 s sessions, two
    # held out): most of the load-free error is gone, what is left grows with the load
    quad = noise_for_session(_rec(tension_calibration={"kind": "quad_hyst", "unit_seed": 0}))
    assert quad.tension_floor == pytest.approx(0.0028, abs=0.0005)  # N
    assert quad.tension_rel == pytest.approx(0.0073, abs=0.0002)
    assert quad.tension_common == pytest.approx(0.0, abs=0.001)
    assert quad.tension_pair_correlation == pytest.approx(-0.563, abs=0.01)
    assert quad.tension_drift == pytest.approx(0.75e-3, abs=0.02e-3)  # N/s
