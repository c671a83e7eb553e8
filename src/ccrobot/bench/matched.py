"""The models compared at matched accuracy: each at its cheapest setting that lies within
``target`` (0.01 mm) of its own converged high-resolution reference, on the same sweeps.

A fair speed comparison must not set one model's tolerance far tighter than it needs (the
rod at tol 1e-9 needed load continuation where tol 1e-6 moves its tip by <= 0.004 mm) nor
let one model buy speed with error. So, per model and case:

1. the reference: the model at its tightest setting (rod: 32 RK4 steps per beam and tol
   1e-10; core: tol 1e-12), over the sweep of :func:`ccrobot.bench.compare.run_case`;
2. every candidate setting of the model's ladder, timed over the same warm-started sweep
   (one thread, after a warm-up solve; repeated until 0.2 s or 5 sweeps, the best rate
   kept, so that a fast model's sub-millisecond sweep is not one noisy sample); its error is the largest tip distance to the
   reference over the levels where both converged [mm];
3. the chosen setting: the fastest candidate that converged on every level the reference
   converged on and whose error is <= ``target``; if none qualifies, the candidate with the
   smallest error, reported as not matched.

The ratio per case is the chosen core rate over the chosen rod rate, whatever it is.
Non-converged levels are counted in the table, never hidden.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ccrobot.files import write_text

from .compare import Case, ModelRun, _markdown, _tip_differences, _write_csv, run_case

TARGET_MM = 0.01
#: (steps_per_beam, tol) of the rod, and tol of the core, cheapest first.
ROD_LADDER = ((1, 1e-5), (2, 1e-5), (2, 1e-6), (4, 1e-6), (4, 1e-7), (8, 1e-8))
CORE_LADDER = ((None, 1e-4), (None, 1e-5), (None, 1e-6), (None, 1e-8), (None, 1e-10))
ROD_REFERENCE = (32, 1e-10)
CORE_REFERENCE = (None, 1e-12)
QUICK_ROD_LADDER = ((2, 1e-6), (4, 1e-6))
QUICK_CORE_LADDER = ((None, 1e-6), (None, 1e-10))
QUICK_ROD_REFERENCE = (16, 1e-10)
MIN_SECONDS, MAX_REPEATS = 0.2, 5


def _is_rod(model: str) -> bool:
    return model.startswith("crm")


def _options(setting) -> dict:
    steps, tol = setting
    return {"tol": tol} if steps is None else {"tol": tol, "steps_per_beam": steps}


@dataclass(frozen=True)
class MatchedRun:
    """One model on one case at its chosen setting. ``error_mm``: max tip distance to the
    reference over the levels both converged on; ``n_failed``: levels this setting did not
    converge on; ``n_ref_failed``: levels the reference did not converge on (excluded)."""

    model: str
    case: str
    setting: dict
    error_mm: float
    rate_hz: float
    n_levels: int
    n_failed: int
    n_ref_failed: int
    matched: bool
    reference: dict
    candidates: tuple  # (setting, error_mm, rate_hz, n_failed) of every candidate


def _timed_run(model: str, case: Case, steps: int, robots: dict, options: dict) -> tuple:
    """(run, best rate [Hz]) of repeated sweeps (see the module docstring)."""
    run = run_case(model, case, steps, robots, options)
    best, spent, n = run.rate_hz, run.seconds, 1
    while spent < MIN_SECONDS and n < MAX_REPEATS:
        again = run_case(model, case, steps, robots, options)
        best, spent, n = max(best, again.rate_hz), spent + again.seconds, n + 1
    return run, best


def _error_mm(run: ModelRun, ref: ModelRun) -> float:
    ok = (run.status == 0) & (ref.status == 0)
    if not np.any(ok):
        return float("nan")
    _, dist = _tip_differences(run.tip[ok], ref.tip[ok])
    return float(dist.max())


def match_model(
    model: str,
    case: Case,
    steps: int,
    robots: dict,
    *,
    quick: bool = False,
    target: float = TARGET_MM,
) -> MatchedRun:
    """The matched-accuracy run of one model on one case (see the module docstring)."""
    rod = _is_rod(model)
    if rod:
        ladder = QUICK_ROD_LADDER if quick else ROD_LADDER
        ref_setting = QUICK_ROD_REFERENCE if quick else ROD_REFERENCE
    else:
        ladder = QUICK_CORE_LADDER if quick else CORE_LADDER
        ref_setting = CORE_REFERENCE
    ref = run_case(model, case, steps, robots, _options(ref_setting))
    ref_ok = ref.status == 0
    cands = []
    for setting in ladder:
        run, rate = _timed_run(model, case, steps, robots, _options(setting))
        err = _error_mm(run, ref)
        failed = int(np.sum(run.status != 0))
        qualifies = bool(np.all(run.status[ref_ok] == 0)) and err <= target
        cands.append((setting, err, rate, failed, qualifies))
    good = [c for c in cands if c[4]]
    if good:
        best = max(good, key=lambda c: c[2])
    else:
        best = min(cands, key=lambda c: np.inf if not np.isfinite(c[1]) else c[1])
    return MatchedRun(
        model=model,
        case=case.name,
        setting=_options(best[0]),
        error_mm=best[1],
        rate_hz=best[2],
        n_levels=len(ref.levels),
        n_failed=best[3],
        n_ref_failed=int(np.sum(~ref_ok)),
        matched=bool(good),
        reference=_options(ref_setting),
        candidates=tuple(c[:4] for c in cands),
    )


def matched_comparison(
    cases,
    models=("tbcm", "crm_sm"),
    steps: int = 10,
    *,
    quick: bool = False,
    target: float = TARGET_MM,
    progress=None,
) -> list[MatchedRun]:
    """Every model on every case at matched accuracy; ``models`` any of the registry's;
    ``progress(done, total)`` after each model and case."""
    robots: dict = {}
    jobs = [(m, c) for c in cases for m in models]
    runs = []
    for k, (m, c) in enumerate(jobs, start=1):
        runs.append(match_model(m, c, steps, robots, quick=quick, target=target))
        if progress is not None:
            progress(k, len(jobs))
    return runs


def _setting_text(setting: dict) -> str:
    s = f"tol {setting['tol']:.0e}"
    if "steps_per_beam" in setting:
        s = f"{setting['steps_per_beam']} steps/beam, " + s
    return s


def matched_rows(runs: list[MatchedRun], fast: str = "tbcm", slow: str = "crm_sm") -> list[dict]:
    """One row per case: each model's chosen setting, error and rate, and the rate ratio
    ``fast`` / ``slow`` (NaN when a model is missing)."""
    by_case: dict = {}
    for r in runs:
        by_case.setdefault(r.case, {})[r.model] = r
    rows = []
    for case, rs in by_case.items():
        row: dict = {"case": case}
        for m, r in rs.items():
            row[f"{m}_setting"] = _setting_text(r.setting)
            row[f"{m}_error_mm"] = r.error_mm
            row[f"{m}_rate_hz"] = r.rate_hz
            row[f"{m}_failed"] = f"{r.n_failed}/{r.n_levels}" + (
                f" (ref {r.n_ref_failed})" if r.n_ref_failed else ""
            )
            row[f"{m}_matched"] = "yes" if r.matched else "NO"
        if fast in rs and slow in rs:
            row[f"ratio_{fast}_over_{slow}"] = rs[fast].rate_hz / rs[slow].rate_hz
        rows.append(row)
    return rows


def candidate_rows(runs: list[MatchedRun]) -> list[dict]:
    """Every candidate of every model and case: setting, error, rate, failed levels."""
    rows = []
    for r in runs:
        for setting, err, rate, failed in r.candidates:
            rows.append(
                {
                    "case": r.case,
                    "model": r.model,
                    "setting": _setting_text(_options(setting)),
                    "error_mm": err,
                    "rate_hz": rate,
                    "n_failed": failed,
                    "chosen": _options(setting) == r.setting,
                }
            )
    return rows


def matched_outputs(out) -> list:
    """The files :func:`write_matched` writes into ``out``."""
    out = Path(out)
    return [
        out / "compare_matched.csv",
        out / "compare_matched_candidates.csv",
        out / "compare_matched.md",
    ]


def write_matched(runs: list[MatchedRun], out) -> dict:
    """Write compare_matched.csv (one row per case), compare_matched_candidates.csv (every
    candidate setting) and compare_matched.md into ``out``; returns their paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = matched_rows(runs)
    cand = candidate_rows(runs)
    paths = matched_outputs(out)
    _write_csv(paths[0], rows)
    _write_csv(paths[1], cand)
    md = [
        "# Model comparison at matched accuracy",
        "",
        f"Each model at its fastest setting within {TARGET_MM} mm (max tip distance over the "
        "sweep) of its own converged high-resolution reference; rates: solves per second of "
        "the warm-started sweep, one thread, this run. `failed`: levels not converged (of "
        "the sweep; `ref`: levels the reference did not converge on, excluded from the "
        "error). `matched` NO: no setting reached the target; the most accurate is shown.",
        "",
        _markdown(rows, list(rows[0])),
        "",
        "## Every candidate",
        "",
        _markdown(cand, list(cand[0])),
        "",
    ]
    write_text(paths[2], "\n".join(md) + "\n")
    return {"csv": paths[0], "candidates": paths[1], "markdown": paths[2]}
