"""Batch == single, parallel == serial, broadcasting, light output.

Conventions: see tests/statics/cases.py (SI inside; beam index i is 0-based).
"""

from __future__ import annotations

import numpy as np
import pytest

import ccrobot
from statics.cases import (
    RESULT_ARRAYS,
    assert_results_equal,
    tensions,
)

# 9. Batch == single; parallel == serial
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize("shape", [(), (7,), (3, 4)])
def test_batch_equals_single_solves(dual, shape):
    """Each element of a batch (tensions, per-element contact forces, unloading flags)
    equals its own single solve bit for bit (one compiled element solver; batches of more
    than 8 go parallel by default)."""
    rng = np.random.default_rng(7)
    t = rng.uniform(0.0, 2.5, (*shape, 8))
    unloading = rng.random(shape) < 0.5
    force = rng.normal(0.0, 0.1, (*shape, 3))
    s, theta = 0.7 * dual.length, 0.4
    batch = ccrobot.solve(
        dual, t, unloading=unloading, contact=ccrobot.Contact(force, s=s, theta=theta)
    )
    assert batch.status.shape == shape and batch.state.shape == (*shape, 24, 3)
    assert batch.cable_points.shape[:-3] == shape
    assert np.all(batch.converged)
    for idx in np.ndindex(*shape):
        one = ccrobot.solve(
            dual,
            t[idx],
            unloading=bool(unloading[idx]),
            contact=ccrobot.Contact(force[idx], s=s, theta=theta),
        )
        for name in RESULT_ARRAYS:
            np.testing.assert_array_equal(
                getattr(batch, name)[idx], getattr(one, name), err_msg=f"{name}{idx}"
            )


def test_contact_force_broadcasts_over_the_batch(single):
    """A (3,) contact force and a (3,) tip force apply to every element."""
    t = np.linspace(0.5, 4.0, 6)[:, None] * tensions(C1=1.0, C2=0.5)
    contact = ccrobot.Contact([0.05, 0.0, 0.0], s=0.01)
    batch = ccrobot.solve(single, t, contact=contact, tip_force=[0.0, 0.02, 0.0])
    for k in range(6):
        one = ccrobot.solve(single, t[k], contact=contact, tip_force=[0.0, 0.02, 0.0])
        np.testing.assert_array_equal(batch.state[k], one.state)
        np.testing.assert_array_equal(batch.base_wrench[k], one.base_wrench)


def test_parallel_equals_serial(dual):
    rng = np.random.default_rng(3)
    t = rng.uniform(0.0, 3.0, (20, 8))
    unloading = rng.random(20) < 0.5
    par = ccrobot.solve(dual, t, unloading=unloading, parallel=True)
    ser = ccrobot.solve(dual, t, unloading=unloading, parallel=False)
    assert_results_equal(par, ser)


# --------------------------------------------------------------------------------------
def test_light_output_equals_full_output_where_present(dual):
    """full_output=False drops only the memory-heavy arrays; the rest is bitwise the same."""
    t = np.array([tensions(C1=4.0, C2=1.0), tensions(C3=2.0, C4=0.5), tensions(C5=1.0)])
    full = ccrobot.solve(dual, t, tip_force=[0.0, 0.05, 0.0], parallel=True)
    light = ccrobot.solve(dual, t, tip_force=[0.0, 0.05, 0.0], parallel=True, full_output=False)
    for name in ("state", "tip_pose", "cable_lengths", "cable_length_change", "base_wrench",
                 "peak_strain", "beam_loads", "status", "iterations", "residual"):
        np.testing.assert_array_equal(getattr(light, name), getattr(full, name), err_msg=name)
    for name in ("T_base_beam_base", "T_base_beam_tip", "cable_points", "span_tensions"):
        assert getattr(light, name) is None
