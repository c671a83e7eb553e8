"""TwinCAT ADS backend (pyads): block reads of the PLC's sample ring, setpoints, heartbeat, safe state.

The PLC side (the rig's TwinCAT project) keeps a ring of ``buffer_length`` samples and a
counter (layout in docs/runtime.md, "ADS variables"):

* sample number ``k`` (0, 1, 2, ...) goes into slot ``k % buffer_length`` of the gauge-count,
  gauge-status and encoder-travel arrays (slot-major: slot ``i`` holds elements
  ``i*n .. i*n+n-1``); after writing it the PLC sets ``sample_counter = k + 1`` (UDINT).
* the host takes every new sample with **one** sum read (``read_list_by_name``: counter and the
  three arrays in one ADS request, ~1 ms on a real link; never per-sample polling), optionally
  woken by a device notification on the counter (:meth:`AdsBackend.subscribe`).
* the host writes the capstan setpoints and its heartbeat (UDINT, +1 per write) in one sum
  write, and the safe-state flag (BOOL) on its own; the PLC watches the heartbeat and holds
  the setpoints when it stops or the flag is set.

Only the newest ``buffer_length - 1`` samples of a read are used: the oldest slot may be being
rewritten by the PLC while the request is served; samples older than that are counted as lost.

``pyads`` is imported when a backend is opened, not when this module is imported.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: SI value of one PLC travel unit (``travel_unit`` in the rig file).
TRAVEL_UNITS_M = {"m": 1.0, "mm": 1e-3, "um": 1e-6}


class AdsCommunicationError(RuntimeError):
    """An ADS request failed (timeout, refused connection, ADS error code).

    Attributes
    ----------
    code : int or None
        The ADS error code (1861 = timeout elapsed), when pyads gave one.
    time : float
        Backend clock when the failure was seen, s.
    """

    def __init__(self, message: str, code: int | None, t: float):
        super().__init__(message)
        self.code = code
        self.time = t


@dataclass(frozen=True)
class AdsVariables:
    """PLC symbol names (``[ads.variables]`` in the rig file). Types are the PLC's.

    Parameters
    ----------
    sample_counter : str
        ``UDINT``: samples written so far (``k + 1`` after sample ``k``).
    gauge_counts : str
        ``ARRAY OF INT``, ``buffer_length * n_gauges`` elements: EL3164 process values.
    gauge_status : str
        ``ARRAY OF UINT``, same size: EL3164 status words.
    encoder_travel : str
        ``ARRAY OF LREAL``, ``buffer_length * n_axes`` elements: capstan travel, ``travel_unit``.
    setpoints : str
        ``ARRAY OF LREAL``, ``n_axes`` elements: capstan travel setpoints, ``travel_unit``.
    heartbeat : str
        ``UDINT`` the host increments with every setpoint write and :meth:`AdsBackend.beat`.
    safe_state : str
        ``BOOL`` the host sets when its watchdog trips.
    """

    sample_counter: str
    gauge_counts: str
    gauge_status: str
    encoder_travel: str
    setpoints: str
    heartbeat: str
    safe_state: str

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, str) or not v.strip():
                raise ValueError(f"variables.{f.name} = {v!r}: must be a PLC symbol name")


@dataclass(frozen=True)
class AdsConfig:
    """Where the PLC is and how its sample ring is laid out (``[ads]`` in the rig file).

    Parameters
    ----------
    ams_net_id : str
        AMS Net ID of the PLC, six dotted bytes (``"5.80.201.232.1.1"``).
    variables : AdsVariables
    port : int
        AMS port of the PLC runtime (851 for the first TwinCAT 3 PLC).
    ip_address : str or None
        Host of the PLC (``"host"`` or ``"host:port"``); ``None``: the first four bytes of the
        Net ID.
    timeout_s : float
        ADS request timeout, s: a PLC that does not answer is noticed after this long.
    buffer_length : int
        Slots in the PLC's sample ring (>= 2).
    n_gauges, n_axes : int
        Gauge channels per sample (8: two EL3164) and capstan axes (4).
    sample_period_s : float
        The PLC's sampling period, s; used to date the samples of a block.
    travel_unit : str
        Unit of the PLC's travel and setpoint variables: ``"m"``, ``"mm"`` or ``"um"``.
    """

    ams_net_id: str
    variables: AdsVariables
    port: int = 851
    ip_address: str | None = None
    timeout_s: float = 0.020
    buffer_length: int = 64
    n_gauges: int = 8
    n_axes: int = 4
    sample_period_s: float = 0.001
    travel_unit: str = "mm"

    def __post_init__(self):
        parts = str(self.ams_net_id).split(".")
        if len(parts) != 6 or not all(p.isdigit() and int(p) < 256 for p in parts):
            raise ValueError(f"ams_net_id = {self.ams_net_id!r}: must be six dotted bytes 0..255")
        if not isinstance(self.variables, AdsVariables):
            raise ValueError(f"variables = {self.variables!r}: must be an AdsVariables")
        if not 1 <= int(self.port) <= 65535:
            raise ValueError(f"port = {self.port!r}: must be in 1..65535")
        if not (math.isfinite(self.timeout_s) and 0.001 <= self.timeout_s <= 10.0):
            raise ValueError(f"timeout_s = {self.timeout_s!r}: must be in [0.001, 10] s")
        if not 2 <= int(self.buffer_length) <= 100_000:
            raise ValueError(f"buffer_length = {self.buffer_length!r}: must be in 2..100000")
        for name in ("n_gauges", "n_axes"):
            if not 1 <= int(getattr(self, name)) <= 64:
                raise ValueError(f"{name} = {getattr(self, name)!r}: must be in 1..64")
        if not (math.isfinite(self.sample_period_s) and 1e-6 <= self.sample_period_s <= 1.0):
            raise ValueError(f"sample_period_s = {self.sample_period_s!r}: must be in [1e-6, 1] s")
        if self.travel_unit not in TRAVEL_UNITS_M:
            raise ValueError(
                f"travel_unit = {self.travel_unit!r}: allowed {sorted(TRAVEL_UNITS_M)}"
            )


@dataclass(frozen=True)
class AdsBlock:
    """The samples one sum read brought, oldest first (``n`` may be 0).

    Attributes
    ----------
    sample_number : ndarray of int64, shape (n,)
        The PLC's sample numbers ``k`` (unwrapped past 2**32).
    t_read : float
        Backend clock when the read returned, s.
    t_sample : ndarray, shape (n,)
        Estimated sampling times, ``t_read - (newest - k) * sample_period_s``, s.
    gauge_counts : ndarray of int16, shape (n, n_gauges)
    gauge_status : ndarray of uint16, shape (n, n_gauges)
    encoder_travel : ndarray, shape (n, n_axes)
        Capstan travel, m.
    lost : int
        Samples written by the PLC since the previous read that the ring no longer held.
    """

    sample_number: NDArray[np.int64]
    t_read: float
    t_sample: NDArray[np.float64]
    gauge_counts: NDArray[np.int16]
    gauge_status: NDArray[np.uint16]
    encoder_travel: NDArray[np.float64]
    lost: int

    def __len__(self) -> int:
        return int(self.sample_number.shape[0])


class AdsBackend:
    """One ADS connection to the rig's PLC.

    Parameters
    ----------
    config : AdsConfig
    clock : callable
        Time source, s (``time.monotonic``; share it with the watchdog).

    Notes
    -----
    Every request that fails raises :class:`AdsCommunicationError`; :attr:`last_answer_time`
    is the clock at the last request that succeeded. Feed both to
    :meth:`ccrobot.runtime.watchdog.Watchdog.note_plc_answer`.
    """

    def __init__(self, config: AdsConfig, clock: Callable[[], float] = time.monotonic):
        self.config = config
        self._clock = clock
        self._plc = None
        self._pyads = None
        self._counter_total: int | None = None  # unwrapped sample counter at the last read
        self._heartbeat = 0
        self._notification = None
        self._wake = threading.Event()
        self.last_answer_time: float | None = None
        self.notifications = 0  #: counter notifications received
        self._scale = TRAVEL_UNITS_M[config.travel_unit]

    # -- life cycle --------------------------------------------------------------------------
    def open(self) -> AdsBackend:
        """Connect (imports pyads) and set the request timeout."""
        if self._plc is not None:
            return self
        try:
            import pyads
        except ImportError as exc:  # pragma: no cover - depends on the install
            raise ImportError(
                "the ADS backend needs pyads: pip install 'ccrobot[hardware]'"
            ) from exc
        self._pyads = pyads
        plc = pyads.Connection(
            self.config.ams_net_id, int(self.config.port), self.config.ip_address
        )
        self._call(plc.open)
        self._plc = plc
        self._call(plc.set_timeout, max(1, round(self.config.timeout_s * 1e3)))
        return self

    def close(self) -> None:
        """Remove the notification (best effort) and close the connection."""
        if self._plc is None:
            return
        if self._notification is not None:
            try:
                self._plc.del_device_notification(*self._notification)
            except self._pyads.ADSError:
                pass
            self._notification = None
        try:
            self._plc.close()
        finally:
            self._plc = None

    def __enter__(self) -> AdsBackend:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def _call(self, fn, *args):
        """Run one pyads request; failures become :class:`AdsCommunicationError`."""
        try:
            result = fn(*args)
        except self._pyads.ADSError as exc:
            raise AdsCommunicationError(
                f"ADS request failed: {exc}", getattr(exc, "err_code", None), self._clock()
            ) from exc
        except OSError as exc:
            raise AdsCommunicationError(
                f"ADS connection failed: {exc}", None, self._clock()
            ) from exc
        self.last_answer_time = self._clock()
        return result

    def _connection(self):
        if self._plc is None:
            raise RuntimeError("AdsBackend is not open: use it as a context manager or call open()")
        return self._plc

    # -- samples -----------------------------------------------------------------------------
    def read_block(self) -> AdsBlock:
        """Every sample the PLC wrote since the previous call, by one sum read.

        The first call returns the newest ``buffer_length - 1`` samples (or fewer, if the PLC
        has written fewer) and counts none as lost.
        """
        plc = self._connection()
        v = self.config.variables
        names = [v.sample_counter, v.gauge_counts, v.gauge_status, v.encoder_travel]
        values = self._call(plc.read_list_by_name, names)
        t = self._clock()
        for name in names:
            if isinstance(values[name], str):  # pyads puts the ADS error text per variable
                raise AdsCommunicationError(f"sum read of {name}: {values[name]}", None, t)
        counter = int(values[v.sample_counter])
        L, G, A = self.config.buffer_length, self.config.n_gauges, self.config.n_axes
        counts = self._array(values, v.gauge_counts, L * G, np.int16).reshape(L, G)
        status = self._array(values, v.gauge_status, L * G, np.uint16).reshape(L, G)
        travel = self._array(values, v.encoder_travel, L * A, np.float64).reshape(L, A)

        if self._counter_total is None:
            total, new, lost = counter, min(counter, L - 1), 0
        else:
            total = self._counter_total + ((counter - self._counter_total) & 0xFFFFFFFF)
            new = total - self._counter_total
            lost = max(new - (L - 1), 0)
            new -= lost
        self._counter_total = total
        k = np.arange(total - new, total, dtype=np.int64)
        slot = k % L
        return AdsBlock(
            sample_number=k,
            t_read=t,
            t_sample=t - (total - 1 - k) * self.config.sample_period_s,
            gauge_counts=counts[slot],
            gauge_status=status[slot],
            encoder_travel=travel[slot] * self._scale,
            lost=int(lost),
        )

    @staticmethod
    def _array(values: dict, name: str, size: int, dtype) -> np.ndarray:
        a = np.asarray(values[name])
        if a.size != size:
            raise ValueError(
                f"PLC variable {name} has {a.size} elements; the rig file's "
                f"buffer layout needs {size}"
            )
        return a.astype(dtype)

    def subscribe(self) -> None:
        """Ask the PLC to notify each change of ``sample_counter``; see :meth:`wait_for_samples`.

        The notification is registered on the symbol's index group and offset (as read from
        the PLC's symbol table), which TwinCAT and pyads' test server both serve.
        """
        plc = self._connection()
        if self._notification is not None:
            return
        pyads = self._pyads
        symbol = self._call(plc.get_symbol, self.config.variables.sample_counter)
        attr = pyads.NotificationAttrib(
            4,
            pyads.ADSTRANS_SERVERONCHA,
            max_delay=0.0,
            cycle_time=self.config.sample_period_s * 1e3,
        )
        self._notification = self._call(
            plc.add_device_notification,
            (symbol.index_group, symbol.index_offset),
            attr,
            self._on_counter,
        )

    def _on_counter(self, notification, _name) -> None:  # runs on the ADS receive thread
        self.notifications += 1
        self._wake.set()

    def wait_for_samples(self, timeout_s: float) -> bool:
        """Block until a counter notification arrived (since the last call) or ``timeout_s``."""
        woke = self._wake.wait(timeout_s)
        self._wake.clear()
        return woke

    # -- host -> PLC -------------------------------------------------------------------------
    def write_setpoints(self, travel: ArrayLike) -> int:
        """Write capstan travel setpoints (shape (n_axes,), m) and the next heartbeat, one request.

        Returns the heartbeat value written.
        """
        x = np.asarray(travel, dtype=float)
        if x.shape != (self.config.n_axes,) or not np.all(np.isfinite(x)):
            raise ValueError(
                f"setpoints have shape {x.shape}: must be ({self.config.n_axes},) finite metres"
            )
        plc = self._connection()
        beat = (self._heartbeat + 1) & 0xFFFFFFFF
        v = self.config.variables
        result = self._call(
            plc.write_list_by_name, {v.setpoints: (x / self._scale).tolist(), v.heartbeat: beat}
        )
        errors = {k: r for k, r in result.items() if r != "no error"}
        if errors:
            raise AdsCommunicationError(f"sum write failed: {errors}", None, self._clock())
        self._heartbeat = beat
        return beat

    def beat(self) -> int:
        """Increment and write the host heartbeat alone; returns the value written."""
        plc = self._connection()
        beat = (self._heartbeat + 1) & 0xFFFFFFFF
        self._call(
            plc.write_by_name, self.config.variables.heartbeat, beat, self._pyads.PLCTYPE_UDINT
        )
        self._heartbeat = beat
        return beat

    def write_safe_state(self, active: bool = True) -> None:
        """Set (or clear) the PLC's safe-state flag."""
        plc = self._connection()
        self._call(
            plc.write_by_name,
            self.config.variables.safe_state,
            bool(active),
            self._pyads.PLCTYPE_BOOL,
        )
