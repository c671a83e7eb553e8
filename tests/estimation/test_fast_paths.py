"""The estimator's speed paths give the same estimates as the plain ones, exactly: the
tracking windows of a track at the tip face solved ahead in one batch (``_follow``'s
``ahead``) against one solve per window, on the tip-weight protocol where that path is taken
(a twin ``contact`` session, seed 0, quick)."""

from __future__ import annotations

import numpy as np
import pytest

from ccrobot.bench.perception import estimator_for_session
from ccrobot.estimation import ContactEstimator
from ccrobot.twin import run_protocol

N_FRAMES = 1200  # 0.3 s tare window, then the weight's stroke


@pytest.fixture(scope="module")
def session():
    return run_protocol("contact", seed=0, quick=True)


def _estimates(est, rec):
    out = []
    for k, f in enumerate(rec.frames(clock="ft")):
        if k >= N_FRAMES:
            break
        out.append(est.update(f).as_row())
    return out


def test_windows_solved_ahead_equal_one_solve_per_window(session, monkeypatch):
    fast = estimator_for_session(session)
    calls = []
    plain_follow = ContactEstimator._follow

    def counted(self, score, dof, L, ahead=None):
        def spy(s):
            calls.append(s.size)
            return ahead(s)

        return plain_follow(self, score, dof, L, None if ahead is None else spy)

    monkeypatch.setattr(ContactEstimator, "_follow", counted)
    got = _estimates(fast, session)
    assert len(calls) > 100  # the batched path was taken (a track at the tip face)
    monkeypatch.setattr(
        ContactEstimator,
        "_follow",
        lambda self, score, dof, L, ahead=None: plain_follow(self, score, dof, L, None),
    )
    ref = _estimates(estimator_for_session(session), session)
    n_ok = sum(r["status"] == 0 for r in ref)
    assert n_ok > 500
    for a, b in zip(got, ref, strict=True):
        for key in a:  # bit for bit (NaN where NaN)
            np.testing.assert_array_equal(np.asarray(a[key]), np.asarray(b[key]), err_msg=key)
