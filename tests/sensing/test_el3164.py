import numpy as np
import pytest

from ccrobot.sensing import el3164 as el


def test_full_scale_and_zero():
    counts, status = el.counts_from_voltage([[0.0, 10.0, 5.0]])
    assert counts.tolist() == [[0, 0x7FFF, 16384]]
    assert np.all(status == 0)
    # 1 count = 10 V / 32767
    np.testing.assert_allclose(el.voltage_from_counts(0x7FFF), 10.0, rtol=0, atol=1e-12)


def test_out_of_range_sets_status_bits_and_clips():
    counts, status = el.counts_from_voltage([[-0.5, 10.5, np.nan]])
    assert counts.tolist() == [[0, 0x7FFF, 0]]
    assert status[0, 0] & el.STATUS_UNDERRANGE and status[0, 0] & el.STATUS_ERROR
    assert status[0, 1] & el.STATUS_OVERRANGE and status[0, 1] & el.STATUS_ERROR
    assert status[0, 2] & el.STATUS_UNDERRANGE  # an open input reads as underrange


def test_toggle_alternates_per_sample():
    _, status = el.counts_from_voltage(np.full((4, 2), 3.0))
    toggles = (status & el.STATUS_TXPDO_TOGGLE) != 0
    assert toggles[:, 0].tolist() == [False, True, False, True]
    assert not el.flags_from_counts(np.full((4, 2), 100.0), status).any()


def test_quantisation_error_is_half_a_count():
    v = np.linspace(0.01, 9.99, 1001)[:, None]
    counts, _ = el.counts_from_voltage(v)
    err = el.voltage_from_counts(counts) - v
    assert np.max(np.abs(err)) <= 0.5 * 10.0 / 0x7FFF + 1e-12  # V


@pytest.mark.parametrize(
    ("bit", "flag"),
    [
        (el.STATUS_UNDERRANGE, el.FLAG_UNDERRANGE),
        (el.STATUS_OVERRANGE, el.FLAG_OVERRANGE),
        (el.STATUS_ERROR, el.FLAG_ERROR),
        (el.STATUS_TXPDO_STATE, el.FLAG_INVALID_PDO),
    ],
)
def test_each_fault_bit_flags_the_sample(bit, flag):
    counts = np.full((3, 2), 1000.0)
    status = np.zeros((3, 2), dtype=np.uint16)
    status[1, 0] = bit
    flags = el.flags_from_counts(counts, status, check_toggle=False)
    assert flags[1, 0] == flag
    assert flags.sum() == flag


def test_limit_bits_do_not_invalidate():
    status = np.full((2, 1), el.STATUS_LIMIT1_MASK | el.STATUS_LIMIT2_MASK, dtype=np.uint16)
    assert not el.flags_from_counts(np.full((2, 1), 10.0), status, check_toggle=False).any()


def test_saturation_nan_and_stale_flags():
    counts = np.array([[100.0], [0x7FFF], [np.nan], [-3.0], [100.0], [100.0]])
    toggle = np.array([0, 1, 0, 1, 0, 0], dtype=np.uint16)[:, None] * el.STATUS_TXPDO_TOGGLE
    flags = el.flags_from_counts(counts, toggle.astype(np.uint16))
    assert flags[:, 0].tolist() == [
        0,
        el.FLAG_SATURATED,
        el.FLAG_NAN,
        el.FLAG_SATURATED,
        0,
        el.FLAG_STALE,
    ]
    assert el.describe_flags(el.FLAG_SATURATED | el.FLAG_ERROR) == "saturated,error"
    assert el.describe_flags(0) == "ok"


def test_bad_shapes():
    with pytest.raises(ValueError, match="n_samples, n_channels"):
        el.counts_from_voltage([1.0, 2.0])
    with pytest.raises(ValueError, match="status shape"):
        el.flags_from_counts(np.zeros((2, 2)), np.zeros((2, 3)))
