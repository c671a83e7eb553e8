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


BENCH_ONLY = ProtocolParams(
    n_sessions=2, duration=30.0, sample_rate=200.0, bench_stroke_probability=1.0
)


def test_bench_strokes_pull_the_bent_robots_cables_together(unit):
    """A bench stroke: every rig at once, at the bench's pretension (anchors in), each
    capstan's travel a cos share of one amplitude: the cables one bend pulls rise together
    while their antagonists slacken, at the bench's rates; the paper's protocol has none."""
    p = BENCH_ONLY
    lo = band_tension(p, np.array(p.bench_rest_stretch_min))
    hi = band_tension(p, np.array(p.bench_rest_stretch_max + p.bench_travel_max))
    mixed = []
    for s in simulate_protocol(unit, p, seed=3):
        t = s.tension_true
        moving = ~s.known_state
        net = t[:, :4] - t[:, 4:]  # each capstan's pull: upper minus lower cable
        assert t.max() <= hi + 1e-9 and 0.4 * hi < t.max()
        # at the top of a stroke the pulled cables of different capstans load together
        top = np.abs(net).max(axis=1) > 2.0
        assert top.any() and np.all(t[top].min(axis=1) <= 1e-12)  # an antagonist is slack
        # anchors in: the bench's lower pretension while a stroke starts from home
        low_rest = moving & (np.abs(net).max(axis=1) < 1e-9) & (t.max(axis=1) > 0)
        assert np.any(low_rest) and t[low_rest].min() >= lo - 1e-9
        # one bend pulls several capstans at once (cos shares 45 deg apart) ...
        assert np.any((np.abs(net[top]) > 1.0).sum(axis=1) >= 2)
        # ... and, bent across a capstan's plane, pulls one capstan's upper cable and
        # another's lower cable at once (in some stroke)
        mixed.append(np.any((net[top] > 0.3).any(axis=1) & (net[top] < -0.3).any(axis=1)))
        # the bench's rates: a raised-cosine move peaks at pi / 2 of its mean speed; the pull
        # (upper minus lower) changes by at most twice the band's stiffest slope per metre
        s_max = p.bench_rest_stretch_max + p.bench_travel_max
        slope = p.band_stiffness * (1 + 2 * p.band_stiffening * s_max)  # N/m
        rate = np.abs(np.diff(net, axis=0)).max() * p.sample_rate  # N/s
        assert rate <= 2 * slope * p.bench_speed_max * np.pi / 2 * 1.05
    assert any(mixed)
    short = {"n_sessions": 1, "duration": 20.0, "sample_rate": 200.0}
    paper = simulate_protocol(unit, ProtocolParams(**short), seed=3)
    again = simulate_protocol(unit, ProtocolParams(**short, bench_travel_max=3e-3), seed=3)
    np.testing.assert_array_equal(paper[0].counts, again[0].counts)  # no draw without strokes


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"bench_stroke_probability": 1.5}, "bench_stroke_probability"),
        ({"bench_speed_min": 0.0}, "bench_speed_min"),
        ({"bench_travel_max": 1e-3}, "bench_travel_max"),
        ({"bench_stroke_probability": 0.5, "bench_rest_stretch_max": 2e-3}, "bench_rest"),
    ],
)
def test_invalid_bench_strokes(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ProtocolParams(**kwargs)


def test_bench_stroke_figures_of_the_docs():
    """docs/sensing.md, "Bench strokes": the defaults and the tensions they give."""
    from pathlib import Path

    from ccrobot.twin.sensors import BENCH_CALIBRATION_PROTOCOL as bench

    p = ProtocolParams()
    assert p.bench_stroke_probability == 0.0 and bench.bench_stroke_probability == 0.5
    assert (bench.n_sessions, bench.duration) == (6, 30.0)
    assert (p.bench_rest_stretch_min, p.bench_rest_stretch_max) == (0.3e-3, 0.6e-3)
    assert (p.bench_travel_min, p.bench_travel_max) == (1.5e-3, 5.0e-3)
    assert (p.bench_speed_min, p.bench_speed_max, p.bench_hold_max) == (0.3e-3, 2.0e-3, 1.0)
    lo, hi = band_tension(p, np.array([0.3e-3, 0.6e-3]))
    top = band_tension(p, np.array(0.6e-3 + 5.0e-3))
    assert (round(lo, 2), round(hi, 2), round(float(top), 1)) == (0.24, 0.48, 4.6)  # N
    doc = (Path(__file__).resolve().parents[2] / "docs" / "sensing.md").read_text()
    for text in ("0.3-0.6 mm of stretch: 0.24-0.48 N", "(1.5-5 mm, up to 4.6 N",
                 "0.3-2 mm/s", "a hold (0.05-1 s)", "six 30 s sessions"):  # fmt: skip
        assert text in doc, text
