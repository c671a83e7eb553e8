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

Phases (:mod:`ccrobot.runtime.lifecycle`): the run tares from its first reading until the
tension stage is tared (the estimate stage marks those estimates untared, in its own code
set), then runs; the first trip enters the safe state. Each change goes to the log's
``meta["phases"]`` and ``LoopStats.phases`` (``tare_s``: how long the tare took).

Statistics (:class:`LoopStats`): latency = host time from the reading being available to
the end of its iteration (p50 / p99 / max), deadline misses (iterations longer than the
period, real time only), frames, frames dropped by the backend, rates per source, safe-state
events, and the time of each stage (:data:`STAGES`). Python's garbage collector is frozen and
run by the loop in the slack after an iteration (``gc_period_s``).
"""

from __future__ import annotations

import dataclasses
import gc
import math
import time
from collections.abc import Callable
from dataclasses import asdict

import numpy as np

from ccrobot.runtime.backend import Backend, Reading
from ccrobot.runtime.contact_stage import estimate_row
from ccrobot.runtime.estimate import Estimate, Estimator
from ccrobot.runtime.lifecycle import Phase, Phases
from ccrobot.runtime.log import SessionLog
from ccrobot.runtime.stats import EstimateCounter, LoopStats
from ccrobot.runtime.tension import TensionStage
from ccrobot.runtime.watchdog import SafeState, Watchdog, WatchdogConfig

__all__ = ["RELEASE_TRAVEL", "SAFE_STATES", "STAGES", "LoopStats", "estimate_row", "run_loop"]

#: What the safe state may command (``run_loop(safe_state=...)``, ``ccrobot run --safe-state``).
SAFE_STATES = ("hold", "release")
#: The setpoints of ``safe_state="release"``: zero capstan travel, m (the pretensioned rest).
RELEASE_TRAVEL = np.zeros(4)
RELEASE_TRAVEL.flags.writeable = False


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
    frame_sinks: tuple = (),
    watchdog: WatchdogConfig | None = None,
    period_s: float | None = None,
    setpoints: Callable[[Reading], np.ndarray] | None = None,
    stop: Callable[[], bool] | None = None,
    gc_period_s: float | None = 1.0,
    safe_state: str = "hold",
    estimate_every: int = 1,
    command: Callable[[Reading, Estimate], np.ndarray | None] | None = None,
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
    frame_sinks : objects with ``publish(frame, estimate)``
        Per-frame sinks that need the reading's frame as well (e.g.
        :class:`ccrobot.interop.FoxgloveSink`), called on the loop thread after the
        subscribers; timed in the ``publish`` stage.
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
    safe_state : {"hold", "release"}
        What the safe state commands: ``"hold"`` keeps the setpoints where the trip left
        them (the cables keep their tension); ``"release"`` writes the pretension's setpoints
        (zero capstan travel: the cables go back to their rest tension) and then raises the
        safe-state flag. Either way no later setpoint is written.
    estimate_every : int
        Run the estimate stage on every n-th reading once the tensions are tared (the
        newest estimate is republished in between; the rest window always in full): a
        fixed, deterministic decimation for offline runs (``--estimate-every``).
    command : callable, optional
        ``command(reading, estimate)`` -> cable tensions (8,) [N] or None, written with
        ``backend.write_tensions`` each iteration until the safe state (a closed-loop
        controller, :mod:`ccrobot.control.closed_loop`); a failed write is a PLC fault.
    """
    if safe_state not in SAFE_STATES:
        raise ValueError(f"safe_state = {safe_state!r}: must be one of {', '.join(SAFE_STATES)}")
    if (
        isinstance(estimate_every, bool)
        or not isinstance(estimate_every, int)
        or estimate_every < 1
    ):
        raise ValueError(f"estimate_every = {estimate_every!r}: must be an integer >= 1")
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
                    cfg, period_s, setpoints, stop, gc_period_s, safe_state,
                    estimate_every, frame_sinks, command)  # fmt: skip
    finally:
        if gc_period_s is not None:
            gc.unfreeze()
            if gc_was_enabled:
                gc.enable()


