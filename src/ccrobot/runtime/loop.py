"""The live loop: read, convert tensions, estimate, watch, publish, log.

One iteration per :class:`~ccrobot.runtime.backend.Reading`:

1. **read** - ``backend.read()`` (blocks until the next sample in real time);
2. **tensions** - :class:`~ccrobot.runtime.estimate.TensionStage` on the new gauge sample;
3. **estimate** - the pluggable :class:`~ccrobot.runtime.estimate.Estimator` (the shape
   from the tensions, warm-started, or the contact estimator);
4. **watch** - every watchdog input of the reading (sample stamps, packet loss, F/T status,
   EL3164 bits, the PLC's answer, the previous iteration's duration) and
   ``Watchdog.check``; the first trip puts the rig in the **safe state**: the backend
   writes it (PLC: hold setpoints + flag), the log records it with its reason, and every
   later estimate is published **invalid** (``reason = "safe state: <fault>"``) - never a
   silently stale one. The safe state latches until the loop ends (a restart is the
   operator's decision).
5. **publish** - each subscriber (e.g. the live view, which only keeps the newest) gets
   the :class:`Estimate`;
6. **log** - new rows of each source, the setpoints written back and the estimate, handed to
   the log's writer thread on a period.

Statistics (:class:`LoopStats`): latency = host time from the reading being available to
the end of its iteration (p50 / p99 / max), deadline misses (iterations longer than the
period, real time only), frames, frames dropped by the backend, rates per source, safe-state
events, and the time of each stage (:data:`STAGES`). Python's garbage collector is frozen and
run by the loop in the slack after an iteration (``gc_period_s``).
"""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from ccrobot.runtime.backend import Backend, Reading
from ccrobot.runtime.estimate import Estimate, Estimator, TensionStage
from ccrobot.runtime.log import SessionLog
from ccrobot.runtime.watchdog import SafeState, Watchdog, WatchdogConfig

__all__ = ["STAGES", "LoopStats", "run_loop"]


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
    stage_ms : dict of str to ndarray
        Per-reading host time of each of :data:`STAGES`, ms (in the JSON as p50 / p99 /
        max per stage: where the time goes).
    gc_ms : ndarray
        Duration of each periodic young-generation collection, ms (``gc_period_s``).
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
    stage_ms: dict = field(default_factory=dict)
    gc_ms: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def rate_hz(self) -> float:
        return self.frames / self.duration_s if self.duration_s > 0 else 0.0

    def latency_percentile_ms(self, q: float) -> float:
        lat = self.latency_ms
        return float(np.percentile(lat, q)) if lat.size else math.nan

    def as_dict(self) -> dict:
        """The ``stats.json`` of ``ccrobot run`` (the target's keys first: rate, drops, latency)."""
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
            "stages_ms": {
                name: {
                    "p50": _pct(a, 50),
                    "p99": _pct(a, 99),
                    "max": float(a.max()) if a.size else math.nan,
                }
                for name, a in self.stage_ms.items()
            },  # fmt: skip
            "gc_collections": int(self.gc_ms.size),
            "gc_max_ms": float(self.gc_ms.max()) if self.gc_ms.size else 0.0,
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


#: The per-reading stages timed by the loop (``LoopStats.stage_ms``), in order: the reading
#: (from available to ``read`` returning: the wake-up and the backend's own work), the
#: watchdog inputs and checks, the tension stage, the estimate, setpoints + subscribers,
#: the log rows (and the hand-over to the log's writer thread).
STAGES = ("read", "watchdog", "tensions", "estimate", "publish", "log")


