"""The sim backend's sensor samples: made in blocks by the sensors' batch ``measure``, they must
be the numbers that stepping every sensor one sample at a time gives (same seeds), and the
truth interpolation must follow the knots."""

from __future__ import annotations

import numpy as np
import pytest

from ccrobot.runtime.sim import SimBackend
from ccrobot.twin import sensors


def test_blocks_equal_stepping_each_sensor_one_sample_at_a_time():
    b = SimBackend("A-0g", realtime=False)
    n = 3 * SimBackend.BLOCK + 5  # crosses block boundaries
    with b:
        readings = [b.read() for _ in range(n)]
    # the reference: the same sensors, same seeds, stepped per sample (the old code path)
    ref = SimBackend("A-0g", realtime=False)
    ts = np.arange(n) * ref.period
    tension, wrench, travel, known = ref._truth_block(ts)
    for k, r in enumerate(readings):
        counts, status = ref._gauges.step(tension[k], ts[k])
        enc, _ = ref._encoder.step(travel[k])
        ft, sat, _ = ref._ft.step(wrench[k], ts[k])
        fr = r.frame
        np.testing.assert_array_equal(fr.gauge_counts, counts)
        np.testing.assert_array_equal(fr.gauge_status, status)
        np.testing.assert_array_equal(fr.capstan_travel, enc)
        np.testing.assert_array_equal(fr.wrench, ft)
        np.testing.assert_array_equal(fr.wrench_saturated, sat)
        assert fr.known_state == bool(known[k]) and fr.time == ts[k]


def test_truth_block_interpolates_the_knots():
    b = SimBackend("A-0g", realtime=False)
    kn = b.knots
    mid = 0.5 * (kn.time[3] + kn.time[4])
    tension, wrench, _, _ = b._truth_block(np.array([kn.time[3], mid, kn.time[-1] + kn.time[3]]))
    np.testing.assert_allclose(tension[0], kn.tension[3], rtol=0, atol=1e-12)  # N
    np.testing.assert_allclose(tension[1], 0.5 * (kn.tension[3] + kn.tension[4]), atol=1e-12)
    np.testing.assert_allclose(tension[2], kn.tension[3], atol=1e-9)  # the protocol repeats
    np.testing.assert_allclose(wrench[1], 0.5 * (kn.base_wrench[3] + kn.base_wrench[4]), atol=1e-12)
    assert sensors.GAUGE_RATE == pytest.approx(1 / b.period)
