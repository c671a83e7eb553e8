"""ATI Net F/T over RDT (Raw Data Transfer) on UDP port 49152: packets, counts to SI, a client.

The host sends 8-byte requests; the sensor answers a streaming request with 36-byte records
(layouts in docs/runtime.md, "Net F/T RDT"). All fields are big-endian (network order).

* request: ``uint16 header = 0x1234``, ``uint16 command``, ``uint32 sample_count`` (0 = stream
  until told to stop). Commands: ``0x0000`` stop streaming, ``0x0002`` start real-time
  high-speed streaming, ``0x0042`` set software bias (zero the readings at the present load).
* record: ``uint32 rdt_sequence`` (one per packet sent), ``uint32 ft_sequence`` (one per
  internal sample), ``uint32 status`` (system status code; 0 = healthy, any bit set = an error
  or a saturated gauge), then ``int32 Fx, Fy, Fz, Tx, Ty, Tz`` in counts. Force in the
  sensor's configured unit is ``counts / counts_per_force`` (torque: ``counts_per_torque``).

:class:`NetFTClient` receives on a background thread into a bounded ring of samples: a slow
reader gets the newest sample (:meth:`NetFTClient.latest`) or every sample since its last
read (:meth:`NetFTClient.drain`, at most ``queue_length``; older ones are dropped and
counted), never a backlog of seconds.
"""

from __future__ import annotations

import math
import socket
import struct
import threading
import time
import urllib.request
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

#: UDP port of the RDT server on the sensor.
RDT_PORT = 49152
#: First field of every request.
RDT_REQUEST_HEADER = 0x1234
CMD_STOP_STREAMING = 0x0000
CMD_START_HIGH_SPEED_STREAMING = 0x0002
CMD_SET_SOFTWARE_BIAS = 0x0042

_REQUEST = struct.Struct(">HHI")
_RECORD = struct.Struct(">III6i")
#: Bytes per request and per record.
REQUEST_SIZE = _REQUEST.size  # 8
RECORD_SIZE = _RECORD.size  # 36

#: SI value of one sensor force / torque unit, keyed by the strings of ``scfgfu`` / ``scfgtu``.
FORCE_UNITS_N = {"N": 1.0, "kN": 1e3, "lbf": 4.4482216152605, "kgf": 9.80665}
TORQUE_UNITS_NM = {
    "Nm": 1.0,
    "N-m": 1.0,
    "Nmm": 1e-3,
    "N-mm": 1e-3,
    "kNm": 1e3,
    "lbfin": 0.1129848290276167,
    "lbf-in": 0.1129848290276167,
    "lbfft": 1.3558179483314004,
    "lbf-ft": 1.3558179483314004,
}


def request_bytes(command: int, sample_count: int = 0) -> bytes:
    """The 8-byte RDT request ``0x1234, command, sample_count`` (big-endian).

    Examples
    --------
    >>> request_bytes(CMD_START_HIGH_SPEED_STREAMING).hex()
    '1234000200000000'
    """
    return _REQUEST.pack(RDT_REQUEST_HEADER, command, sample_count)


def parse_request(data: bytes) -> tuple[int, int]:
    """``(command, sample_count)`` of an RDT request; ``ValueError`` if it is not one."""
    if len(data) != REQUEST_SIZE:
        raise ValueError(f"RDT request has {len(data)} bytes, must be {REQUEST_SIZE}")
    header, command, count = _REQUEST.unpack(data)
    if header != RDT_REQUEST_HEADER:
        raise ValueError(f"RDT request header is {header:#06x}, must be {RDT_REQUEST_HEADER:#06x}")
    return command, count


def record_bytes(rdt_sequence: int, ft_sequence: int, status: int, counts) -> bytes:
    """One 36-byte RDT record; ``counts`` are the six int32 values ``Fx Fy Fz Tx Ty Tz``.

    Examples
    --------
    >>> rec = record_bytes(1, 7, 0, [1, 2, 3, 4, 5, -1])
    >>> len(rec), parse_record(rec)
    (36, (1, 7, 0, (1, 2, 3, 4, 5, -1)))
    """
    return _RECORD.pack(
        rdt_sequence & 0xFFFFFFFF,
        ft_sequence & 0xFFFFFFFF,
        status & 0xFFFFFFFF,
        *(int(c) for c in counts),
    )