def _run(backend, tensions, estimator, duration_s, max_frames, log, subscribers, cfg,
         period_s, setpoints, stop, gc_period_s, mode, every, frame_sinks=(),
         command=None) -> LoopStats:  # fmt: skip
    clock = backend.clock
    live = bool(backend.live)  # the rig or the real-time sim: host-clock watchdogs
    wd = Watchdog(cfg, sources=backend.sources, watch_plc=backend.has_plc, clock=clock)
    stats = LoopStats(realtime=backend.realtime)
    counter = EstimateCounter()
    phases = Phases(log)  # taring -> running (-> safe state): the run's lifecycle
    skip_after = _SKIP_FRACTION * period_s
    last_est: Estimate | None = None
    n_tared = 0  # tared readings with a tension (the decimation's counter)
    # a stage run beside the loop (a worker) costs the loop a hand-over: never skipped
    inline = not getattr(estimator, "runs_beside_the_loop", False)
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
    cpu = time.thread_time  # the loop thread's CPU time: its own work, not the OS's choice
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
        cpu_got = cpu()
        if reading is None:
            trip = wd.check()
            if trip is not None and safe is None:
                safe = _enter_safe_state(backend, trip, stats, log, mode)
                phases.enter(Phase.SAFE_STATE, trip.time if t_last is None else t_last)
            continue
        it0 = reading.t_available
        fr = reading.frame
        t = fr.time
        if t_first is None:
            t_first = t
            phases.enter(Phase.TARING, t)
        t_last = t
        if duration_s is not None and t - t_first >= duration_s:
            break
        # live: the host's clock; offline (replay at any speed, --fast): the sample time, so
        # that an offline run's watchdog is deterministic and never judges the host
        now = clock() if live else t
        # -- watchdog inputs ---------------------------------------------------------------
        new = reading.new
        for src in backend.sources:
            n_new = new.get(src, 0)
            counts[src] += n_new
            stamp = fr.stamps.get(src, math.nan)
            if n_new and math.isfinite(stamp):
                # in real time the sample is as old as its wait in the backend
                wd.note_sample(src, now if live else stamp)
            n_lost = reading.lost.get(src, 0)
            if n_new or n_lost:
                wd.note_packets(src, n_new, n_lost, t=now)
        if new.get("ft", 0):
            wd.note_ft_status((reading.ft_status,), t=now)
            if fr.wrench is not None:
                wd.note_values("ft", fr.wrench, t=now)
        if new.get("encoder", 0) and fr.capstan_travel is not None:
            wd.note_values("encoder", fr.capstan_travel, t=now)
        if reading.plc_error:
            wd.note_plc_error(t=now, detail=reading.detail)
        new_gauge = new.get("gauges", 0) and fr.gauge_counts is not None
        if new_gauge:
            wd.note_el3164(fr.gauge_counts[None], fr.gauge_status[None], t=now)
        if reading.plc_ok is not None:
            wd.note_plc_answer(reading.plc_ok, t=now, detail=reading.detail)
        trip = wd.check(now)
        if trip is not None and safe is None:
            safe = _enter_safe_state(backend, trip, stats, log, mode)
            phases.enter(Phase.SAFE_STATE, t)
        t_wd = perf()
        # -- tensions, estimate ------------------------------------------------------------
        if new_gauge:
            tension = tensions.step(t, fr.gauge_counts, fr.gauge_status, fr.known_state)
        elif fr.tension is not None and fr.gauge_counts is None:
            tension = tensions.recorded(fr.tension)  # a noise-free recording
        else:
            tension = None
        t_ten = perf()
        cpu_ten = cpu()
        if tension is not None and tensions.tared:
            phases.enter(Phase.RUNNING, t)
        if tension is None:
            est = estimator.pending(t, None, "no gauge sample yet")
        elif not tensions.tared:
            est = estimator.untared(t, tension, reading)  # the stage marks it untared
        elif live and inline and perf() - it0 > skip_after and _recent(last_est, t):
            estimator.observe(t, tension, reading)  # into the next estimate's mean
            est = _skipped(estimator, last_est, t, tension)  # behind: the safety path first
            counter.skipped += 1
        elif n_tared % every:
            estimator.observe(t, tension, reading)  # into the next estimate's mean
            est = _skipped(estimator, last_est, t, tension)  # decimated (estimate_every)
        else:
            est = estimator.step(t, tension, reading)
        if tension is not None and tensions.tared:
            n_tared += 1
        if safe is not None:
            est = est.invalidated(f"safe state: {safe.reason.value}")
        counter.count(est, tensions.tared and tension is not None)
        if est.fresh:
            last_est = est
        t_est = perf()
        cpu_est = cpu() - cpu_ten
        # -- write back, publish, log ------------------------------------------------------
        sp = setpoints(reading) if setpoints is not None and safe is None else None
        if sp is not None:
            ok = backend.write_setpoints(sp)
            if not ok:
                wd.note_plc_answer(False, t=clock(), detail="setpoint write failed")
        cmd = command(reading, est) if command is not None and safe is None else None
        if cmd is not None and not backend.write_tensions(cmd):
            wd.note_plc_answer(False, t=clock(), detail="tension command refused")
        for sub in subscribers:
            sub(est, stats)
        for sink in frame_sinks:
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
        if live:
            if lat[n_lat - 1] > period_ms:
                misses += 1
            # the safety path's host work (read returned -> iteration end, less the estimate
            # stage), on the watchdog's clock: a slow estimate is skipped, never a trip
            end = clock()
            work = cpu() - cpu_got - cpu_est  # the safety path's own CPU time
            wd.note_loop(end - ((it1 - t_got) - (t_est - t_ten)), end, cpu=work)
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
    counter.finish(stats, t_last)
    stats.estimate_every = every
    stats.phases = list(phases.changes)
    stats.tare_s = phases.tare_s
    _pair_injections(stats.safe_state_events, backend.injections)
    return stats


