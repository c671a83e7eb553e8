"""The truth model's effect sizes (docs/twin.md section 2), re-measured after statics v2 and
pinned at the precision the table states: at the top of plane A (``single``, C1 4.47 N,
C2 = C8 3.23 N, the tensions at the top of A-0g; paper's loading law), the tip position change
when one effect is removed or changed. Each is a handful of rod solves (about 0.1 s each).
"""

from __future__ import annotations

import numpy as np
import pytest

from ccrobot.twin.protocols import get_protocol
from ccrobot.twin.truth import make_truth

TOP_A = np.array([4.47, 3.23, 0, 0, 0, 0, 0, 3.23])  # [N] the top of A-0g (docs/twin.md 1)
GRAVITY = get_protocol("A-0g").gravity  # the robot lies horizontal: -x, against the bend


def tip_mm(res):
    assert res.converged
    return res.tip_pose[:3, 3] * 1e3


def bend_deg(res):
    return float(np.degrees(np.arccos(np.clip(res.tip_pose[2, 2], -1.0, 1.0))))


@pytest.fixture(scope="module")
def top():
    return make_truth("single", seed=0, gravity=GRAVITY).solve(TOP_A)


def test_top_of_plane_a(top):
    """53.6 deg in the truth at these tensions (the 16-knot stroke reaches 54.0 deg)."""
    assert np.allclose(GRAVITY, [-1.0, 0.0, 0.0])
    assert bend_deg(top) == pytest.approx(53.6, abs=0.05)


def test_discretisation_converges_at_fourth_order(top):
    """8 RK4 steps per beam; against 32 steps: 1.4e-4 mm at 4 steps, 9e-6 mm at 8, and at 16
    steps below 1e-6 mm (the solver tolerance's level)."""
    ref = tip_mm(make_truth("single", seed=0, gravity=GRAVITY, steps_per_beam=32).solve(TOP_A))
    d = {
        n: float(
            np.linalg.norm(
                tip_mm(make_truth("single", seed=0, gravity=GRAVITY, steps_per_beam=n).solve(TOP_A))
                - ref
            )
        )
        for n in (4, 16)
    }
    d[8] = float(np.linalg.norm(tip_mm(top) - ref))
    assert d[4] == pytest.approx(1.4e-4, abs=0.05e-4)  # [mm]
    assert d[8] == pytest.approx(9e-6, abs=0.5e-6)  # [mm]
    assert d[16] < 1e-6  # [mm]
    assert d[4] / d[8] > 12  # at least 2^3.6 per halving: 4th order


def test_manufacturing_spread(top):
    """2 % thickness spread, seed 0: 0.23 mm at the tip against nominal beams; seeds 0-4:
    0.23-0.68 mm, tip angles 50.8-57.3 deg (nominal: 53.3 deg)."""
    nominal = make_truth("single", seed=0, gravity=GRAVITY, spread=0.0).solve(TOP_A)
    assert bend_deg(nominal) == pytest.approx(53.3, abs=0.05)
    sizes, angles = [], []
    for seed in range(5):
        res = top if seed == 0 else make_truth("single", seed=seed, gravity=GRAVITY).solve(TOP_A)
        sizes.append(float(np.linalg.norm(tip_mm(res) - tip_mm(nominal))))
        angles.append(bend_deg(res))
    assert sizes[0] == pytest.approx(0.23, abs=0.005)  # [mm]
    assert (min(sizes), max(sizes)) == (
        pytest.approx(0.23, abs=0.005),
        pytest.approx(0.68, abs=0.005),
    )
    assert (min(angles), max(angles)) == (
        pytest.approx(50.8, abs=0.05),
        pytest.approx(57.3, abs=0.05),
    )


def test_body_weight_moves_the_tip_along_gravity(top):
    """Gravity on the body (0.284 g): 0.035 mm at the tip, 0.5 % of what a 25 g tip weight
    does (6.7 mm); both move the tip along gravity (-x here)."""
    without = make_truth("single", seed=0, gravity=GRAVITY, with_body_weight=False).solve(TOP_A)
    d_body = tip_mm(top) - tip_mm(without)
    weight = 0.025 * 9.81 * np.asarray(GRAVITY)
    d_25g = tip_mm(
        make_truth("single", seed=0, gravity=GRAVITY).solve(TOP_A, tip_force=weight)
    ) - tip_mm(top)
    assert np.linalg.norm(d_body) == pytest.approx(0.035, abs=0.0005)  # [mm]
    assert np.linalg.norm(d_25g) == pytest.approx(6.7, abs=0.05)  # [mm]
    assert np.linalg.norm(d_body) / np.linalg.norm(d_25g) == pytest.approx(0.005, abs=0.0005)
    # along gravity: positive work of the weight (measured cosines 0.82 and 0.90)
    assert np.dot(d_body, GRAVITY) > 0.5 * np.linalg.norm(d_body)
    assert np.dot(d_25g, GRAVITY) > 0.5 * np.linalg.norm(d_25g)
