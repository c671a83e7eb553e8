"""ADS backend against pyads' in-process test server on loopback (skipped without pyads)."""

from __future__ import annotations

import struct
import time

import numpy as np
import pytest

from ccrobot.runtime.ads import AdsBackend, AdsCommunicationError, AdsConfig, AdsVariables
from ccrobot.runtime.watchdog import Fault, Watchdog, WatchdogConfig

pyads = pytest.importorskip("pyads")
from runtime.fake_plc import VARIABLES, FakePlc  # noqa: E402 (needs pyads)


@pytest.fixture
def plc():
    with FakePlc(buffer_length=16) as fake:
        yield fake


def expected(ks, G=8, A=4):
    values = [FakePlc.sample_values(k, G, A) for k in ks]
    return (
        np.array([v[0] for v in values]),
        np.array([v[1] for v in values]),
        np.array([v[2] for v in values]) * 1e-3,
    )


def test_sum_read_of_a_block(plc):
    with AdsBackend(plc.config()) as ads:
        plc.write_samples(10)
        block = ads.read_block()
        counts, status, travel_m = expected(range(10))
        assert block.sample_number.tolist() == list(range(10)) and block.lost == 0
        np.testing.assert_array_equal(block.gauge_counts, counts)
        np.testing.assert_array_equal(block.gauge_status, status)
        np.testing.assert_allclose(block.encoder_travel, travel_m, rtol=0, atol=1e-15)  # mm -> m
        assert block.gauge_counts.dtype == np.int16 and block.gauge_status.dtype == np.uint16
        assert block.t_sample[-1] == block.t_read
        np.testing.assert_allclose(np.diff(block.t_sample), 0.001)

        assert len(ads.read_block()) == 0  # nothing new
        plc.write_samples(5)
        assert ads.read_block().sample_number.tolist() == list(range(10, 15))


def test_one_ads_request_per_block_not_per_sample(plc):
    with AdsBackend(plc.config()) as ads:
        plc.write_samples(3)
        ads.read_block()  # the first read also fetches the symbol table entries (cached)
        plc.write_samples(12)
        before = len(plc.server.request_history)
        block = ads.read_block()
        assert len(block) == 12
        assert len(plc.server.request_history) - before == 1  # one sum read for 12 samples


def test_overrun_ring_counts_lost_samples_and_keeps_the_newest(plc):
    with AdsBackend(plc.config()) as ads:
        plc.write_samples(2)
        ads.read_block()
        plc.write_samples(40)  # 40 new samples into a 16-slot ring
        block = ads.read_block()
    assert block.lost == 40 - 15  # only buffer_length - 1 are trusted
    assert block.sample_number.tolist() == list(range(27, 42))
    np.testing.assert_array_equal(block.gauge_counts, expected(range(27, 42))[0])


def test_counter_wraps_past_2_to_the_32(plc):
    plc.written = 2**32 - 4
    with AdsBackend(plc.config()) as ads:
        plc.write_samples(2)
        ads.read_block()
        plc.write_samples(6)  # the counter wraps to 4
        block = ads.read_block()
    assert block.sample_number.tolist() == list(range(2**32 - 2, 2**32 + 4))
    assert block.lost == 0


def test_notification_delivery_wakes_the_reader(plc):
    with AdsBackend(plc.config()) as ads:
        ads.subscribe()
        assert ads.wait_for_samples(0.02) is False  # nothing written yet
        t0 = time.monotonic()
        plc.write_samples(3)
        assert ads.wait_for_samples(0.5) is True
        assert time.monotonic() - t0 < 0.05
        assert ads.notifications == 1
        assert ads.read_block().sample_number.tolist() == [0, 1, 2]


def test_setpoints_heartbeat_and_safe_state_are_written(plc):
    with AdsBackend(plc.config()) as ads:
        assert ads.write_setpoints([0.001, -0.0025, 0.0, 0.0031]) == 1
        written = struct.unpack("<4d", plc.var(VARIABLES.setpoints).value)
        assert written == pytest.approx((1.0, -2.5, 0.0, 3.1), abs=1e-12)  # m -> mm in the PLC
        heartbeat = lambda: struct.unpack("<I", plc.var(VARIABLES.heartbeat).value)[0]  # noqa: E731
        assert heartbeat() == 1
        assert ads.write_setpoints(np.zeros(4)) == 2 and heartbeat() == 2
        assert ads.beat() == 3 and heartbeat() == 3
        assert plc.var(VARIABLES.safe_state).value == b"\x00"
        ads.write_safe_state(True)
        assert plc.var(VARIABLES.safe_state).value == b"\x01"
        with pytest.raises(ValueError, match=r"must be \(4,\) finite metres"):
            ads.write_setpoints([0.0, 0.0, np.nan, 0.0])


def test_a_stopped_plc_is_detected_within_50_ms():
    wd = Watchdog(WatchdogConfig(), watch_plc=True)
    with FakePlc() as fake:
        ads = AdsBackend(fake.config(timeout_s=0.020))
        with ads:
            fake.write_samples(2)
            ads.read_block()
            wd.note_plc_answer(True, ads.last_answer_time)
            fake.server.close()  # the PLC is gone
            t_stop = time.monotonic()
            with pytest.raises(AdsCommunicationError) as err:
                ads.read_block()
            wd.note_plc_answer(False, err.value.time, detail=str(err.value))
    trip = wd.tripped
    assert trip.reason is Fault.PLC_NOT_ANSWERING
    assert trip.time - t_stop < 0.050


def test_a_hanging_plc_times_out_within_50_ms(plc):
    wd = Watchdog(WatchdogConfig(), watch_plc=True)
    with AdsBackend(plc.config(timeout_s=0.020)) as ads:
        plc.write_samples(2)
        ads.read_block()
        plc.handler.hang = True
        t_hang = time.monotonic()
        with pytest.raises(AdsCommunicationError) as err:
            ads.read_block()
        assert err.value.code == 1861  # ADS "timeout elapsed"
        wd.note_plc_answer(False, err.value.time, detail=str(err.value))
        plc.handler.hang = False
    assert wd.tripped.reason is Fault.PLC_NOT_ANSWERING
    assert 0.015 < wd.tripped.time - t_hang < 0.050


def test_a_plc_buffer_of_the_wrong_size_is_reported():
    with FakePlc(buffer_length=16, gauge_counts_size=8 * 15) as fake:
        with AdsBackend(fake.config()) as ads:
            with pytest.raises(ValueError, match="GVL_Host.aGaugeCounts has 120 elements"):
                ads.read_block()


def test_calls_need_an_open_backend(plc):
    with pytest.raises(RuntimeError, match="not open"):
        AdsBackend(plc.config()).read_block()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"ams_net_id": "127.0.0.1.1"}, "ams_net_id = '127.0.0.1.1'"),
        ({"timeout_s": 0.0}, "timeout_s = 0.0"),
        ({"buffer_length": 1}, "buffer_length = 1"),
        ({"travel_unit": "inch"}, "travel_unit = 'inch'"),
    ],
)
def test_config_validation_names_field_and_value(kwargs, message):
    args = {"ams_net_id": "127.0.0.1.1.1", "variables": VARIABLES, **kwargs}
    with pytest.raises(ValueError, match=message):
        AdsConfig(**args)
    with pytest.raises(ValueError, match="variables.heartbeat = ''"):
        AdsVariables(**{**VARIABLES.__dict__, "heartbeat": ""})
