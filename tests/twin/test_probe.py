"""The probe protocol: contacts over the whole robot, loading and unloading, its truth."""

from __future__ import annotations

import numpy as np
import pytest

from ccrobot.twin import run_probe
from ccrobot.twin.probe import (
    BASE_RANGE,
    PROBE_FORCE_RANGE,
    TIP_RANGE,
    draw_presses,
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
