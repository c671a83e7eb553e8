"""The probe protocol: contacts over the whole robot, loading and unloading, its truth."""

from __future__ import annotations

import numpy as np
import pytest

from ccrobot.twin import run_probe
from ccrobot.twin.probe import (
    BASE_RANGE,
    PROBE_FORCE_RANGE,
    PROBE_FRICTION,
    TIP_RANGE,
    draw_presses,
    force_in_friction_cone,
    probe_protocol,
)

L_DUAL = 40.3e-3  # m, the dual preset's length


@pytest.fixture(scope="module")
def ideal():
    """Three presses, ideal sensors (the F/T reads the truth's sensed wrench)."""
    return run_probe(seed=0, quick=True, n_presses=3, noise=False)


def test_truth_per_knot(ideal):
    tr = ideal["truth"]
    on = tr["in_contact"]
    F = np.linalg.norm(tr["contact_force"], axis=1)
    assert on.any() and (~on).any()  # presses and gaps
    assert np.all(F[~on] == 0) and np.all(np.isnan(tr["contact_s"][~on]))
    assert np.all((F[on] > 0) & (F[on] <= PROBE_FORCE_RANGE[1] + 1e-12))  # N
    s = np.unique(tr["contact_s"][on])
    L = 40.3e-3
    assert s.size == 3 and s.min() < 0.1 * L and s.max() > 0.95 * L  # base to tip [m]
    # loading then unloading inside each press: the force rises to its peak and falls
    starts = np.flatnonzero(np.diff(on.astype(int)) == 1) + 1
    for a in starts:
        b = a + np.argmax(~on[a:])
        f = F[a:b]
        k = int(np.argmax(f))
        assert 0 < k < f.size - 1 and np.all(np.diff(f[: k + 1]) > 0)
        assert np.all(np.diff(f[k:]) < 0)
    assert np.mean(tr["status"] == 0) > 0.9


def test_the_sensors_see_the_contact_force(ideal):
    """Ideal F/T: during a press its lateral reading changes from the rest by the contact
    force's lateral part (the cables pull axially), to 1 mN: the truth applies the probe."""
    tr, ft = ideal["truth"], ideal["ft"]
    rest = ft["wrench"][0, :2]
    for k in np.flatnonzero(tr["in_contact"]):
        i = int(np.argmin(np.abs(ft.time - tr.time[k])))
        assert np.allclose(ft["wrench"][i, :2] - rest, tr["contact_force"][k, :2], atol=1e-3)


def test_force_in_friction_cone():
    """A push inside the cone is transmitted as it is; one outside leans from the normal
    by exactly the friction coefficient, toward the push, in the plane of push and normal;
    a push away from the surface gives the normal."""
    n = np.array([0.0, 0.0, 1.0])
    inside = np.array([0.1, 0.0, 1.0]) / np.hypot(0.1, 1.0)
    assert np.allclose(force_in_friction_cone(inside, n, 0.17), inside, atol=1e-15)
    push = np.array([0.6, 0.48, 0.64])  # 51 deg from the normal
    d = force_in_friction_cone(push, n, 0.17)
    assert np.linalg.norm(d) == pytest.approx(1.0, abs=1e-15)
    assert np.hypot(d[0], d[1]) / d[2] == pytest.approx(0.17, rel=1e-12)  # on the cone
    assert d[0] > 0 and d[1] / d[0] == pytest.approx(0.48 / 0.6, rel=1e-12)  # toward the push
    assert np.allclose(force_in_friction_cone(-n, n, 0.17), n)
    assert np.allclose(
        force_in_friction_cone(np.array([1.0, 0, 0]), n, 0.17)[2], 1 / np.hypot(1, 0.17)
    )


