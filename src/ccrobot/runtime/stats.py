"""What a run of the live loop measured: :class:`LoopStats` (``stats.json``) and the count of
the estimates the estimate stage made (:class:`EstimateCounter`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["EstimateCounter", "LoopStats"]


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
        Estimates the estimate stage made once the tensions were tared (``Estimate.fresh``:
        not the republished newest one of a worker, nor the untared ones), valid and not
        (an estimate made in the safe state is invalid).
    estimates_skipped : int
        Live: readings whose estimate the loop skipped because the iteration was already
        late (the safety path first; the newest estimate is republished).
    estimates_force_only : int
        Readings published (once tared) with their own contact force from the contact
        estimator's force-only path between full estimates (``Estimate.force_only``).
    estimate_rate_hz : float
        Estimates made per second of backend time, from the first tared one to the end.
    stage_ms : dict of str to ndarray
        Per-reading host time of each of :data:`STAGES`, ms (in the JSON as p50 / p99 /
        max per stage: where the time goes).
    gc_ms : ndarray
        Duration of each periodic young-generation collection, ms (``gc_period_s``).
    stop_signal : int or None
        The signal (SIGINT, SIGTERM) that ended the run, if one did (set by
        :func:`~ccrobot.runtime.session.run_session`).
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
    stop_signal: int | None = None
    estimates_skipped: int = 0
    estimates_force_only: int = 0
    estimate_rate_hz: float = 0.0
    #: what the OS gave the loop (``set_realtime_priority``'s answer; '' when not asked)
    scheduling: str = ""
    #: where the estimate stage ran (``inline``, ``thread``, ``process (nice)``: the contact
    #: estimator's child process at nice 10, ``process (idle)``: under SCHED_IDLE)
    estimate_worker: str = ""
    #: the estimate stage ran on every n-th tared reading (``run_loop(estimate_every=...)``)
    estimate_every: int = 1
    #: the run's phase changes, ``{"phase", "time_s"}`` (:mod:`ccrobot.runtime.lifecycle`)
    phases: list = field(default_factory=list)
    #: how long the taring phase lasted, s of sample time (NaN: never tared)
    tare_s: float = math.nan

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
            "estimates_skipped": int(self.estimates_skipped),
            "estimates_force_only": int(self.estimates_force_only),
            "estimate_rate_hz": float(self.estimate_rate_hz),
            "estimate_every": int(self.estimate_every),
            "estimate_worker": self.estimate_worker,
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
            "stop_signal": self.stop_signal,
            "scheduling": self.scheduling,
            "phases": list(self.phases),
            "tare_s": float(self.tare_s) if math.isfinite(self.tare_s) else None,
        }


def _pct(a: np.ndarray, q: float) -> float:
    return float(np.percentile(a, q)) if a.size else math.nan


class EstimateCounter:
    """Counts the estimates the stage made (``Estimate.fresh``) once the tensions are tared:
    valid, invalid, skipped by the loop, and the rate they came at; and the readings
    published with a force-only force."""

    def __init__(self):
        self.valid = self.invalid = self.skipped = self.force_only = 0
        self.t_first = None

    def count(self, est, tared: bool) -> None:
        if tared and est.force_only and est.valid:
            self.force_only += 1
        if not (tared and est.fresh):
            return
        if self.t_first is None:
            self.t_first = est.time
        if est.valid:
            self.valid += 1
        else:
            self.invalid += 1

    def finish(self, stats: LoopStats, t_last) -> None:
        stats.estimates_valid, stats.estimates_invalid = self.valid, self.invalid
        stats.estimates_skipped = self.skipped
        stats.estimates_force_only = self.force_only
        n = self.valid + self.invalid
        span = 0.0 if self.t_first is None or t_last is None else t_last - self.t_first
        stats.estimate_rate_hz = n / span if span > 0 else 0.0


def _pct(a: np.ndarray, q: float) -> float:
    return float(np.percentile(a, q)) if a.size else math.nan
