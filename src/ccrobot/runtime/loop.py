"""The live loop: read, convert tensions, estimate, watch, publish, log.

One iteration per :class:`~ccrobot.runtime.backend.Reading`:

1. **read** - ``backend.read()`` (blocks until the next sample in real time);
2. **tensions** - :class:`~ccrobot.runtime.estimate.TensionStage` on the new gauge sample;
3. **estimate** - the pluggable :class:`~ccrobot.runtime.estimate.Estimator` (today: the
   shape from the tensions, warm-started);
4. **watch** - every watchdog input of the reading (sample stamps, packet loss, F/T status,
   EL3164 bits, the PLC's answer, the previous iteration's duration) and
   ``Watchdog.check``; the first trip puts the rig in the **safe state**: the backend
   writes it (PLC: hold setpoints + flag), the log records it with its reason, and every
   later estimate is published **invalid** (``reason = "safe state: <fault>"``) - never a
   silently stale one. The safe state latches until the loop ends (a restart is the
   operator's decision).
5. **publish** - each subscriber (e.g. the live view) gets the :class:`Estimate`;
6. **log** - new rows of each source and the setpoints written back; flushed on a period.

Statistics (:class:`LoopStats`): latency = host time from the reading being available to
the end of its iteration (p50 / p99 / max), deadline misses (iterations longer than the
period, real time only), frames, frames dropped by the backend, rates per source, safe-state
events.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from ccrobot.runtime.backend import Backend, Reading
from ccrobot.runtime.estimate import Estimate, Estimator, TensionStage
from ccrobot.runtime.log import SessionLog
from ccrobot.runtime.watchdog import SafeState, Watchdog, WatchdogConfig

__all__ = ["LoopStats", "run_loop"]


@dataclass
class LoopStats:
    """What a run of the loop measured (JSON via :meth:`as_dict`; ms at the edge).

    Attributes
    ----------
    frames : int
        Readings processed.
    frames_dropped : int
        Samples the backend skipped because the loop fell behind.
    duration_s : float
        Host wall time of the run, s.
    sim_time_s : float
        Backend time covered (first to last reading), s.
    rate_hz : float
        ``frames / duration_s``.
    latency_ms : ndarray
        Per-reading latency, ms (not in the JSON; percentiles are): host time from the
        reading being available (real time: the sample's due time; as fast as possible:
        the start of ``read``, so the simulated sensors count) to the end of its iteration.
    processing_ms : ndarray
        Per-reading host time from ``read`` returning to the end of the iteration, ms.
    deadline_misses : int
        Readings whose latency exceeded the period (real-time backends only). The
        watchdog's ``LOOP_OVERRUN`` judges the host work of each iteration instead (read
        returned -> iteration end), so that catching up after an OS stall is a miss but
        not a fault.
    rates_hz : dict
        New samples per source per second of backend time.
    safe_state_events : list of dict
        ``reason``, ``source``, ``time_s``, ``detail``, ``written`` (the backend accepted it).
    estimates_valid, estimates_invalid : int
    """

    frames: int = 0
    frames_dropped: int = 0
    duration_s: float = 0.0
    sim_time_s: float = 0.0
    latency_ms: np.ndarray = field(default_factory=lambda: np.zeros(0))
    processing_ms: np.ndarray = field(default_factory=lambda: np.zeros(0))
    deadline_misses: int = 0
    rates_hz: dict = field(default_factory=dict)
    safe_state_events: list = field(default_factory=list)
    estimates_valid: int = 0
    estimates_invalid: int = 0
    realtime: bool = False

    @property
    def rate_hz(self) -> float:
        return self.frames / self.duration_s if self.duration_s > 0 else 0.0

    def latency_percentile_ms(self, q: float) -> float:
        lat = self.latency_ms
        return float(np.percentile(lat, q)) if lat.size else math.nan

    def as_dict(self) -> dict:
        """The ``stats.json`` of ``ccrobot run`` (issue 12's keys first)."""
        lat = self.latency_ms
        return {
            "rate_hz": self.rate_hz,
            "latency_p50_ms": self.latency_percentile_ms(50),
            "latency_p99_ms": self.latency_percentile_ms(99),
            "latency_max_ms": float(lat.max()) if lat.size else math.nan,
            "processing_p50_ms": _pct(self.processing_ms, 50),
            "processing_p99_ms": _pct(self.processing_ms, 99),
            "deadline_misses": int(self.deadline_misses),
            "frames": int(self.frames),
            "frames_dropped": int(self.frames_dropped),
            "safe_state_events": list(self.safe_state_events),
            "duration_s": self.duration_s,
            "sim_time_s": self.sim_time_s,
            "x_real_time": self.sim_time_s / self.duration_s if self.duration_s > 0 else 0.0,
            "rates_hz": dict(self.rates_hz),
            "estimates_valid": int(self.estimates_valid),
            "estimates_invalid": int(self.estimates_invalid),
            "realtime": bool(self.realtime),
        }


def _pct(a: np.ndarray, q: float) -> float:
    return float(np.percentile(a, q)) if a.size else math.nan


def _fault_record(trip: SafeState, written: bool) -> dict:
    return {
        "reason": trip.reason.value,
        "source": trip.source,
        "time_s": trip.time,
        "detail": trip.detail,
        "written": bool(written),
    }


def run_loop(
    backend: Backend,
    tensions: TensionStage,
    estimator: Estimator,
    *,
    duration_s: float | None = None,
    max_frames: int | None = None,
    log: SessionLog | None = None,
    subscribers: tuple[Callable[[Estimate, LoopStats], None], ...] = (),
    watchdog: WatchdogConfig | None = None,
    period_s: float = 0.001,
    setpoints: Callable[[Reading], np.ndarray] | None = None,
    stop: Callable[[], bool] | None = None,
) -> LoopStats:
    """Run the loop until ``duration_s`` of backend time, ``max_frames``, the backend ends
    (replay) or ``stop()`` is true.

    Parameters
    ----------
    backend : Backend
        Opened by the caller (``with backend: run_loop(backend, ...)``).
    tensions : TensionStage
    estimator : Estimator
    duration_s : float, optional
        Backend time to run, s.
    max_frames : int, optional
    log : SessionLog, optional
        Rows and safe-state events go here; flushed on its period (closed by the caller).
    subscribers : callables ``f(estimate, stats)``
        Called with every estimate (keep them fast: the view decimates itself).
    watchdog : WatchdogConfig, optional
        Thresholds (default: issue 12's); ``loop_period_s`` is set to ``period_s``.
    period_s : float
        The loop's period, s (deadline of one iteration in real time).
    setpoints : callable, optional
        ``setpoints(reading)`` -> capstan travel (4,) [m] to write back each iteration
        (the sim backend's protocol, a planner); None writes nothing (a heartbeat-only
        rig keeps its setpoints).
    stop : callable, optional
        Polled every iteration; True ends the run (e.g. a signal handler's flag).
    """
    cfg = watchdog or WatchdogConfig()
    if cfg.loop_period_s != period_s:
        cfg = WatchdogConfig(**{**asdict(cfg), "loop_period_s": period_s,
                                "max_iteration_s": max(cfg.max_iteration_s, period_s)})  # fmt: skip
    clock = backend.clock
    wd = Watchdog(cfg, sources=backend.sources, watch_plc=backend.has_plc, clock=clock)
    stats = LoopStats(realtime=backend.realtime)
    lat = np.empty(1 << 16)
    proc = np.empty(1 << 16)
    n_lat = 0
    counts = dict.fromkeys(backend.sources, 0)
    safe: SafeState | None = None
    t_first = t_last = None
    period_ms = period_s * 1e3
    misses = 0
    host0 = time.perf_counter()
    while True:
        if stop is not None and stop():
            break
        if max_frames is not None and stats.frames >= max_frames:
            break
        try:
            reading = backend.read()
        except StopIteration:
            break
        t_got = time.perf_counter()
        if reading is None:
            trip = wd.check()
            if trip is not None and safe is None:
                safe = _enter_safe_state(backend, trip, stats, log)
            continue
        it0 = reading.t_available
        fr = reading.frame
        t = fr.time
        if t_first is None:
            t_first = t
        t_last = t
        if duration_s is not None and t - t_first >= duration_s:
            break
        now = clock()
        # -- watchdog inputs ---------------------------------------------------------------
        for src in backend.sources:
            n_new = reading.new.get(src, 0)
            counts[src] += n_new
            stamp = fr.stamps.get(src, math.nan)
            if n_new and math.isfinite(stamp):
                # in real time the sample is as old as its wait in the backend
                wd.note_sample(src, now if backend.realtime else stamp)
            n_lost = reading.lost.get(src, 0)
            if n_new or n_lost:
                wd.note_packets(src, n_new, n_lost, t=now)
        if reading.new.get("ft", 0):
            wd.note_ft_status([reading.ft_status], t=now)
        new_gauge = reading.new.get("gauges", 0) and fr.gauge_counts is not None
        if new_gauge:
            wd.note_el3164(fr.gauge_counts[None], fr.gauge_status[None], t=now)
        if reading.plc_ok is not None:
            wd.note_plc_answer(reading.plc_ok, t=now, detail=reading.detail)
        trip = wd.check(now)
        if trip is not None and safe is None:
            safe = _enter_safe_state(backend, trip, stats, log)
        # -- tensions, estimate ------------------------------------------------------------
        if new_gauge:
            tension = tensions.step(t, fr.gauge_counts, fr.gauge_status, fr.known_state)
        elif fr.tension is not None and fr.gauge_counts is None:
            tension = np.asarray(fr.tension, dtype=float)  # a noise-free recording
            tensions.tared = True
        else:
            tension = None
        if tension is None:
            est = Estimate(t, False, "no gauge sample yet", np.full(8, np.nan))
        elif not tensions.tared:
            est = Estimate(t, False, "untared", tension)
        else:
            est = estimator.step(t, tension, reading)
        if safe is not None:
            est = est.invalidated(f"safe state: {safe.reason.value}")
        if est.valid:
            stats.estimates_valid += 1
        else:
            stats.estimates_invalid += 1
        # -- write back, publish, log ------------------------------------------------------
        sp = setpoints(reading) if setpoints is not None and safe is None else None
        if sp is not None:
            ok = backend.write_setpoints(sp)
            if not ok:
                wd.note_plc_answer(False, t=clock(), detail="setpoint write failed")
        for sub in subscribers:
            sub(est, stats)
        if log is not None:
            _log_reading(log, reading, tension)
            log.maybe_flush()
        it1 = time.perf_counter()
        if n_lat == lat.size:
            lat = np.concatenate([lat, np.empty_like(lat)])
            proc = np.concatenate([proc, np.empty_like(proc)])
        lat[n_lat] = (it1 - it0) * 1e3
        proc[n_lat] = (it1 - t_got) * 1e3
        n_lat += 1
        stats.frames += 1
        if backend.realtime:
            if lat[n_lat - 1] > period_ms:
                misses += 1
            end = clock()  # the iteration's host work, on the watchdog's clock
            wd.note_loop(end - (it1 - t_got), end)
    stats.duration_s = time.perf_counter() - host0
    stats.sim_time_s = 0.0 if t_first is None else t_last - t_first
    stats.latency_ms = lat[:n_lat].copy()
    stats.processing_ms = proc[:n_lat].copy()
    stats.deadline_misses = misses
    stats.frames_dropped = backend.frames_dropped
    span = stats.sim_time_s
    stats.rates_hz = {s: (c / span if span > 0 else 0.0) for s, c in counts.items()}
    return stats


def _enter_safe_state(backend: Backend, trip: SafeState, stats: LoopStats, log) -> SafeState:
    written = False
    try:
        written = bool(backend.write_safe_state(True, f"{trip.reason.value}: {trip.detail}"))
    except Exception:  # noqa: BLE001 - a dead link must not stop the loop; logged below
        written = False
    rec = _fault_record(trip, written)
    stats.safe_state_events.append(rec)
    if log is not None:
        log.event(rec)
        log.flush()  # the reason reaches the disk at once
    return trip


def _log_reading(log: SessionLog, reading: Reading, tension) -> None:
    fr = reading.frame
    st = fr.stamps
    if reading.new.get("gauges", 0) and fr.gauge_counts is not None:
        log.append(
            "gauges",
            st["gauges"],
            counts=fr.gauge_counts,
            status=fr.gauge_status,
            tension=np.full(8, np.nan) if tension is None else tension,
            known_state=bool(fr.known_state) if fr.known_state is not None else False,
        )
    if reading.new.get("encoder", 0) and fr.capstan_travel is not None:
        log.append("encoder", st["encoder"], capstan_travel=fr.capstan_travel)
    if reading.new.get("ft", 0) and fr.wrench is not None:
        log.append("ft", st["ft"], wrench=fr.wrench, saturated=fr.wrench_saturated)
    if fr.capstan_travel_command is not None:
        log.append("command", fr.time, capstan_travel=fr.capstan_travel_command)
