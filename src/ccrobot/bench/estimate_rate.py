"""``ccrobot bench estimate``: the online contact estimator's update rate and latency on one
core (docs/perception.md, "Update rate").

Each update of a session (after its tare) is timed twice: CPU time of the thread
(``time.thread_time``: what the update costs, less the time other processes take the core)
and wall clock (``time.perf_counter``: what a loop waiting on it sees). The weighted method
is timed with its bounded update (the re-acquisition spread over updates) and, in the same
process and interleaved, with the whole grid solved in the update that lost the track (the
former path): on a shared machine the ratio of the two is the figure that carries over. The
force-only path is timed on the same frames.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ccrobot.bench.perception import estimator_for_session
from ccrobot.estimation import EstimateStatus
from ccrobot.frames import Recording

__all__ = ["bench_estimate", "split_percentiles", "WHOLE_GRID"]

#: The options of the former path: the whole 24-point grid in the update that lost the track.
WHOLE_GRID = {"search_chunk": 24, "max_solves": 1000}


def split_percentiles(cpu_ms: np.ndarray, searched: np.ndarray) -> dict:
    """p50 / p99 / max [ms] of the tracking updates (``searched`` False) and of the
    re-acquiring ones (True) of the per-update CPU times ``cpu_ms`` (U,) [ms]: keys
    ``tracking_p50_ms`` ... ``search_max_ms``, NaN for a kind with no update."""
    cpu_ms, searched = np.asarray(cpu_ms, dtype=float), np.asarray(searched, dtype=bool)
    out = {}
    for kind, part in (("tracking", cpu_ms[~searched]), ("search", cpu_ms[searched])):
        empty = part.size == 0
        out[f"{kind}_p50_ms"] = math.nan if empty else float(np.median(part))
        out[f"{kind}_p99_ms"] = math.nan if empty else float(np.percentile(part, 99))
        out[f"{kind}_max_ms"] = math.nan if empty else float(part.max())
    return out


def _estimator(rec: Recording, method: str, options: dict | None):
    est = estimator_for_session(rec, method)
    if options:
        for k, v in options.items():
            setattr(est, k, v)
        est.reset()
    return est


def _time_updates(rec: Recording, method: str, frames: int, options: dict | None) -> dict:
    est = _estimator(rec, method, options)
    cpu, wall, status, used = [], [], [], []
    kept = []
    for f in rec.frames(clock="ft"):
        if not est.tared:
            est.update(f)
            continue
        n0 = est.search_updates
        w0, c0 = time.perf_counter(), time.thread_time()
        e = est.update(f)
        c1, w1 = time.thread_time(), time.perf_counter()
        cpu.append(c1 - c0)
        wall.append(w1 - w0)
        status.append(e.status)
        used.append(est.search_updates > n0)
        kept.append(f)
        if len(cpu) >= frames:
            break
    fo = []
    for f in kept:  # the force-only path on the same frames, after the last full update
        c0 = time.perf_counter()
        est.force_only(f)
        fo.append(time.perf_counter() - c0)
    cpu, wall, fo = np.array(cpu) * 1e3, np.array(wall) * 1e3, np.array(fo) * 1e6
    st = np.array(status)
    return {
        "frames": int(cpu.size),
        "rate_hz": float(cpu.size / (cpu.sum() / 1e3)),
        "rate_wall_hz": float(cpu.size / (wall.sum() / 1e3)),
        "p50_ms": float(np.median(cpu)),
        "p99_ms": float(np.percentile(cpu, 99)),
        "max_ms": float(cpu.max()),
        "p50_wall_ms": float(np.median(wall)),
        "p99_wall_ms": float(np.percentile(wall, 99)),
        "max_wall_ms": float(wall.max()),
        **split_percentiles(cpu, np.array(used, dtype=bool)),
        "search_share": float(np.mean(used)),
        "searching_share": float(np.mean(st == EstimateStatus.SEARCHING)),
        "lost_tracks": int(sum(est.reacquired.values())),
        "force_only_p50_us": float(np.median(fo)),
        "force_only_p99_us": float(np.percentile(fo, 99)),
    }


def bench_estimate(
    rec: Recording, *, method: str = "weighted", frames: int = 2000, repeats: int = 2
) -> dict:
    """Update rate and latency of the online estimator on one core (numba on one thread):
    ``frames`` updates of ``rec`` after its tare, ``repeats`` runs, the best run of each
    figure (the least disturbed by other processes). Keys: ``rate_hz`` (from CPU time),
    ``rate_wall_hz``, ``p50_ms`` / ``p99_ms`` / ``max_ms`` (CPU time) and their ``_wall_``
    twins, the same CPU percentiles of the tracking and the re-acquiring updates apart
    (:func:`split_percentiles`), ``search_share`` (updates that solved re-acquisition candidates),
    ``searching_share`` (updates reporting SEARCHING), ``lost_tracks``, the force-only path's
    ``force_only_p50_us`` / ``p99_us``; for the weighted method also ``whole_grid``: the same
    figures of the former path (:data:`WHOLE_GRID`), timed interleaved with these."""
    import numba

    numba.set_num_threads(1)
    configs = {"bounded": None}
    if method == "weighted":
        configs["whole_grid"] = WHOLE_GRID
    runs: dict[str, list[dict]] = {k: [] for k in configs}
    for _ in range(max(int(repeats), 1)):
        for name, options in configs.items():
            runs[name].append(_time_updates(rec, method, frames, options))

    def best(rs: list[dict]) -> dict:
        out = dict(rs[0])
        for k in out:
            if k.startswith("rate"):
                out[k] = max(r[k] for r in rs)
            elif k.endswith(("_ms", "_us")):  # (NaN: no update of that kind in a run)
                out[k] = min((r[k] for r in rs if not math.isnan(r[k])), default=math.nan)
        return out

    result = {"method": method, **best(runs["bounded"])}
    if "whole_grid" in runs:
        result["whole_grid"] = best(runs["whole_grid"])
    return result