def parse_record(data: bytes, offset: int = 0) -> tuple[int, int, int, tuple[int, ...]]:
    """``(rdt_sequence, ft_sequence, status, counts)`` of the record at ``offset``."""
    fields = _RECORD.unpack_from(data, offset)
    return fields[0], fields[1], fields[2], fields[3:]


@dataclass(frozen=True)
class NetFTConfig:
    """Where the sensor is and how its counts scale.

    Parameters
    ----------
    host : str
        Sensor address (IPv4 or a name).
    port : int
        RDT port, 49152 on a real sensor.
    counts_per_force : float
        Counts per newton (the sensor's ``cfgcpf`` divided by its force unit in N; see
        :func:`counts_per_unit_from_xml`).
    counts_per_torque : float
        Counts per newton metre.
    queue_length : int
        Samples kept for :meth:`NetFTClient.drain`; older ones are dropped (counted). At
        7 kHz, 1024 samples are 0.15 s.
    receive_timeout_s : float
        How long the receive thread blocks in one ``recv`` before it checks for shutdown, s.
    """

    host: str
    port: int = RDT_PORT
    counts_per_force: float = 1e6
    counts_per_torque: float = 1e6
    queue_length: int = 1024
    receive_timeout_s: float = 0.005

    def __post_init__(self):
        if not isinstance(self.host, str) or not self.host:
            raise ValueError(f"host = {self.host!r}: must be a non-empty address")
        if not 0 < int(self.port) < 65536:
            raise ValueError(f"port = {self.port!r}: must be in 1..65535")
        for name in ("counts_per_force", "counts_per_torque"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(
                    f"{name} = {v!r}: must be a finite number > 0 (counts per SI unit)"
                )
        if not 1 <= int(self.queue_length) <= 10_000_000:
            raise ValueError(f"queue_length = {self.queue_length!r}: must be in 1..10000000")
        if not 0 < self.receive_timeout_s <= 1.0:
            raise ValueError(f"receive_timeout_s = {self.receive_timeout_s!r}: must be in (0, 1] s")

    @property
    def counts_per_unit(self) -> NDArray[np.float64]:
        """Divisors of the six counts, shape (6,): ``[cpf, cpf, cpf, cpt, cpt, cpt]``."""
        return np.array([self.counts_per_force] * 3 + [self.counts_per_torque] * 3)


def counts_per_unit_from_xml(text: str | bytes) -> tuple[float, float]:
    """Counts per N and per N m from the sensor's ``netftapi2.xml`` page.

    Reads ``cfgcpf`` / ``cfgcpt`` (counts per configured unit) and ``scfgfu`` / ``scfgtu``
    (the configured force and torque units) and converts to SI.

    Examples
    --------
    >>> xml = ("<netft><cfgcpf>1000000</cfgcpf><cfgcpt>1000</cfgcpt>"
    ...        "<scfgfu>N</scfgfu><scfgtu>Nmm</scfgtu></netft>")
    >>> counts_per_unit_from_xml(xml)
    (1000000.0, 1000000.0)
    """
    root = ET.fromstring(text)
    values = {}
    for tag in ("cfgcpf", "cfgcpt", "scfgfu", "scfgtu"):
        node = root.find(tag)
        if node is None or not (node.text or "").strip():
            raise ValueError(f"netftapi2.xml: missing <{tag}>")
        values[tag] = node.text.strip()
    force_unit, torque_unit = values["scfgfu"], values["scfgtu"]
    if force_unit not in FORCE_UNITS_N:
        raise ValueError(f"scfgfu = {force_unit!r}: allowed {sorted(FORCE_UNITS_N)}")
    if torque_unit not in TORQUE_UNITS_NM:
        raise ValueError(f"scfgtu = {torque_unit!r}: allowed {sorted(TORQUE_UNITS_NM)}")
    cpf, cpt = float(values["cfgcpf"]), float(values["cfgcpt"])
    if not (cpf > 0 and cpt > 0):
        raise ValueError(f"cfgcpf = {cpf}, cfgcpt = {cpt}: must be > 0")
    return cpf / FORCE_UNITS_N[force_unit], cpt / TORQUE_UNITS_NM[torque_unit]


def fetch_counts_per_unit(url: str, timeout_s: float = 1.0) -> tuple[float, float]:
    """:func:`counts_per_unit_from_xml` of the page at ``url`` (``http://<sensor>/netftapi2.xml``)."""
    with urllib.request.urlopen(url, timeout=timeout_s) as response:  # noqa: S310 (lab LAN)
        return counts_per_unit_from_xml(response.read())


@dataclass(frozen=True)
class FTBlock:
    """Consecutive F/T samples, oldest first (``n`` may be 0).

    Attributes
    ----------
    t_arrival : ndarray, shape (n,)
        Host clock when the packet arrived, s (the client's ``clock``, monotonic by default).
    rdt_sequence, ft_sequence : ndarray of uint32, shape (n,)
        The sensor's packet and sample counters.
    status : ndarray of uint32, shape (n,)
        System status code per sample; nonzero = error or saturation.
    wrench : ndarray, shape (n, 6)
        ``[Fx, Fy, Fz, Tx, Ty, Tz]`` in the sensor frame, N and N m. Average it
        (``wrench.mean(axis=0)``) for a decimated output.
    """

    t_arrival: NDArray[np.float64]
    rdt_sequence: NDArray[np.uint32]
    ft_sequence: NDArray[np.uint32]
    status: NDArray[np.uint32]
    wrench: NDArray[np.float64]

    def __len__(self) -> int:
        return int(self.t_arrival.shape[0])


@dataclass(frozen=True)
class RdtStats:
    """Packet accounting of one client since :meth:`NetFTClient.start`.

    Attributes
    ----------
    received : int
        Records that arrived (including late and duplicate ones).
    delivered : int
        Records put in the queue (in sequence order).
    lost : int
        Sequence numbers never seen: gaps in ``rdt_sequence`` minus late arrivals that filled them.
    reordered : int
        Records that arrived after a newer one; not delivered (the queue stays in order).
    duplicates : int
        Records whose sequence number was the newest already seen.
    queue_dropped : int
        Delivered records overwritten before a :meth:`NetFTClient.drain` took them.
    malformed : int
        Datagrams whose length is not a multiple of 36 bytes.
    expected : int
        Sequence numbers spanned, ``newest - first + 1``.
    """

    received: int
    delivered: int
    lost: int
    reordered: int
    duplicates: int
    queue_dropped: int
    malformed: int
    expected: int

    @property
    def loss_rate(self) -> float:
        """``lost / expected`` (0 before any record)."""
        return self.lost / self.expected if self.expected else 0.0


class NetFTClient:
    """RDT client: commands, a receive thread, a bounded in-order sample ring.

    Use as a context manager (the socket and the thread are closed on exit)::

        with NetFTClient(NetFTConfig("192.168.1.1", counts_per_force=1e6)) as ft:
            ft.start()
            block = ft.drain()      # every sample since the last drain, oldest first
            newest = ft.latest()    # or just the newest one

    Parameters
    ----------
    config : NetFTConfig
    clock : callable, optional
        Time source for arrival stamps, s; ``time.monotonic`` by default (use the same clock
        for the :class:`~ccrobot.runtime.watchdog.Watchdog`).
    """

    def __init__(self, config: NetFTConfig, clock: Callable[[], float] = time.monotonic):
        self.config = config
        self._clock = clock
        self._divisor = config.counts_per_unit
        n = int(config.queue_length)
        self._t = np.zeros(n)
        self._rdt = np.zeros(n, dtype=np.uint32)
        self._ftseq = np.zeros(n, dtype=np.uint32)
        self._status = np.zeros(n, dtype=np.uint32)
        self._counts = np.zeros((n, 6), dtype=np.int64)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._sock: socket.socket | None = None
        self._reset_counters()

    def _reset_counters(self) -> None:
        self._written = 0  # records ever written to the ring
        self._read = 0  # ring position the next drain starts from
        self._first: int | None = None
        self._newest = 0
        self._received = self._lost = self._reordered = self._duplicates = 0
        self._queue_dropped = self._malformed = 0

    # -- life cycle --------------------------------------------------------------------------
    def open(self) -> NetFTClient:
        """Create the UDP socket and start the receive thread (no request sent yet)."""
        if self._sock is not None:
            return self
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
            sock.connect((self.config.host, int(self.config.port)))
            sock.settimeout(self.config.receive_timeout_s)
        except OSError:
            sock.close()
            raise
        self._sock = sock
        self._stop.clear()
        self._thread = threading.Thread(target=self._receive_loop, name="netft-rdt", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        """Send stop (best effort), end the thread, close the socket."""
        if self._sock is None:
            return
        try:
            self._sock.send(request_bytes(CMD_STOP_STREAMING))
        except OSError:
            pass
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._sock.close()
        self._sock = None
        self._thread = None

    def __enter__(self) -> NetFTClient:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    # -- commands ----------------------------------------------------------------------------
    def _send(self, command: int, sample_count: int = 0) -> None:
        if self._sock is None:
            raise RuntimeError(
                "NetFTClient is not open: use it as a context manager or call open()"
            )
        self._sock.send(request_bytes(command, sample_count))

    def start(self, sample_count: int = 0) -> None:
        """Request real-time high-speed streaming (``0x0002``); clears the queue and counters.

        Parameters
        ----------
        sample_count : int
            Records to send, 0 = until :meth:`stop`.
        """
        with self._lock:
            self._reset_counters()
        self._send(CMD_START_HIGH_SPEED_STREAMING, sample_count)

    def stop(self) -> None:
        """Request the sensor to stop streaming (``0x0000``)."""
        self._send(CMD_STOP_STREAMING)

    def bias(self) -> None:
        """Set the sensor's software bias (``0x0042``): readings are zero at the present load."""
        self._send(CMD_SET_SOFTWARE_BIAS)

    # -- receive thread ----------------------------------------------------------------------
    def _receive_loop(self) -> None:
        sock = self._sock
        buf = bytearray(RECORD_SIZE * 40)
        view = memoryview(buf)
        while not self._stop.is_set():
            try:
                nbytes = sock.recv_into(buf)
            except TimeoutError:
                continue
            except OSError:  # socket closed, or ICMP port unreachable from a dead sensor
                if self._stop.is_set():
                    return
                time.sleep(self.config.receive_timeout_s)
                continue
            t = self._clock()
            if nbytes == 0 or nbytes % RECORD_SIZE:
                with self._lock:
                    self._malformed += 1
                continue
            with self._lock:
                for offset in range(0, nbytes, RECORD_SIZE):
                    self._accept(t, _RECORD.unpack_from(view, offset))

    def _accept(self, t: float, fields: tuple) -> None:
        """Sequence bookkeeping and ring write for one record (caller holds the lock)."""
        seq = fields[0]
        self._received += 1
        if self._first is None:
            self._first = self._newest = seq
        else:
            step = (seq - self._newest) & 0xFFFFFFFF
            if step == 0:
                self._duplicates += 1
                return
            if step >= 0x80000000:  # older than the newest: arrived late
                self._reordered += 1
                self._lost = max(self._lost - 1, 0)
                return
            self._lost += step - 1
            self._newest = seq
        n = self._t.shape[0]
        i = self._written % n
        self._t[i] = t
        self._rdt[i], self._ftseq[i], self._status[i] = fields[0], fields[1], fields[2]
        self._counts[i] = fields[3:]
        self._written += 1
        if self._written - self._read > n:
            self._queue_dropped += self._written - self._read - n
            self._read = self._written - n

    # -- consumer side -----------------------------------------------------------------------
    def _block(self, start: int, stop: int) -> FTBlock:
        n = self._t.shape[0]
        idx = np.arange(start, stop) % n
        return FTBlock(
            t_arrival=self._t[idx],
            rdt_sequence=self._rdt[idx],
            ft_sequence=self._ftseq[idx],
            status=self._status[idx],
            wrench=self._counts[idx] / self._divisor,
        )

    def drain(self) -> FTBlock:
        """Every sample delivered since the previous drain (at most ``queue_length``), oldest first."""
        with self._lock:
            block = self._block(self._read, self._written)
            self._read = self._written
        return block

    def latest(self) -> FTBlock | None:
        """The newest sample as a one-sample block (``None`` before the first); leaves the queue."""
        with self._lock:
            if self._written == 0:
                return None
            return self._block(self._written - 1, self._written)

    def stats(self) -> RdtStats:
        """Packet accounting since :meth:`start` (a consistent snapshot)."""
        with self._lock:
            expected = 0 if self._first is None else ((self._newest - self._first) & 0xFFFFFFFF) + 1
            return RdtStats(
                received=self._received,
                delivered=self._written,
                lost=self._lost,
                reordered=self._reordered,
                duplicates=self._duplicates,
                queue_dropped=self._queue_dropped,
                malformed=self._malformed,
                expected=expected,
            )
