"""The probe protocol: contacts over the whole robot, loading and unloading, its truth."""

from __future__ import annotations

import numpy as np
import pytest

from ccrobot.twin import run_probe
from ccrobot.twin.probe import PROBE_FORCE_RANGE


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
