"""Watchdogs of the live loop: pure logic, no I/O, the clock injected.

A :class:`Watchdog` is told what happened (``note_*`` methods: a sample arrived, packets were
counted, a status word was read, the PLC answered or did not, a loop iteration ended) and
trips on the first fault it sees. Event faults (loss, status bits, overrun) trip inside the
``note_*`` call; time faults (stale data, a silent PLC) trip in :meth:`Watchdog.check`, which
the loop calls every iteration. A trip is a :class:`SafeState` (reason, source, time, detail)
and latches until :meth:`Watchdog.reset`; what the safe state does at the rig (hold the
setpoints, raise the PLC flag, mark the estimate invalid) is the caller's.

All times are seconds on one monotonic clock (``time.monotonic`` unless injected), the same
clock that stamps the samples.
"""

from __future__ import annotations

import enum
import math
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ccrobot.sensing.el3164 import (
    COUNTS_FULL_SCALE,
    FLAG_ERROR,
    FLAG_INVALID_PDO,
    FLAG_NAMES,
    FLAG_NAN,
    FLAG_OVERRANGE,
    FLAG_SATURATED,
    FLAG_UNDERRANGE,
    STATUS_ERROR,
    STATUS_OVERRANGE,
    STATUS_TXPDO_STATE,
    STATUS_UNDERRANGE,
    flags_from_counts,
)

#: EL3164 sample flags that trip the watchdog by default (all but the toggle ``stale`` flag,
#: which the per-source stale-data check covers).
EL3164_FAULT_FLAGS = (
    FLAG_NAN | FLAG_SATURATED | FLAG_UNDERRANGE | FLAG_OVERRANGE | FLAG_ERROR | FLAG_INVALID_PDO
)


_STATUS_FLAGGED = STATUS_UNDERRANGE | STATUS_OVERRANGE | STATUS_ERROR | STATUS_TXPDO_STATE


def _el3164_clean(counts, status) -> bool:
    """True when :func:`flags_from_counts` (without the toggle check) would set no flag at
    all: every count finite and in [0, full scale), no range / error / PDO status bit. The
    loop's per-sample fast path (~5 us instead of ~45 us); False sends the samples to the
    full computation."""
    c = np.asarray(counts)
    if c.ndim != 2 or c.size == 0:
        return False
    lo, hi = c.min(), c.max()
    if not (lo >= 0 and hi < COUNTS_FULL_SCALE):  # NaN fails both comparisons
        return False
    if status is None:
        return True
    st = np.asarray(status)
    if st.shape != c.shape or st.dtype.kind not in "iu":
        return False
    return not (int(np.bitwise_or.reduce(st, axis=None)) & 0xFFFF & _STATUS_FLAGGED)


class Fault(enum.Enum):
    """Why the loop went to the safe state."""

    STALE_DATA = "stale_data"  #: no new sample from a source within ``stale_after_s``
    PACKET_LOSS = "packet_loss"  #: loss rate over the window, or one gap, above the limit
    FT_STATUS = "ft_status"  #: Net F/T status word nonzero (error or saturated gauge)
    EL3164_ERROR = "el3164_error"  #: gauge sample flagged (error bit, range, saturation, PDO)
    PLC_NOT_ANSWERING = "plc_not_answering"  #: an ADS request failed, or none answered in time
    LOOP_OVERRUN = "loop_overrun"  #: a host loop iteration, or a run of them, too long
    NON_FINITE = "non_finite"  #: a NaN or infinite value from a source (wrench, encoder)
    PLC_ERROR = "plc_error"  #: the PLC answered with its error bit set


@dataclass(frozen=True)
class SafeState:
    """One trip of the watchdog.

    Attributes
    ----------
    reason : Fault
    source : str
        Which input tripped it (``"ft"``, ``"gauges"``, ``"plc"``, ``"loop"``, ...).
    time : float
        Watchdog clock when the fault was detected, s.
    detail : str
        Human-readable numbers (age, rate, status word, flag names).
    """

    reason: Fault
    source: str
    time: float
    detail: str


def _check_range(name: str, value: float, lo: float, hi: float, unit: str = "") -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and lo <= value <= hi):
        raise ValueError(f"{name} = {value!r}: must be in [{lo}, {hi}]{unit}")


