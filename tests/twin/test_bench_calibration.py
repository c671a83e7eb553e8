"""The bench's hysteresis-aware calibration (``quad_hyst`` on calibration sessions with bench
strokes) against the one it replaced (``linear_hyst`` on the paper's strokes), on a held-out
session of bench strokes: the axial force the estimator sees carries the sum of the eight
tension errors."""

from __future__ import annotations

import numpy as np
import pytest

from ccrobot.estimation import NoiseModel
from ccrobot.sensing import apply_calibration
from ccrobot.twin.calibration_rig import ProtocolParams, simulate_protocol
from ccrobot.twin.sensors import calibration_fit
from ccrobot.twin.tension_noise import tension_noise_of_calibration

HELD_OUT = ProtocolParams(n_sessions=1, duration=30.0, bench_stroke_probability=1.0)


def _summed_error(kind: str, unit_seed: int) -> tuple[float, float]:
    """(RMS of the summed tension error [N], its RMS over the sum's standard deviation in the
    calibration's own noise model [-]) on a held-out session of bench strokes (a seed no
    calibration session used), tared at its start."""
    unit, _, fit = calibration_fit(unit_seed, kind)
    (ses,) = simulate_protocol(unit, HELD_OUT, seed=unit_seed, first_session=50)
    est = apply_calibration(fit.calibration, ses, mode="tare").estimate.tension
    noise = NoiseModel(**tension_noise_of_calibration(unit_seed, kind))
    rest = est[ses.known_state][:1000].mean(axis=0)
    moving = np.flatnonzero(~ses.known_state)[::50]
    e = (est - ses.tension_true)[moving].sum(axis=1)
    var = [noise.tension_covariance(est[i], rest, None, ses.time[i] - 2.0).sum() for i in moving]
    return float(np.sqrt(np.mean(e**2))), float(np.sqrt(np.mean(e**2 / np.array(var))))


@pytest.mark.parametrize("unit_seed", [0, 1])
def test_bench_calibration_shrinks_the_summed_tension_error(unit_seed):
    new, new_z = _summed_error("quad_hyst", unit_seed)
    old, _ = _summed_error("linear_hyst", unit_seed)
    assert new < 0.6 * old  # seed 0: 28 against 56 mN; seed 1: 22 against 80 mN
    assert 0.5 < new_z < 1.5  # the noise model of its held-out errors: seed 0 1.27, seed 1 0.74