def _pair_injections(events: list, injections) -> None:
    """Each safe-state event gets the injected fault before it (a rehearsal): ``injected``
    (kind), ``injected_s`` and ``detected_after_ms`` (its detection latency)."""
    for ev in events:
        before = [i for i in injections if i["time_s"] <= ev["time_s"] + 1e-9]
        if before:
            inj = max(before, key=lambda i: i["time_s"])
            ev["injected"] = inj["kind"]
            ev["injected_s"] = float(inj["time_s"])
            ev["detected_after_ms"] = (ev["time_s"] - inj["time_s"]) * 1e3


#: Live: the estimate stage is skipped for a reading whose iteration is already this
#: fraction of the period late when the estimate would start (the safety path first).
_SKIP_FRACTION = 0.5


def _skipped(estimator: Estimator, last: Estimate | None, t: float, tension) -> Estimate:
    """The estimate published for a reading whose estimate was skipped: the newest one
    made (not fresh), or an invalid one before the first."""
    if last is None:
        return estimator.pending(t, tension, "estimate skipped (loop behind)")
    age = t - last.time
    if last.valid and age > _MAX_SKIPPED_AGE_S:
        return dataclasses.replace(
            last.invalidated(f"estimate skipped (loop behind); newest {age * 1e3:.0f} ms old"),
            fresh=False,
        )
    return dataclasses.replace(last, fresh=False)


#: Live: the oldest estimate republished as valid for a skipped reading, s.
_MAX_SKIPPED_AGE_S = 0.050
#: Live: an inline estimate is skipped only while the newest is younger than this, s: a
#: loop late at every reading (a loaded machine) still estimates at >= 50 Hz.
_MIN_ESTIMATE_PERIOD_S = 0.020


def _recent(last: Estimate | None, t: float) -> bool:
    return last is not None and t - last.time < _MIN_ESTIMATE_PERIOD_S


def _enter_safe_state(backend: Backend, trip: SafeState, stats: LoopStats, log, mode) -> SafeState:
    written = False
    try:
        if mode == "release":  # the pretension's setpoints first, then the flag
            backend.write_setpoints(RELEASE_TRAVEL)
        written = bool(backend.write_safe_state(True, f"{trip.reason.value}: {trip.detail}"))
    except Exception:  # noqa: BLE001 - a dead link must not stop the loop; logged below
        written = False
    rec = _fault_record(trip, written)
    rec["safe_state"] = mode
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


def _log_estimate(log: SessionLog, est: Estimate) -> None:
    """One ``estimate`` row per contact estimate (:func:`estimate_row`), at the time of its
    frame (a worker's result is published until the next: the log skips rows not later
    than the stream's last)."""
    row = estimate_row(est)
    if row is not None:
        log.append("estimate", est.time, **row)