def test_the_press_force_stays_in_the_friction_cone(ideal):
    """The tube turns under the probe (near the tip by tens of degrees at 0.5 N), but the
    force a contact transmits leans at most the friction coefficient from the surface's
    normal: the force along the truth backbone's tangent at the contact (the chord of the
    ring positions around s: 0.01 of error) stays within sin(atan(mu)) of its magnitude.
    A dead load along the press's first normal leaned up to 0.7 near the tip."""
    tr = ideal["truth"]
    rp = tr["ring_position"]  # (knots, rings, 3) [m]
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(rp[0], axis=0), axis=1))]
    lean = []
    for k in np.flatnonzero(tr["in_contact"] & (tr["status"] == 0)):
        j = int(np.clip(np.searchsorted(arc, tr["contact_s"][k]), 1, arc.size - 1))
        t = rp[k, j] - rp[k, j - 1]
        f = tr["contact_force"][k]
        lean.append(abs(t @ f) / (np.linalg.norm(t) * np.linalg.norm(f)))
    limit = PROBE_FRICTION / np.hypot(1.0, PROBE_FRICTION)
    assert len(lean) >= 10 and max(lean) <= limit + 0.03


def test_bad_press_count():
    with pytest.raises(ValueError, match="n_presses"):
        run_probe(n_presses=0)


def _sites(seed, n=12):
    rng = np.random.default_rng([seed, 7])
    return np.array([q[2:] for q in draw_presses(probe_protocol(), L_DUAL, n, rng)])


def test_a_new_seed_is_a_new_set_of_places():
    """Two seeds press at different places: at most 2 of seed 2's 12 sites lie within
    0.1 mm and 2 deg of one of seed 1's (a fixed set of places: all 12); the same seed
    draws the same presses."""
    a, b = _sites(1), _sites(2)
    assert np.array_equal(a, _sites(1))
    near_s = np.abs(a[:, 0][:, None] - b[:, 0][None, :]) < 1e-4  # m
    near_th = np.abs(np.remainder(a[:, 1][:, None] - b[:, 1][None, :] + np.pi, 2 * np.pi) - np.pi)
    shared = np.any(near_s & (near_th < np.radians(2)), axis=0)
    assert np.count_nonzero(shared) <= 2
    assert np.count_nonzero(np.any(near_s, axis=0)) <= 4


def test_sites_cover_the_stated_ranges():
    """Every seed: one press near the base, one on the side near the tip (not its end
    face), the others spread one per stretch between (both segments); over 50 seeds the
    arc lengths fill the robot with no gap over 2 mm, the angles the circle with no gap over
    20 deg, the peaks their range."""
    L = L_DUAL
    all_s, all_th, all_pk = [], [], []
    for seed in range(50):
        q = _sites(seed)
        s, th, pk = q[:, 0], q[:, 1], q[:, 2]
        assert np.sum((s >= BASE_RANGE[0] * L) & (s <= BASE_RANGE[1] * L)) >= 1
        assert np.sum((s >= TIP_RANGE[0] * L) & (s <= L - TIP_RANGE[1])) >= 1
        assert s.max() < L and s.min() > 0
        mid = np.sort(s[(s > BASE_RANGE[1] * L) & (s < TIP_RANGE[0] * L)])
        assert mid.size == 10 and np.all(np.diff(mid) > 0)
        assert np.any(mid < L / 2) and np.any(mid > L / 2)  # both segments
        all_s += list(s)
        all_th += list(th)
        all_pk += list(pk)
    s = np.sort(all_s)
    assert s[0] < 0.03 * L and s[-1] > L - 0.5e-3 and np.max(np.diff(s)) < 2e-3  # m
    th = np.sort(all_th)
    assert th.min() >= 0 and th.max() < 2 * np.pi
    assert np.max(np.diff(np.concatenate([th, [th[0] + 2 * np.pi]]))) < np.radians(20)
    assert min(all_pk) >= PROBE_FORCE_RANGE[0] and max(all_pk) <= PROBE_FORCE_RANGE[1]
    assert min(all_pk) < 0.07 and max(all_pk) > 0.48  # N
    one = draw_presses(probe_protocol(), L, 1, np.random.default_rng(0))
    assert len(one) == 1 and BASE_RANGE[0] * L <= one[0][2] <= L - TIP_RANGE[1]
