import numpy as np
import pytest

from ccrobot.twin.calibration_rig import ProtocolParams, band_tension, simulate_protocol


def test_sessions_are_seeded_and_distinct(unit, small_sessions, small_protocol):
    again = simulate_protocol(unit, small_protocol, seed=0)
    np.testing.assert_array_equal(again[1].counts, small_sessions[1].counts)
    assert not np.array_equal(small_sessions[0].counts, small_sessions[1].counts)
    assert [s.session_id for s in small_sessions] == [f"session0{i}" for i in range(1, 6)]


def test_protocol_shape_and_range(small_sessions, small_protocol):
    p = small_protocol
    for s in small_sessions:
        assert s.n_samples == int(p.duration * p.sample_rate)
        assert s.counts.shape == (s.n_samples, 8)
        assert not s.flags().any()  # default chain stays inside 0..10 V
        t = s.tension_true
        assert t.min() == 0.0  # the relaxed cable goes slack
        # 0..10 mm of travel + rest pre-stretch against the band: up to about 9.5 N.
        assert 8.0 < t.max() <= band_tension(p, np.array(p.rest_stretch + p.stroke_max)) + 1e-9


def test_known_state_is_the_rest_state(small_sessions, small_protocol):
    p = small_protocol
    for s in small_sessions:
        assert s.known_state[: int(p.tare_duration * p.sample_rate)].all()
        np.testing.assert_allclose(s.tension_true[s.known_state], p.rest_tension(), atol=1e-9)
        assert 0.05 < s.known_state.mean() < 0.5


def test_reference_noise(small_sessions, small_protocol):
    s = small_sessions[0]
    noise = s.tension_ref - s.tension_true
    np.testing.assert_allclose(noise.std(), small_protocol.reference_noise_rms, rtol=0.05)


def test_pair_is_antagonistic(small_sessions):
    # The capstan pulls one cable while relaxing the other: they never both rise above rest
    # unless the anchors are raised, and C1 high implies C5 low.
    t = small_sessions[0].tension_true
    high = t[:, 0] > 6.0
    assert high.any() and np.all(t[high, 4] < 3.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_sessions": 0}, "n_sessions"),
        ({"tare_duration": 100.0}, "tare_duration"),
        ({"sample_rate": -1.0}, "sample_rate"),
        ({"speed_max": 1e-4}, "speed_max"),
    ],
)
def test_invalid_protocol(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ProtocolParams(**kwargs)
