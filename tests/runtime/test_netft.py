"""Net F/T RDT: packet layouts, counts to SI, and the client against a fake sensor on loopback.

Every test that streams is bounded by explicit deadlines (a few tenths of a second each).
"""

from __future__ import annotations

import http.server
import threading
import time

import numpy as np
import pytest

from ccrobot.runtime.netft import (
    CMD_SET_SOFTWARE_BIAS,
    CMD_START_HIGH_SPEED_STREAMING,
    CMD_STOP_STREAMING,
    RECORD_SIZE,
    REQUEST_SIZE,
    NetFTClient,
    NetFTConfig,
    counts_per_unit_from_xml,
    fetch_counts_per_unit,
    parse_record,
    parse_request,
    record_bytes,
    request_bytes,
)
from ccrobot.runtime.watchdog import Fault, Watchdog, WatchdogConfig
from runtime.fake_netft import FakeRdtServer


def wait_until(predicate, timeout_s=2.0, poll_s=0.002):
    """Poll ``predicate`` until true or ``timeout_s``; returns its last value."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value or time.monotonic() > deadline:
            return value
        time.sleep(poll_s)


def client_for(server, **kwargs):
    host, port = server.address
    return NetFTClient(NetFTConfig(host, port=port, **kwargs))


# -- packet layouts ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("command", "expected"),
    [
        (CMD_STOP_STREAMING, "1234000000000000"),
        (CMD_START_HIGH_SPEED_STREAMING, "1234000200000000"),
        (CMD_SET_SOFTWARE_BIAS, "1234004200000000"),
    ],
)
def test_request_layout_is_the_documented_big_endian_header(command, expected):
    data = request_bytes(command)
    assert len(data) == REQUEST_SIZE == 8
    assert data.hex() == expected
    assert parse_request(data) == (command, 0)
    assert request_bytes(CMD_START_HIGH_SPEED_STREAMING, 10).hex() == "123400020000000a"


def test_record_layout_is_36_big_endian_bytes():
    data = record_bytes(0x01020304, 0x0A0B0C0D, 0x80000000, [1, -1, 2, -2, 3, 0x7FFFFFFF])
    assert len(data) == RECORD_SIZE == 36
    assert data[:12].hex() == "010203040a0b0c0d80000000"
    assert data[12:20].hex() == "00000001ffffffff"  # Fx = 1, Fy = -1 (two's complement)
    assert parse_record(data) == (0x01020304, 0x0A0B0C0D, 0x80000000, (1, -1, 2, -2, 3, 0x7FFFFFFF))


@pytest.mark.parametrize(
    "data", [b"\x12\x34\x00\x02\x00\x00\x00", bytes.fromhex("4321000200000000")]
)
def test_malformed_requests_are_rejected(data):
    with pytest.raises(ValueError, match="RDT request"):
        parse_request(data)


def test_counts_per_unit_from_xml_converts_configured_units_to_si():
    xml = (
        "<netft><cfgcpf>1000000</cfgcpf><cfgcpt>1000000</cfgcpt>"
        "<scfgfu>lbf</scfgfu><scfgtu>lbfin</scfgtu></netft>"
    )
    cpf, cpt = counts_per_unit_from_xml(xml)
    assert cpf == pytest.approx(1e6 / 4.4482216152605, rel=1e-12)  # counts per N
    assert cpt == pytest.approx(1e6 / 0.1129848290276167, rel=1e-12)  # counts per N m
    with pytest.raises(ValueError, match="scfgfu = 'furlong'"):
        counts_per_unit_from_xml(xml.replace(">lbf<", ">furlong<"))
    with pytest.raises(ValueError, match="missing <cfgcpt>"):
        counts_per_unit_from_xml("<netft><cfgcpf>1</cfgcpf></netft>")


def test_fetch_counts_per_unit_over_http_on_loopback():
    body = b"<netft><cfgcpf>1000</cfgcpf><cfgcpt>2000</cfgcpt><scfgfu>N</scfgfu><scfgtu>Nm</scfgtu></netft>"

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self):  # noqa: N802 (http.server API)
            self.send_response(200)
            self.send_header("Content-Type", "text/xml")
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args):
            pass

    with http.server.HTTPServer(("127.0.0.1", 0), Handler) as httpd:
        thread = threading.Thread(target=httpd.serve_forever, kwargs={"poll_interval": 0.01})
        thread.start()
        try:
            url = f"http://127.0.0.1:{httpd.server_address[1]}/netftapi2.xml"
            assert fetch_counts_per_unit(url, timeout_s=1.0) == (1000.0, 2000.0)
        finally:
            httpd.shutdown()
            thread.join(timeout=2.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"host": ""}, "host = ''"),
        ({"port": 0}, "port = 0"),
        ({"counts_per_force": 0.0}, "counts_per_force = 0.0"),
        ({"counts_per_torque": float("nan")}, "counts_per_torque = nan"),
        ({"queue_length": 0}, "queue_length = 0"),
        ({"receive_timeout_s": 0.0}, "receive_timeout_s = 0.0"),
    ],
)
def test_config_validation_names_field_and_value(kwargs, message):
    args = {"host": "127.0.0.1", **kwargs}
    with pytest.raises(ValueError, match=message):
        NetFTConfig(**args)


def test_commands_need_an_open_client():
    with pytest.raises(RuntimeError, match="not open"):
        NetFTClient(NetFTConfig("127.0.0.1")).start()


# -- the client against the fake sensor --------------------------------------------------------


def test_round_trip_of_values_and_units():
    counts = [1_500_000, -2_000_000, 3_000_000, 1_000, -2_000, 500]
    with FakeRdtServer(rate_hz=1000, counts=counts) as server:
        with client_for(server, counts_per_force=1e6, counts_per_torque=1e5) as ft:
            t0 = time.monotonic()
            ft.start()
            assert wait_until(lambda: ft.stats().delivered >= 20)
            block = ft.drain()
            t1 = time.monotonic()
    assert server.commands[0] == CMD_START_HIGH_SPEED_STREAMING
    assert server.commands[-1] == CMD_STOP_STREAMING  # sent by close()
    assert len(block) >= 20
    # N and N m: counts / counts-per-unit, exactly (the counts are integers)
    np.testing.assert_array_equal(block.wrench[-1], [1.5, -2.0, 3.0, 0.01, -0.02, 0.005])
    assert block.wrench.shape == (len(block), 6)
    assert block.rdt_sequence.dtype == np.uint32 and block.status.dtype == np.uint32
    np.testing.assert_array_equal(np.diff(block.rdt_sequence.astype(np.int64)), 1)
    np.testing.assert_array_equal(block.ft_sequence, 16 * block.rdt_sequence)
    assert np.all(np.diff(block.t_arrival) >= 0)
    assert t0 <= block.t_arrival[0] and block.t_arrival[-1] <= t1


def test_bias_command_zeroes_the_readings():
    with FakeRdtServer(rate_hz=1000, counts=[2_000_000, 0, -1_000_000, 0, 0, 300_000]) as server:
        with client_for(server) as ft:
            ft.start()
            assert wait_until(lambda: ft.latest() is not None)
            assert ft.latest().wrench[0, 0] == 2.0
            ft.bias()
            assert wait_until(lambda: not np.any(ft.latest().wrench))
            server.counts = np.array([2_100_000, 0, -1_000_000, 0, 0, 300_000])
            assert wait_until(lambda: ft.latest().wrench[0, 0] != 0.0)
            np.testing.assert_allclose(ft.latest().wrench[0], [0.1, 0, 0, 0, 0, 0], atol=1e-12)
    assert CMD_SET_SOFTWARE_BIAS in server.commands


@pytest.mark.parametrize("loss_fraction", [0.01, 0.10])
def test_packet_loss_is_counted(loss_fraction):
    with FakeRdtServer(rate_hz=4000, loss_fraction=loss_fraction, seed=3) as server:
        with client_for(server, queue_length=4096) as ft:
            ft.start()
            assert wait_until(lambda: ft.stats().received >= 1500, timeout_s=3.0)
            ft.stop()
            time.sleep(0.02)  # let the last datagrams in flight arrive
            stats = ft.stats()
            newest = int(ft.latest().rdt_sequence[0])
    first = newest - stats.expected + 1  # the client counts from the first record it saw
    skipped = [s for s in server.skipped_sequences if first <= s <= newest]
    # every lost packet is counted (loopback: the kernel drops none at this rate)
    assert stats.lost == len(skipped)
    assert stats.received + stats.lost == stats.expected
    assert stats.loss_rate == pytest.approx(loss_fraction, abs=0.02)
    assert stats.reordered == 0 and stats.malformed == 0


def test_reordered_packets_are_detected_and_not_delivered_out_of_order():
    with FakeRdtServer(rate_hz=2000, reorder_every=10) as server:
        with client_for(server) as ft:
            ft.start()
            blocks = []
            deadline = time.monotonic() + 3.0
            while sum(map(len, blocks)) < 400 and time.monotonic() < deadline:
                time.sleep(0.01)
                blocks.append(ft.drain())
            ft.stop()
            time.sleep(0.02)
            blocks.append(ft.drain())
            stats = ft.stats()
    seq = np.concatenate([b.rdt_sequence for b in blocks]).astype(np.int64)
    assert np.all(np.diff(seq) > 0)  # strictly in order across drains
    assert stats.reordered >= 40  # every 10th record was held back behind its successor
    assert stats.reordered == server.swapped
    assert stats.delivered == stats.received - stats.reordered
    assert stats.lost == 0  # the late ones filled their gaps


def test_sequence_wraps_past_2_to_the_32():
    with FakeRdtServer(rate_hz=2000) as server:
        server.sequence = 0xFFFFFFFF - 20
        with client_for(server) as ft:
            ft.start()
            assert wait_until(lambda: ft.stats().received >= 60)
            block = ft.drain()
            stats = ft.stats()
    assert 0 in block.rdt_sequence.tolist()
    assert stats.lost == 0 and stats.reordered == 0
    assert stats.expected == stats.received


def test_stall_is_detected_as_stale_by_the_watchdog_within_50_ms():
    cfg = WatchdogConfig(stale_after_s=0.030, startup_grace_s=0.5)
    with FakeRdtServer(rate_hz=2000) as server:
        with client_for(server) as ft:
            ft.start()
            wd = Watchdog(cfg, sources=["ft"])
            deadline = time.monotonic() + 2.0
            stall_requested = None
            while wd.tripped is None and time.monotonic() < deadline:
                newest = ft.latest()
                if newest is not None:
                    wd.note_sample("ft", newest.t_arrival[-1])
                wd.check()
                if stall_requested is None and ft.stats().received > 200:
                    assert wd.tripped is None  # streaming: no trip
                    stall_requested = time.monotonic()
                    server.stall(0.2)
                time.sleep(0.001)
            last_arrival = ft.latest().t_arrival[-1]
    trip = wd.tripped
    assert trip is not None and trip.reason is Fault.STALE_DATA and trip.source == "ft"
    assert trip.time > stall_requested
    # detected 30 ms after the last sample, plus the 1 ms poll and scheduling: under 50 ms
    assert 0.030 < trip.time - last_arrival < 0.050


def test_slow_consumer_gets_the_newest_sample_not_a_backlog():
    with FakeRdtServer(rate_hz=7000) as server:
        with client_for(server, queue_length=256) as ft:
            ft.start()
            assert wait_until(lambda: ft.stats().received >= 100)
            ages, behind = [], []
            for _ in range(4):  # a consumer that reads every 100 ms
                time.sleep(0.1)
                newest = ft.latest()
                ages.append(time.monotonic() - newest.t_arrival[0])
                behind.append(server.sequence - int(newest.rdt_sequence[0]))
            block = ft.drain()
            stats = ft.stats()
    # the newest sample is fresh: the fake sends in ~1 ms bursts; 10 ms leaves room for a
    # loaded 2-core machine (a backlog would be 100 ms per read here, seconds in a long run)
    assert max(ages) < 0.010  # s
    assert max(behind) < 100  # records (7 kHz x 1 s = 7000)
    assert len(block) == 256  # the bounded queue keeps only the newest 256
    assert stats.queue_dropped > 1000  # the rest were dropped, and counted
    np.testing.assert_array_equal(np.diff(block.rdt_sequence.astype(np.int64)), 1)
    assert block.wrench.mean(axis=0).shape == (6,)  # an averaged block for a decimated output


def test_saturation_status_trips_the_watchdog():
    with FakeRdtServer(rate_hz=2000) as server:
        with client_for(server) as ft:
            ft.start()
            wd = Watchdog(WatchdogConfig(), sources=["ft"])
            assert wait_until(lambda: ft.stats().received >= 20)
            assert wd.note_ft_status(ft.drain().status) is None
            server.status = 0x80020000  # any nonzero bit: error / saturated gauge
            t_set = time.monotonic()
            deadline = t_set + 1.0
            while wd.tripped is None and time.monotonic() < deadline:
                time.sleep(0.001)
                wd.note_ft_status(ft.drain().status)
    assert wd.tripped.reason is Fault.FT_STATUS
    assert "0x80020000" in wd.tripped.detail
    assert wd.tripped.time - t_set < 0.050
