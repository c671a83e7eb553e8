"""Evidence for capstan friction with memory (ccrobot.cables.friction.spans_with_memory).

References: the paper's loading / unloading laws T0 exp(-/+ mu S_j) (model.md section 2) at
the extremes; the Euler-Eytelwein cone T e^{-mu dphi} .. T e^{+mu dphi} at every node; the
capstan law along a run of slipping spans.
"""

from __future__ import annotations

import numpy as np
import pytest

from ccrobot.cables.friction import spans_with_memory

MU = 0.23  # Table 1


def _dphi(n=25, seed=0):
    """A cable's deflection angles [rad]: a base entry and channel nodes of a bent robot."""
    return np.random.default_rng(seed).uniform(0.02, 0.15, n)


def _run(T0, dphi, T_prev, mu=MU):
    out = np.empty_like(dphi)
    n = spans_with_memory(T0, dphi, T_prev, mu, out)
    return out, n


@pytest.mark.parametrize("T_prev, sign", [(0.0, -1.0), (1e9, 1.0)])
def test_extremes_are_the_papers_laws(T_prev, sign):
    """T_prev below (above) every cone: the paper's loading (unloading) law, every span slips."""
    dphi = _dphi()
    out, n = _run(5.0, dphi, np.full(dphi.shape, T_prev))
    np.testing.assert_allclose(out, 5.0 * np.exp(sign * MU * np.cumsum(dphi)), rtol=1e-15)
    assert n == dphi.size


def test_no_memory_is_the_loading_law():
    """All NaN (no previous result): the loading law."""
    dphi = _dphi()
    out, n = _run(5.0, dphi, np.full(dphi.shape, np.nan))
    np.testing.assert_allclose(out, 5.0 * np.exp(-MU * np.cumsum(dphi)), rtol=1e-15)
    assert n == dphi.size


def test_no_memory_follows_the_direction_of_the_change():
    """A NaN span distal of a span that slipped up takes the upper edge too."""
    dphi = _dphi(6)
    prev = np.full(6, np.nan)
    prev[0] = 1e9  # span 0 remembers a far higher tension: the drive was paid out
    out, n = _run(5.0, dphi, prev)
    np.testing.assert_allclose(out, 5.0 * np.exp(MU * np.cumsum(dphi)), rtol=1e-15)
    assert n == 6


def test_sticks_on_a_small_reversal():
    """Loaded to 5 N, then the drive eases off by 0.01 N: nothing slips, tensions unchanged
    (every node's cone is wider than the change: 5 / 4.99 < e^{2 mu dphi} for dphi > 0.005)."""
    dphi = _dphi()
    loaded, _ = _run(5.0, dphi, np.zeros_like(dphi))
    out, n = _run(4.99, dphi, loaded)
    assert n == 0
    np.testing.assert_array_equal(out, loaded)


def test_sticks_on_a_small_pull_after_unloading():
    """The mirror image: paid out to 5 N (the upper edge, 5 exp(+mu S)), then pulled in by
    0.01 N: every span lies inside its cone from above, nothing slips."""
    dphi = _dphi()
    unloaded, _ = _run(5.0, dphi, np.full(dphi.shape, 1e9))
    out, n = _run(5.01, dphi, unloaded)
    assert n == 0
    np.testing.assert_array_equal(out, unloaded)


def test_a_profile_inside_every_cone_sticks_whole():
    """Previous tensions that step by e^{u mu dphi}, |u| < 1 (inside every cone, above and
    below the neighbour): the cable sticks, every tension kept."""
    dphi = _dphi(30, seed=5)
    u = np.random.default_rng(5).uniform(-0.95, 0.95, dphi.size)
    prev = 5.0 * np.exp(np.cumsum(u * MU * dphi))
    out, n = _run(5.0, dphi, prev)
    assert n == 0
    np.testing.assert_array_equal(out, prev)


def test_pulling_further_slips_everywhere():
    """Loaded to 5 N, pulled on to 5.01 N: the whole cable slips along the loading law."""
    dphi = _dphi()
    loaded, _ = _run(5.0, dphi, np.zeros_like(dphi))
    out, n = _run(5.01, dphi, loaded)
    assert n == dphi.size
    np.testing.assert_allclose(out, 5.01 * np.exp(-MU * np.cumsum(dphi)), rtol=1e-15)


def test_large_reversal_slips_a_proximal_run_to_the_cone_edge():
    """Loaded to 5 N, released to 3 N: a proximal run slips to the upper edge (the unloading
    capstan law from the drive, 3 exp(+mu S_j)); distal of where that meets the old loading
    profile the cable still holds its old tensions."""
    dphi = np.full(30, 0.05)
    S = np.cumsum(dphi)
    loaded, _ = _run(5.0, dphi, np.zeros_like(dphi))
    out, n = _run(3.0, dphi, loaded)
    unload = 3.0 * np.exp(MU * S)
    slips = loaded > unload  # the old tension lies above the new cone: slipped
    k = int(np.argmin(slips))  # first span that sticks
    assert 0 < k < dphi.size and n == k and not slips[k:].any()
    np.testing.assert_allclose(out[:k], unload[:k], rtol=1e-15)
    np.testing.assert_array_equal(out[k:], loaded[k:])


def test_capstan_law_along_a_slipping_run():
    """Inside a run of slipping spans every node carries the full capstan ratio e^{mu dphi}."""
    dphi = _dphi(40, seed=3)
    prev = np.full(40, 1e9)
    prev[10:20] = 0.0  # spans 10..19 remember a low tension: they slip down
    out, n = _run(5.0, dphi, prev)
    assert n == 40
    ratio = out[1:] / out[:-1]
    np.testing.assert_allclose(ratio[:9], np.exp(MU * dphi[1:10]), rtol=1e-14)
    np.testing.assert_allclose(ratio[9:19], np.exp(-MU * dphi[10:20]), rtol=1e-14)
    np.testing.assert_allclose(ratio[19:], np.exp(MU * dphi[20:]), rtol=1e-14)


def test_every_span_lies_in_its_cone():
    """Any previous state: each span lies in its neighbour's cone and either kept its old
    tension or sits on a cone edge; the count of slipped spans is the count of changes (200
    hypothesis examples; hypothesis is imported in the test, not when the file is collected:
    every xdist worker collects every file)."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    @settings(max_examples=200, deadline=None)
    @given(st.integers(1, 30), st.integers(0, 2**31), st.floats(0.1, 10.0), st.floats(0.0, 0.5))
    def every_span_lies_in_its_cone(n, seed, T0, mu):
        rng = np.random.default_rng(seed)
        dphi = rng.uniform(0.0, 0.3, n)
        prev = rng.uniform(0.0, 12.0, n)
        out, slipped = _run(T0, dphi, prev, mu)
        before = np.concatenate([[T0], out[:-1]])
        lo, hi = before * np.exp(-mu * dphi), before * np.exp(mu * dphi)
        assert np.all(out >= lo * (1 - 2e-12)) and np.all(out <= hi * (1 + 2e-12))
        kept = out == prev
        on_edge = np.isclose(out, lo, rtol=1e-13) | np.isclose(out, hi, rtol=1e-13)
        assert np.all(kept | on_edge)
        # and the stick rule: a span whose old tension lies strictly inside its cone keeps it
        inside = (prev > lo * (1 + 1e-9)) & (prev < hi * (1 - 1e-9))
        np.testing.assert_array_equal(out[inside], prev[inside])
        assert slipped == int(np.sum(~kept))

    every_span_lies_in_its_cone()