@dataclass(frozen=True)
class WatchdogConfig:
    """Thresholds of the watchdogs (SI).

    Parameters
    ----------
    stale_after_s : float
        A source is stale when its newest sample is older than this, s (default 30 ms).
    startup_grace_s : float
        Extra time a source has for its first sample after construction or reset, s; the
        loop-overrun checks start after it too (the first iterations of a run warm caches
        and page in code: counted as deadline misses, never a trip).
    max_loss_rate : float
        Trip when ``lost / (received + lost)`` over the last ``loss_window`` packets exceeds it.
    loss_window : int
        Packets in the sliding loss window; the rate is judged once the window is full. 350
        is 50 ms of a 7 kHz stream: a loss of twice ``max_loss_rate`` trips within ~25 ms.
    max_gap : int
        Trip at once when one report counts more than this many lost packets.
    plc_timeout_s : float
        Trip when the PLC's last answer is older than this, s (a failed request trips at once).
    loop_period_s : float
        The loop's period, s; an iteration longer than this is a deadline miss.
    max_consecutive_misses : int
        Trip after this many deadline misses in a row.
    max_iteration_s : float
        Trip when a single iteration's own work takes longer than this, s: its CPU time
        when the caller gives it (a slow stage), else its wall time.
    max_stall_s : float
        Trip when a single iteration takes longer than this in wall time, s (the host did
        not run the loop: on a shared machine the OS takes the CPU away for tens of ms, so
        this is on the scale of the PLC's heartbeat watch, not of the period).
    el3164_fault_flags : int
        Mask of ``ccrobot.sensing.el3164.FLAG_*`` that trip.
    """

    stale_after_s: float = 0.030
    startup_grace_s: float = 0.5
    max_loss_rate: float = 0.05
    loss_window: int = 350
    max_gap: int = 50
    plc_timeout_s: float = 0.030
    loop_period_s: float = 0.001
    max_consecutive_misses: int = 10
    max_iteration_s: float = 0.020
    el3164_fault_flags: int = EL3164_FAULT_FLAGS
    max_stall_s: float = 0.100

    def __post_init__(self):
        _check_range("stale_after_s", self.stale_after_s, 1e-4, 10.0, " s")
        _check_range("startup_grace_s", self.startup_grace_s, 0.0, 60.0, " s")
        _check_range("max_loss_rate", self.max_loss_rate, 0.0, 1.0)
        _check_range("loss_window", self.loss_window, 1, 10_000_000)
        _check_range("max_gap", self.max_gap, 1, 10_000_000)
        _check_range("plc_timeout_s", self.plc_timeout_s, 1e-4, 10.0, " s")
        _check_range("loop_period_s", self.loop_period_s, 1e-5, 10.0, " s")
        _check_range("max_consecutive_misses", self.max_consecutive_misses, 1, 1_000_000)
        _check_range("max_iteration_s", self.max_iteration_s, self.loop_period_s, 60.0, " s")
        _check_range("el3164_fault_flags", self.el3164_fault_flags, 0, 0xFF)
        _check_range("max_stall_s", self.max_stall_s, self.loop_period_s, 60.0, " s")


