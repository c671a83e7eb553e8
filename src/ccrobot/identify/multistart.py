"""Multi-start identification: the same fit from several starting points, in parallel on a
Dask cluster (:mod:`ccrobot.cluster`), the best kept and the others reported.

One start is the prior; the others are drawn (seeded) uniformly, for each unregularised
parameter, in ``[prior - spread (prior - lower), prior + spread (upper - prior)]`` (``spread``
default 0.5: half of the way to each bound); regularised parameters (per-beam thickness)
start at their prior. Each
start is a whole :func:`~ccrobot.identify.fit.identify` (the same data, options, held
parameters). The best is the converged fit with the lowest robust cost (none converged: the
lowest cost, ``converged`` False). A converged start is **distinct** when some fitted value
lies more than two of the best fit's standard errors from the best: the data then hold more
than one minimum, and ``agree`` is False.

>>> import numpy as np
>>> from ccrobot import load_robot
>>> x = start_points(load_robot("single"), ["E_m", "eps_onset"], starts=3, seed=0)
>>> x.shape, bool(np.all(x[0] == 1.0))
((3, 2), True)
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ccrobot.cluster import dask_client
from ccrobot.extras import require
from ccrobot.identify.data import FitData
from ccrobot.identify.fit import DEFAULT_PARAMETERS, IdentifyResult, identify
from ccrobot.identify.params import parameters_from_names
from ccrobot.robot.description import Robot

__all__ = ["SPREAD", "MultiStartResult", "identify_multistart", "start_points"]

#: Default reach of the drawn starts: this fraction of the way from the prior to each bound.
SPREAD = 0.5


def start_points(
    prior: Robot, parameters, *, starts: int, seed: int = 0, spread: float = SPREAD
) -> np.ndarray:
    """(starts, P) fit-variable values, row 0 the prior, the others uniform within
    ``spread`` of the way from the prior to each bound (see the module's docstring)."""
    if isinstance(starts, bool) or not isinstance(starts, int | np.integer) or starts < 1:
        raise ValueError(f"starts = {starts!r}: must be an integer >= 1")
    if isinstance(spread, bool) or not isinstance(spread, int | float) or not 0 < spread <= 1:
        raise ValueError(f"spread = {spread!r}: must be a number in (0, 1]")
    params = parameters_from_names(prior, parameters)
    x0 = np.array([p.prior for p in params])
    rng = np.random.default_rng(seed)
    out = np.tile(x0, (int(starts), 1))
    for j, p in enumerate(params):
        if p.prior_sigma is None:
            lo = p.prior - spread * (p.prior - p.lower)
            hi = p.prior + spread * (p.upper - p.prior)
            out[1:, j] = rng.uniform(lo, hi, int(starts) - 1)
    return out


@dataclass(frozen=True, eq=False)
class MultiStartResult:
    """What :func:`identify_multistart` found.

    Attributes
    ----------
    best_index : int
        The start of the kept fit (lowest robust cost among the converged ones; ``best``).
    starts : (S, P) ndarray
        The drawn starting values (row 0: the prior); each fit starts there clipped into
        the bounds, held parameters at the prior (``rows()``: where each did start).
    results : list of IdentifyResult
        Every start's fit, in start order.
    distinct : list of int
        Converged starts that ended more than 2 standard errors from the best.
    seconds : float
        Wall time of the whole run.
    """

    best_index: int
    starts: np.ndarray
    results: list
    distinct: list
    seconds: float

    @property
    def best(self) -> IdentifyResult:
        """The kept fit."""
        return self.results[self.best_index]

    @property
    def agree(self) -> bool:
        """Every converged start reached the best fit (within 2 standard errors)."""
        return not self.distinct

    def rows(self) -> list[dict]:
        """One row per start: its start and end values, cost, convergence, tip error."""
        names = [p.name for p in self.best.parameters]
        out = []
        for k, r in enumerate(self.results):
            row = {
                "start": k,
                "converged": bool(r.converged),
                "cost": float(r.residual_stats["cost"]),
                "pos_mean_mm": float(r.residual_stats["after"]["pos_mean_mm"]),
                "batch_solves": int(r.n_evaluations),
                "seconds": float(r.seconds),
                "best": k == self.best_index,
                "distinct": k in self.distinct,
                "message": r.message,
            }
            for j, n in enumerate(names):
                row[f"start:{n}"] = float(r.options["start"][n])  # held ones: the prior
                row[n] = float(r.x[j])
            out.append(row)
        return out


def _fit(prior, data, parameters, start, options) -> IdentifyResult:
    """One start (runs on a worker)."""
    return identify(prior, data, parameters, start=start, **options)


def _choose(results: list) -> tuple[int, list]:
    cost = np.array([r.residual_stats["cost"] for r in results])
    ok = np.array([r.converged for r in results])
    pool = np.flatnonzero(ok) if ok.any() else np.arange(len(results))
    best = int(pool[np.argmin(cost[pool])])
    b = results[best]
    distinct = []
    for k in np.flatnonzero(ok):
        if k == best:
            continue
        d = np.abs(results[k].x - b.x)[b.fitted]
        se = b.standard_error[b.fitted]
        # where the standard error is unknown (a singular end), 1e-6 of the value's scale
        tol = np.where(np.isfinite(se), 2 * se, 1e-6 * np.maximum(np.abs(b.x[b.fitted]), 1.0))
        if np.any(d > tol):
            distinct.append(int(k))
    return best, distinct


def identify_multistart(
    prior: Robot,
    data: FitData,
    parameters=DEFAULT_PARAMETERS,
    *,
    starts: int = 4,
    seed: int = 0,
    spread: float = SPREAD,
    workers: int = 2,
    scheduler: str | None = None,
    client=None,
    progress=None,
    timeout: float | None = None,
    **options,
) -> MultiStartResult:
    """:func:`~ccrobot.identify.fit.identify` from ``starts`` starting points (see the
    module's docstring), one task per start on ``client``, else the scheduler at
    ``scheduler``, else a LocalCluster of ``workers`` processes; ``workers=0`` runs them here,
    one after another. ``options`` go to every fit (not ``start`` or ``log``: a worker's
    lines would be lost); ``progress(done, total)`` after each start; ``timeout`` [s] bounds
    the whole gather (TimeoutError)."""
    for bad in ("start", "log"):
        if bad in options:
            raise ValueError(f"identify_multistart sets {bad!r} itself")
    t0 = time.perf_counter()
    x = start_points(prior, parameters, starts=starts, seed=seed, spread=spread)
    names = [p.name for p in parameters_from_names(prior, parameters)]
    jobs = [dict(zip(names, (float(v) for v in row), strict=True)) for row in x]
    results: list = [None] * len(jobs)
    if workers == 0 and client is None and scheduler is None:
        for k, st in enumerate(jobs):
            results[k] = _fit(prior, data, parameters, st, options)
            if progress:
                progress(k + 1, len(jobs))
    else:
        require("distributed", "cluster", "multi-start identification on Dask (--starts N; --workers 0 runs them here)")
        from distributed import as_completed

        with dask_client(client, scheduler, workers) as c:
            futs = [c.submit(_fit, prior, data, parameters, st, options, pure=False) for st in jobs]
            where = {f.key: k for k, f in enumerate(futs)}
            for done, f in enumerate(as_completed(futs, timeout=timeout), start=1):
                results[where[f.key]] = f.result()
                if progress:
                    progress(done, len(jobs))
    best, distinct = _choose(results)
    return MultiStartResult(
        best_index=best,
        starts=x,
        results=results,
        distinct=distinct,
        seconds=time.perf_counter() - t0,
    )
