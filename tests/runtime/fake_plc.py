"""A fake rig PLC on pyads' own in-process ADS test server (``AdvancedHandler``), on loopback.

The variables are created with the rig file's names and PLC types; :meth:`FakePlc.write_samples`
does what the PLC task would: sample ``k`` into slot ``k % buffer_length``, then the counter
``k + 1`` (which fires the device notification, if one is registered).
"""

from __future__ import annotations

import socket
import struct
import time

import numpy as np
from pyads import constants
from pyads.testserver import AdsTestServer, AdvancedHandler, PLCVariable

from ccrobot.runtime.ads import AdsConfig, AdsVariables

VARIABLES = AdsVariables(
    sample_counter="GVL_Host.nSampleCounter",
    gauge_counts="GVL_Host.aGaugeCounts",
    gauge_status="GVL_Host.aGaugeStatus",
    encoder_travel="GVL_Host.aEncoderTravel",
    setpoints="GVL_Host.aSetpoints",
    heartbeat="GVL_Host.nHostHeartbeat",
    safe_state="GVL_Host.bSafeState",
)


class HangingHandler(AdvancedHandler):
    """``AdvancedHandler`` that can stop answering (a PLC whose ADS server hangs)."""

    hang = False

    def handle_request(self, request):
        deadline = time.monotonic() + 2.0
        while self.hang and time.monotonic() < deadline:
            time.sleep(0.002)
        return super().handle_request(request)


class _Server(AdsTestServer):
    """The test server, quiet when it is closed before its thread got to ``listen``."""

    closed = False

    def close(self):
        self.closed = True
        super().close()

    def run(self):
        try:
            super().run()
        except (OSError, ValueError):  # ValueError: select() on the closed socket (fd -1)
            if not self.closed:  # a real failure, not the socket closed by close()
                raise


class FakePlc:
    """The test server with the rig's variables; use as a context manager."""

    def __init__(self, buffer_length=16, n_gauges=8, n_axes=4, gauge_counts_size=None):
        self.L, self.G, self.A = buffer_length, n_gauges, n_axes
        self.handler = HangingHandler()
        self.server = _Server(handler=self.handler, ip_address="127.0.0.1", port=0, logging=False)
        self.port = self.server.server.getsockname()[1]
        v = VARIABLES
        n_counts = gauge_counts_size or self.L * self.G
        self._add(v.sample_counter, struct.pack("<I", 0), constants.ADST_UINT32, "UDINT")
        self._add(
            v.gauge_counts,
            bytes(2 * n_counts),
            constants.ADST_INT16,
            f"ARRAY [0..{n_counts - 1}] OF INT",
        )
        self._add(
            v.gauge_status,
            bytes(2 * self.L * self.G),
            constants.ADST_UINT16,
            f"ARRAY [0..{self.L * self.G - 1}] OF UINT",
        )
        self._add(
            v.encoder_travel,
            bytes(8 * self.L * self.A),
            constants.ADST_REAL64,
            f"ARRAY [0..{self.L * self.A - 1}] OF LREAL",
        )
        self._add(
            v.setpoints,
            bytes(8 * self.A),
            constants.ADST_REAL64,
            f"ARRAY [0..{self.A - 1}] OF LREAL",
        )
        self._add(v.heartbeat, struct.pack("<I", 0), constants.ADST_UINT32, "UDINT")
        self._add(v.safe_state, b"\x00", constants.ADST_BIT, "BOOL")
        self.written = 0  # samples written so far

    def _add(self, name, value, ads_type, symbol_type):
        self.handler.add_variable(PLCVariable(name, value, ads_type, symbol_type))

    def var(self, name):
        return self.handler.get_variable_by_name(name)

    def config(self, **kwargs):
        args = dict(
            ams_net_id="127.0.0.1.1.1",
            variables=VARIABLES,
            port=851,
            ip_address=f"127.0.0.1:{self.port}",
            timeout_s=0.020,
            buffer_length=self.L,
            n_gauges=self.G,
            n_axes=self.A,
            travel_unit="mm",
        )
        args.update(kwargs)
        return AdsConfig(**args)

    @staticmethod
    def sample_values(k, G=8, A=4):
        """Deterministic values of sample ``k``: counts, status, travel in mm."""
        counts = (100 * k + np.arange(G)) % 30000
        status = np.full(G, 0x8000 if k % 2 else 0, dtype=np.uint16)  # the TxPDO toggle
        travel_mm = 0.01 * k + np.arange(A)
        return counts.astype(np.int16), status, travel_mm

    def write_samples(self, n):
        v = VARIABLES
        counts = np.frombuffer(self.var(v.gauge_counts).value, dtype="<i2").copy()
        status = np.frombuffer(self.var(v.gauge_status).value, dtype="<u2").copy()
        travel = np.frombuffer(self.var(v.encoder_travel).value, dtype="<f8").copy()
        for _ in range(n):
            k = self.written
            c, s, x = self.sample_values(k, self.G, self.A)
            i = k % self.L
            counts[i * self.G : (i + 1) * self.G] = c
            status[i * self.G : (i + 1) * self.G] = s
            travel[i * self.A : (i + 1) * self.A] = x
            self.written += 1
        self.var(v.gauge_counts).write(counts.astype("<i2").tobytes())
        self.var(v.gauge_status).write(status.astype("<u2").tobytes())
        self.var(v.encoder_travel).write(travel.astype("<f8").tobytes())
        self.var(v.sample_counter).write(struct.pack("<I", self.written & 0xFFFFFFFF))

    def drop_link(self) -> float:
        """The ADS link drops now (a pulled cable, a PLC gone): every client connection's
        socket is shut down and the server stops listening (no reconnect). Returns the
        ``time.monotonic`` of the drop. (``server.close()`` would join each connection's
        thread first, which polls every 100 ms: the link would stay up for up to 0.1 s.)"""
        self.server.closed = True
        t = time.monotonic()
        for c in list(self.server.clients):
            try:
                c.client.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
        self.server.server.close()
        return t

    def __enter__(self):
        self.server.server.listen(5)  # listen before returning (the thread listens again later)
        self.server.start()
        return self

    def __exit__(self, *exc):
        self.handler.hang = False
        self.server.close()
