"""Stages on one interface (``ccrobot.frames.Stage``): the shape and the contact estimator
implement it; the runtime's shape stage is the estimation package's, number for number."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccrobot.estimation import ContactEstimator, ShapeStage
from ccrobot.frames import Frame, Stage, StageResult
from ccrobot.robot import load_robot
from ccrobot.runtime.estimate import ShapeFromTensions

REST = np.array([2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0])  # N
PULL = REST + np.array([1.0, 0.6, 0.0, -0.3, -0.3, -0.3, 0.0, 0.6])  # N


@pytest.fixture(scope="module")
def robot():
    return load_robot("dual")


def test_the_shape_and_the_contact_estimator_are_stages(robot):
    shape = ShapeStage(robot, full_output=False)
    assert isinstance(shape, Stage)
    assert isinstance(ContactEstimator(robot), Stage)
    r = shape.update(Frame(time=0.0, tension=PULL))
    assert isinstance(r, StageResult)
    assert r.valid and r.status == 0 and r.reason == ""
    assert set(r.as_row()) == {"T_base_tip", "status", "valid"}


def test_the_runtime_shape_stage_gives_the_stages_numbers_bit_for_bit(robot):
    stage, runtime = (
        ShapeStage(robot, full_output=False),
        ShapeFromTensions(robot, full_output=False),
    )
    for k, T in enumerate((REST, PULL, 0.5 * (REST + PULL))):
        a = stage.update(Frame(time=k * 1e-3, tension=T))
        b = runtime.step(k * 1e-3, T)
        np.testing.assert_array_equal(a.T_base_tip, b.T_base_tip)
        assert (a.status, a.valid, a.iterations) == (b.status, b.valid, b.iterations)


def test_bad_tensions_are_an_invalid_result_with_a_reason_and_reset_forgets_the_warm_start(robot):
    stage = ShapeStage(robot, full_output=False)
    bad = stage.update(Frame(time=0.0, tension=np.full(8, math.nan)))
    assert not bad.valid and bad.reason == "flagged tensions" and bad.status == -1
    cold = stage.update(Frame(time=0.0, tension=PULL)).iterations
    warm = stage.update(Frame(time=1e-3, tension=PULL)).iterations
    stage.reset()
    again = stage.update(Frame(time=2e-3, tension=PULL)).iterations
    assert warm < cold and again == cold