class Watchdog:
    """Latched fault detection over named sample sources, the PLC link and the host loop.

    Parameters
    ----------
    config : WatchdogConfig
    sources : iterable of str
        Sources checked for stale data (e.g. ``("ft", "gauges")``).
    watch_plc : bool
        Check the PLC link's answer age in :meth:`check`.
    clock : callable
        ``clock()`` is the present time, s; used only where a method's ``t`` is not given.

    Examples
    --------
    >>> now = [0.0]
    >>> wd = Watchdog(WatchdogConfig(startup_grace_s=0.0), sources=["ft"], clock=lambda: now[0])
    >>> wd.note_sample("ft", 0.0)
    >>> now[0] = 0.020; wd.check() is None
    True
    >>> now[0] = 0.031; wd.check().reason
    <Fault.STALE_DATA: 'stale_data'>
    >>> now[0] = 0.040; wd.note_sample("ft", 0.040); wd.tripped.time  # latched
    0.031
    """

    def __init__(
        self,
        config: WatchdogConfig | None = None,
        sources: Iterable[str] = (),
        watch_plc: bool = False,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.config = config or WatchdogConfig()
        self._clock = clock
        self._sources = tuple(sources)
        self._watch_plc = bool(watch_plc)
        self.events: list[SafeState] = []  #: every trip since construction, oldest first
        self.deadline_misses = 0  #: iterations longer than ``loop_period_s``, all time
        self.reset()

    def _now(self, t: float | None) -> float:
        return self._clock() if t is None else float(t)

    def reset(self, t: float | None = None) -> None:
        """Clear the latch and re-arm every check from time ``t`` (default: now)."""
        t = self._now(t)
        self.tripped: SafeState | None = None
        # a source that has never delivered counts from t + startup grace
        self._last_sample = {s: t + self.config.startup_grace_s for s in self._sources}
        self._has_sample = dict.fromkeys(self._sources, False)
        self._last_plc_answer = t + self.config.startup_grace_s
        self._loop_armed_at = t + self.config.startup_grace_s
        self._loss = {}
        self._misses = 0

    def _trip(self, reason: Fault, source: str, t: float, detail: str) -> SafeState:
        if self.tripped is None:
            self.tripped = SafeState(reason, source, t, detail)
            self.events.append(self.tripped)
        return self.tripped

    # -- inputs --------------------------------------------------------------------------
    def note_sample(self, source: str, t: float) -> None:
        """A new sample from ``source`` arrived at time ``t`` (its arrival stamp), s."""
        if source not in self._last_sample:
            raise ValueError(f"source = {source!r}: not watched; watched: {list(self._sources)}")
        self._last_sample[source] = max(
            self._last_sample[source] if self._has_sample[source] else -math.inf, float(t)
        )
        self._has_sample[source] = True

    def note_packets(
        self, source: str, received: int, lost: int, t: float | None = None
    ) -> SafeState | None:
        """``received`` packets arrived and ``lost`` went missing since the previous report."""
        received, lost = int(received), int(lost)
        if received < 0 or lost < 0:
            raise ValueError(f"received = {received}, lost = {lost}: must be >= 0")
        t = self._now(t)
        if lost > self.config.max_gap:
            return self._trip(
                Fault.PACKET_LOSS,
                source,
                t,
                f"gap of {lost} packets > max_gap {self.config.max_gap}",
            )
        # the window and its running sums [packets, lost]: O(1) per report
        window, sums = self._loss.setdefault(source, (deque(), [0, 0]))
        window.append((received, lost))
        sums[0] += received + lost
        sums[1] += lost
        while window and sums[0] - sum(window[0]) >= self.config.loss_window:
            r0, k0 = window.popleft()
            sums[0] -= r0 + k0
            sums[1] -= k0
        total = sums[0]
        if total >= self.config.loss_window:
            n_lost = sums[1]
            rate = n_lost / total
            if rate > self.config.max_loss_rate:
                return self._trip(
                    Fault.PACKET_LOSS,
                    source,
                    t,
                    f"loss rate {rate:.3f} over {total} packets > {self.config.max_loss_rate}",
                )
        return self.tripped

    def note_ft_status(
        self, status: ArrayLike, t: float | None = None, source: str = "ft"
    ) -> SafeState | None:
        """Net F/T status words of new samples, any shape; any nonzero word trips."""
        if type(status) is tuple and not any(status):
            return self.tripped  # the loop's one word per sample, healthy: no numpy
        s = np.asarray(status, dtype=np.uint64).ravel()
        bad = np.flatnonzero(s)
        if bad.size:
            return self._trip(
                Fault.FT_STATUS,
                source,
                self._now(t),
                f"status word {int(s[bad[0]]):#010x} in {bad.size} sample(s)",
            )
        return self.tripped

    def note_el3164(
        self,
        counts: ArrayLike,
        status: ArrayLike | None = None,
        t: float | None = None,
        source: str = "gauges",
    ) -> SafeState | None:
        """EL3164 counts and status words of new samples, shape (n_samples, n_channels).

        Uses :func:`ccrobot.sensing.el3164.flags_from_counts` (without the toggle check);
        trips when a flag in ``config.el3164_fault_flags`` is set.
        """
        if _el3164_clean(counts, status):
            return self.tripped  # no flag can be set: skip the full flag computation
        flags = flags_from_counts(counts, status, check_toggle=False)
        bad = flags & self.config.el3164_fault_flags
        if np.any(bad):
            sample, channel = np.argwhere(bad)[0]
            value = int(bad[sample, channel])
            names = ",".join(n for bit, n in FLAG_NAMES.items() if value & bit)
            return self._trip(
                Fault.EL3164_ERROR,
                source,
                self._now(t),
                f"channel {int(channel)}: {names} ({int(np.count_nonzero(bad))} flagged value(s))",
            )
        return self.tripped

    def note_plc_answer(
        self, ok: bool, t: float | None = None, detail: str = ""
    ) -> SafeState | None:
        """An ADS request answered (``ok``) or failed (timeout, refused, error code) at ``t``."""
        t = self._now(t)
        if ok:
            self._last_plc_answer = max(self._last_plc_answer, t)
            return self.tripped
        return self._trip(Fault.PLC_NOT_ANSWERING, "plc", t, detail or "ADS request failed")

    def note_values(self, source: str, values, t: float | None = None) -> SafeState | None:
        """New values of ``source`` (any shape, e.g. a wrench (6,) or capstan travel (4,));
        a NaN or infinite one trips at once (an unflagged NaN would reach the estimate)."""
        v = np.asarray(values, dtype=float)
        if math.isfinite(float(v.sum())):  # NaN or inf anywhere makes the sum non-finite
            return self.tripped
        bad = np.flatnonzero(~np.isfinite(v.ravel()))
        return self._trip(
            Fault.NON_FINITE,
            source,
            self._now(t),
            f"value {int(bad[0])} is {v.ravel()[bad[0]]} ({bad.size} non-finite of {v.size})",
        )

    def note_plc_error(self, t: float | None = None, detail: str = "") -> SafeState | None:
        """The PLC answered with its error bit set (trips at once)."""
        return self._trip(Fault.PLC_ERROR, "plc", self._now(t), detail or "PLC error bit set")

    def note_loop(self, start: float, end: float, cpu: float | None = None) -> SafeState | None:
        """A host loop iteration ran from ``start`` to ``end``, s, using ``cpu`` s of its
        thread's CPU time (None: not measured; the wall time is judged instead).

        The work (``cpu``, else the wall time) is judged against ``loop_period_s`` (a run of
        ``max_consecutive_misses``) and ``max_iteration_s``; the wall time against
        ``max_stall_s``. ``deadline_misses`` counts wall times over the period."""
        duration = float(end) - float(start)
        work = duration if cpu is None else float(cpu)
        if duration > self.config.loop_period_s:
            self.deadline_misses += 1
        if work > self.config.loop_period_s:
            self._misses += 1
        else:
            self._misses = 0
        if float(end) < self._loop_armed_at:
            self._misses = 0  # the start-up grace: counted, never a trip
            return self.tripped
        if work > self.config.max_iteration_s:
            what = "iteration took" if cpu is None else "iteration's work took"
            return self._trip(
                Fault.LOOP_OVERRUN,
                "loop",
                float(end),
                f"{what} {work * 1e3:.1f} ms > {self.config.max_iteration_s * 1e3:.1f} ms",
            )
        if duration > self.config.max_stall_s:
            return self._trip(
                Fault.LOOP_OVERRUN,
                "loop",
                float(end),
                f"iteration stalled {duration * 1e3:.1f} ms (wall) > "
                f"{self.config.max_stall_s * 1e3:.1f} ms",
            )
        if self._misses >= self.config.max_consecutive_misses:
            return self._trip(
                Fault.LOOP_OVERRUN,
                "loop",
                float(end),
                f"{self._misses} deadline misses in a row "
                f"(period {self.config.loop_period_s * 1e3:.2f} ms)",
            )
        return self.tripped

    # -- time-based checks -------------------------------------------------------------------
    def check(self, t: float | None = None) -> SafeState | None:
        """Stale sources and a silent PLC at time ``t``; returns the latched trip, if any."""
        t = self._now(t)
        for source in self._sources:
            age = t - self._last_sample[source]
            limit = self.config.stale_after_s
            if age > limit:
                what = "newest sample" if self._has_sample[source] else "no sample yet;"
                self._trip(
                    Fault.STALE_DATA,
                    source,
                    t,
                    f"{what} {age * 1e3:.1f} ms old > {limit * 1e3:.1f} ms",
                )
        if self._watch_plc:
            age = t - self._last_plc_answer
            if age > self.config.plc_timeout_s:
                self._trip(
                    Fault.PLC_NOT_ANSWERING,
                    "plc",
                    t,
                    f"no answer for {age * 1e3:.1f} ms > {self.config.plc_timeout_s * 1e3:.1f} ms",
                )
        return self.tripped
