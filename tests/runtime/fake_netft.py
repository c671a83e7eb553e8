"""A fake ATI Net F/T RDT server on 127.0.0.1 (ephemeral UDP port) for the runtime tests.

It answers the documented 8-byte requests (start 0x0002, stop 0x0000, bias 0x0042) with
36-byte big-endian records, paced by a schedule (``rate_hz``), and injects faults: a loss
fraction (records skipped, their sequence numbers used up), reordering (every ``reorder_every``
-th pair of records swapped), a stall (no records for a while, then the stream resumes), and
a status word. The counts it sends are ``counts - bias_counts``, as a biased sensor would.
"""

from __future__ import annotations

import socket
import threading
import time

import numpy as np

from ccrobot.runtime.netft import (
    CMD_SET_SOFTWARE_BIAS,
    CMD_START_HIGH_SPEED_STREAMING,
    CMD_STOP_STREAMING,
    parse_request,
    record_bytes,
)


class FakeRdtServer:
    """Serve RDT records to whoever sent the last start request.

    Parameters
    ----------
    rate_hz : float
        Records per second.
    counts : sequence of 6 int
        Raw counts ``Fx Fy Fz Tx Ty Tz`` before bias; settable while running.
    loss_fraction : float
        Probability that a record is not sent (its ``rdt_sequence`` is still used up).
    reorder_every : int
        0: in order. k: every k-th record is sent after its successor.
    seed : int
        For the loss draws.
    """

    def __init__(
        self, rate_hz=1000.0, counts=(0, 0, 0, 0, 0, 0), loss_fraction=0.0, reorder_every=0, seed=0
    ):
        self.rate_hz = float(rate_hz)
        self.counts = np.asarray(counts, dtype=np.int64)
        self.bias_counts = np.zeros(6, dtype=np.int64)
        self.loss_fraction = float(loss_fraction)
        self.reorder_every = int(reorder_every)
        self.status = 0
        self.rng = np.random.default_rng(seed)
        self.sent = 0  # records put on the wire
        self.skipped_sequences: list[int] = []  # rdt_sequence of records dropped on purpose
        self.swapped = 0  # records sent after their successor (counted when sent)
        self.sequence = 0  # last rdt_sequence used
        self.commands: list[int] = []
        self.last_send_time = None  # time.monotonic() of the last record sent
        self._client = None
        self._remaining = 0
        self._stall_until = 0.0
        self._held = None  # a record waiting to be sent after its successor
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.001)
        self.address = self.sock.getsockname()
        self._thread = threading.Thread(target=self._run, name="fake-rdt", daemon=True)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(timeout=2.0)
        # requests already delivered to the socket (e.g. the stop that a client's close() sent
        # just before the server's block ended) are still taken, so `commands` holds them all
        self.sock.setblocking(False)
        while True:
            try:
                data, address = self.sock.recvfrom(64)
            except OSError:  # BlockingIOError: nothing left
                break
            try:
                self._handle(data, address)
            except ValueError:
                continue
        self.sock.close()

    @property
    def streaming(self) -> bool:
        return self._client is not None

    def stall(self, duration_s: float) -> None:
        """Send nothing for ``duration_s`` from now, then go on (the sequence continues)."""
        with self._lock:
            self._stall_until = time.monotonic() + duration_s

    def _record(self) -> bytes:
        self.sequence += 1
        c = self.counts - self.bias_counts
        return record_bytes(self.sequence, 16 * self.sequence, self.status, c)

    def _emit(self, client) -> None:
        record = self._record()
        if self.loss_fraction and self.rng.random() < self.loss_fraction:
            self.skipped_sequences.append(self.sequence)
            return
        if self.reorder_every and self._held is None and self.sequence % self.reorder_every == 0:
            self._held = record
            return
        self.sock.sendto(record, client)
        self.sent += 1
        if self._held is not None:
            self.sock.sendto(self._held, client)
            self._held = None
            self.sent += 1
            self.swapped += 1
        self.last_send_time = time.monotonic()

    def _handle(self, data: bytes, address) -> None:
        command, count = parse_request(data)
        self.commands.append(command)
        if command == CMD_START_HIGH_SPEED_STREAMING:
            self._client, self._remaining = address, count
            self._due_from = time.monotonic()
            self._due_sent = 0
        elif command == CMD_STOP_STREAMING:
            self._client = None
        elif command == CMD_SET_SOFTWARE_BIAS:
            self.bias_counts = self.counts.copy()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data, address = self.sock.recvfrom(64)
                self._handle(data, address)
            except TimeoutError:
                pass
            except (OSError, ValueError):
                continue
            client = self._client
            if client is None:
                continue
            now = time.monotonic()
            with self._lock:
                stalled = now < self._stall_until
            due = int((now - self._due_from) * self.rate_hz) - self._due_sent
            if stalled:
                self._due_sent += max(due, 0)  # a stalled sensor does not catch up
                continue
            for _ in range(min(due, 200)):
                self._emit(client)
                self._due_sent += 1
                if self._remaining:
                    self._remaining -= 1
                    if self._remaining == 0:
                        self._client = None
                        break