def run_loop(
    backend: Backend,
    tensions: TensionStage,
    estimator: Estimator,
    *,
    duration_s: float | None = None,
    max_frames: int | None = None,
    log: SessionLog | None = None,
    subscribers: tuple[Callable[[Estimate, LoopStats], None], ...] = (),
    sinks: tuple = (),
    watchdog: WatchdogConfig | None = None,
    period_s: float | None = None,
    setpoints: Callable[[Reading], np.ndarray] | None = None,
    stop: Callable[[], bool] | None = None,
    gc_period_s: float | None = 1.0,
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
        Rows and safe-state events go here; handed to its writer on its period (closed by
        the caller).
    subscribers : callables ``f(estimate, stats)``
        Called with every estimate on the loop thread: they must return at once (the live
        view only keeps a reference to the newest estimate; its own thread draws it).
    sinks : objects with ``publish(frame, estimate)``
        Per-frame sinks (e.g. :class:`ccrobot.interop.FoxgloveSink`), called on the loop
        thread after the subscribers with the reading's frame and its estimate; timed in the
        ``publish`` stage.
    watchdog : WatchdogConfig, optional
        Thresholds (default: ``WatchdogConfig()``).
    period_s : float, optional
        The loop's period, s (deadline of one iteration in real time); default the
        watchdog's ``loop_period_s``. When given it replaces ``loop_period_s``.
    setpoints : callable, optional
        ``setpoints(reading)`` -> capstan travel (4,) [m] to write back each iteration
        (the sim backend's protocol, a planner); None writes nothing (a heartbeat-only
        rig keeps its setpoints).
    stop : callable, optional
        Polled every iteration; True ends the run (e.g. a signal handler's flag).
    gc_period_s : float or None
        Python's cyclic garbage collector during the run: everything allocated before the
        loop is frozen (``gc.freeze``), automatic collection is off, and the young
        generations are collected every ``gc_period_s`` of loop time, right after an
        iteration (timed: ``LoopStats.gc_ms``). An automatic full collection costs 0.2-0.5 s
        in this process (the twin and the solver hold millions of objects), a young one up
        to ~15 ms under load: either is a burst of late samples. None: leave the collector
        as it is.
    """
    cfg = watchdog or WatchdogConfig()
    if period_s is None:
        period_s = cfg.loop_period_s
    if cfg.loop_period_s != period_s:
        cfg = WatchdogConfig(**{**asdict(cfg), "loop_period_s": period_s,
                                "max_iteration_s": max(cfg.max_iteration_s, period_s)})  # fmt: skip
    gc_was_enabled = gc.isenabled()
    if gc_period_s is not None:
        if not (math.isfinite(gc_period_s) and gc_period_s > 0):
            raise ValueError(f"gc_period_s = {gc_period_s!r}: must be > 0 s or None")
        gc.collect()
        gc.freeze()
        gc.disable()
    try:
        return _run(backend, tensions, estimator, duration_s, max_frames, log, subscribers,
                    cfg, period_s, setpoints, stop, gc_period_s, sinks)  # fmt: skip
    finally:
        if gc_period_s is not None:
            gc.unfreeze()
            if gc_was_enabled:
                gc.enable()


def _run(backend, tensions, estimator, duration_s, max_frames, log, subscribers, cfg,
         period_s, setpoints, stop, gc_period_s, sinks=()) -> LoopStats:  # fmt: skip
    clock = backend.clock
    wd = Watchdog(cfg, sources=backend.sources, watch_plc=backend.has_plc, clock=clock)
    stats = LoopStats(realtime=backend.realtime)
    n_cap = 1 << 16
    lat = np.empty(n_cap)
    proc = np.empty(n_cap)
    stage = np.empty((n_cap, len(STAGES)))
    n_lat = 0
    counts = dict.fromkeys(backend.sources, 0)
    safe: SafeState | None = None
    t_first = t_last = None
    period_ms = period_s * 1e3
    misses = 0
    gc_every = None if gc_period_s is None else max(1, round(gc_period_s / period_s))
    gc_times = []
    # the estimate stream is the contact estimator's (ccrobot.estimation.ContactEstimate)
    log_estimate = (
        log is not None
        and "estimate" in log.layout
        and getattr(estimator, "logs_estimate_stream", False)
    )
    perf = time.perf_counter
    host0 = perf()
    while True:
        if stop is not None and stop():
            break
        if max_frames is not None and stats.frames >= max_frames:
            break
        try:
            reading = backend.read()
        except StopIteration:
            break
        t_got = perf()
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
        new = reading.new
        for src in backend.sources:
            n_new = new.get(src, 0)
            counts[src] += n_new
            stamp = fr.stamps.get(src, math.nan)
            if n_new and math.isfinite(stamp):
                # in real time the sample is as old as its wait in the backend
                wd.note_sample(src, now if backend.realtime else stamp)
            n_lost = reading.lost.get(src, 0)
            if n_new or n_lost:
                wd.note_packets(src, n_new, n_lost, t=now)
        if new.get("ft", 0):
            wd.note_ft_status((reading.ft_status,), t=now)
        new_gauge = new.get("gauges", 0) and fr.gauge_counts is not None
        if new_gauge:
            wd.note_el3164(fr.gauge_counts[None], fr.gauge_status[None], t=now)
        if reading.plc_ok is not None:
            wd.note_plc_answer(reading.plc_ok, t=now, detail=reading.detail)
        trip = wd.check(now)
        if trip is not None and safe is None:
            safe = _enter_safe_state(backend, trip, stats, log)
        t_wd = perf()
        # -- tensions, estimate ------------------------------------------------------------
        if new_gauge:
            tension = tensions.step(t, fr.gauge_counts, fr.gauge_status, fr.known_state)
        elif fr.tension is not None and fr.gauge_counts is None:
            tension = np.asarray(fr.tension, dtype=float)  # a noise-free recording
            tensions.tared = True
        else:
            tension = None
        t_ten = perf()
        if tension is None:
            est = Estimate(t, False, "no gauge sample yet", _NAN8)
        elif not tensions.tared:
            est = estimator.untared(t, reading) or Estimate(t, False, "untared", tension)
        else:
            est = estimator.step(t, tension, reading)
        if safe is not None:
            est = est.invalidated(f"safe state: {safe.reason.value}")
        if est.valid:
            stats.estimates_valid += 1
        else:
            stats.estimates_invalid += 1
        t_est = perf()
        # -- write back, publish, log ------------------------------------------------------
        sp = setpoints(reading) if setpoints is not None and safe is None else None
        if sp is not None:
            ok = backend.write_setpoints(sp)
            if not ok:
                wd.note_plc_answer(False, t=clock(), detail="setpoint write failed")
        for sub in subscribers:
            sub(est, stats)
        for sink in sinks:
            sink.publish(fr, est)
        t_pub = perf()
        if log is not None:
            _log_reading(log, reading, tension)
            if log_estimate:
                _log_estimate(log, est)
            log.maybe_flush()
        it1 = perf()
        if n_lat == lat.size:
            lat = np.concatenate([lat, np.empty_like(lat)])
            proc = np.concatenate([proc, np.empty_like(proc)])
            stage = np.concatenate([stage, np.empty_like(stage)])
        lat[n_lat] = (it1 - it0) * 1e3
        proc[n_lat] = (it1 - t_got) * 1e3
        row = stage[n_lat]
        row[0] = t_got - it0
        row[1] = t_wd - t_got
        row[2] = t_ten - t_wd
        row[3] = t_est - t_ten
        row[4] = t_pub - t_est
        row[5] = it1 - t_pub
        n_lat += 1
        stats.frames += 1
        if backend.realtime:
            if lat[n_lat - 1] > period_ms:
                misses += 1
            end = clock()  # the iteration's host work, on the watchdog's clock
            wd.note_loop(end - (it1 - t_got), end)
        if gc_every is not None and stats.frames % gc_every == 0:
            g0 = perf()
            gc.collect(1)  # the young generations, in the slack after an iteration
            gc_times.append(perf() - g0)
    stats.duration_s = perf() - host0
    stats.sim_time_s = 0.0 if t_first is None else t_last - t_first
    stats.latency_ms = lat[:n_lat].copy()
    stats.processing_ms = proc[:n_lat].copy()
    stats.stage_ms = {name: stage[:n_lat, i] * 1e3 for i, name in enumerate(STAGES)}
    stats.gc_ms = np.array(gc_times) * 1e3
    stats.deadline_misses = misses
    stats.frames_dropped = backend.frames_dropped
    span = stats.sim_time_s
    stats.rates_hz = {s: (c / span if span > 0 else 0.0) for s, c in counts.items()}
    return stats


_NAN8 = np.full(8, np.nan)
_NAN8.flags.writeable = False
_NAN3 = np.full(3, np.nan)
_NAN44 = np.full((4, 4), np.nan)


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
        log.flush(wait=False)  # to the writer at once: the reason reaches the disk in ms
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


#: ``ccrobot.estimation.EstimateStatus.UNTARED``, written for contact estimates made before
#: the tension tare (tests/runtime/test_contact_adapter.py checks it against the enum).
STATUS_UNTARED = 2


def _log_estimate(log: SessionLog, est: Estimate) -> None:
    """One ``estimate`` row per contact estimate: the contact estimator's result, with the
    published validity (False before the tension tare and in the safe state, whatever the
    estimator's status) and status (``UNTARED`` before the tension tare)."""
    ce = est.contact
    if ce is None:
        return  # the estimator did not run on this reading: no row
    T = est.T_base_tip if est.T_base_tip is not None else _NAN44
    status = STATUS_UNTARED if est.reason == "untared" else est.status
    # one row per contact estimate, at the time of its frame (a threaded estimator's result
    # is published until the next: the log skips rows not later than the stream's last)
    log.append("estimate", est.time, force=ce.force, force_std=ce.force_std, s=ce.s,
               s_low=ce.s_low, s_high=ce.s_high, theta=ce.theta, contact=bool(ce.contact),
               observable=bool(ce.observable), T_base_tip=T, status=status,
               valid=est.valid)  # fmt: skip
