"""Model comparison: the paper's models on the same load cases, side by side.

A load case is a tension sweep (``steps`` levels from 0 to the case's tensions; unloading
sweeps go back down, starting from the loading equilibrium at the top level, untimed), each
solve warm-started from the previous converged one, as a controller would call the
model. Per model and case the run records the tip pose at every level, the statuses and the
solve rate (solves / wall time, one thread, after a warm-up solve). :func:`compare_models`
times each model over at least ``MIN_SOLVES`` (100) solves or ``MIN_SECONDS`` (1 s) of
solving, whichever comes first, by repeating the same warm-started sweep (the poses are those
of the first sweep; every repeat does the same work), so that a rate is not two timer reads. Pairwise differences are
the mean and max over the levels of the tip position distance [mm] and of the angle between
the tip axes [deg].

Default cases (planes of the paper, section "Comparison with SOTA models"): plane A (cables
at 0/180 deg: C1 pulls, robot ``single``), plane B (90/-90 deg: C3, ``single``) and plane C
(45/-135 deg, robot ``dual``: C1 = C3 bend segment A toward 45 deg, C2 bends segment B), each
without and with a 25 g tip weight, loading and unloading. The weight acts in the bending
plane against the bend (the robot lies horizontal and bends upward).
"""

from __future__ import annotations

import csv
import itertools
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ccrobot.baselines.models import DEFAULT_MODELS, MODELS, solve_model
from ccrobot.files import atomic_write, check_outputs, write_text
from ccrobot.metrics import tip_errors
from ccrobot.robot.loading import load_robot
from ccrobot.units import G, deg_from_rad, mm_from_m

TIP_MASS = 0.025  # kg
#: compare_models repeats each timed sweep until this many solves, or MIN_SECONDS [s] of them
MIN_SOLVES = 100
MIN_SECONDS = 1.0


@dataclass(frozen=True)
class Case:
    """A tension sweep on one robot. ``tensions`` (8,) [N] is the top level; ``tip_force``
    (3,) [N] a dead tip load (or None)."""

    name: str
    robot: str
    tensions: tuple
    tip_force: tuple | None = None
    unloading: bool = False
    plane_deg: float = 0.0  # bending plane direction, for the figures


def default_cases() -> list[Case]:
    w = TIP_MASS * G
    planes = [
        ("A", "single", {0: 7.0}, 0.0),
        ("B", "single", {2: 7.0}, 90.0),
        ("C", "dual", {0: 4.0, 2: 4.0, 1: 2.0}, 45.0),
    ]
    cases = []
    for plane, robot, tens, ang in planes:
        t = [0.0] * 8
        for k, v in tens.items():
            t[k] = v
        down = (-w * math.cos(math.radians(ang)), -w * math.sin(math.radians(ang)), 0.0)
        for load, tf in (("0g", None), ("25g", down)):
            for unl in (False, True):
                name = f"{plane}-{load}-{'unload' if unl else 'load'}"
                cases.append(Case(name, robot, tuple(t), tf, unl, ang))
    return cases


@dataclass
class ModelRun:
    model: str
    case: Case
    levels: np.ndarray
    tip: np.ndarray  # (steps, 4, 4)
    status: np.ndarray
    seconds: float
    shape: np.ndarray  # (N + 1, 3) ring origins at the top level [m]
    extra: dict = field(default_factory=dict)
    n_timed: int = 0  # solves timed in ``seconds`` (0: one sweep, len(levels))

    @property
    def rate_hz(self) -> float:
        """Solves per second of wall time over the timed solves."""
        return (self.n_timed or len(self.levels)) / self.seconds


def _tip_angle_deg(T: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(T[..., 2, 2], -1.0, 1.0)))


def _tip_differences(T_a: np.ndarray, T_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(angle between the tip axes [deg], tip distance [mm]) of two sweeps of tip poses."""
    angle, distance = tip_errors(T_a, T_b)
    return deg_from_rad(angle), mm_from_m(distance)


def run_case(
    model: str,
    case: Case,
    steps: int,
    robots: dict,
    options: dict | None = None,
    *,
    min_solves: int = 0,
    min_seconds: float = 0.0,
) -> ModelRun:
    """One model on one case's sweep (see the module docstring); ``options`` are passed to
    :func:`ccrobot.baselines.solve_model` (e.g. ``tol``, ``steps_per_beam``). The timed sweep
    is repeated while fewer than ``min_solves`` solves and less than ``min_seconds`` [s] have
    been timed (defaults: one sweep)."""
    robot = robots.setdefault(case.robot, load_robot(case.robot))
    top = np.asarray(case.tensions)
    levels = np.linspace(0.0, 1.0, steps + 1)[1:]
    if case.unloading:
        levels = levels[::-1]
    kw = {"unloading": case.unloading, **(options or {})}
    if case.tip_force is not None:
        kw["tip_force"] = np.asarray(case.tip_force)
    solve_model(model, robot, levels[0] * top, **kw)  # warm-up (compilation, caches)
    start = None
    if case.unloading:  # release after pulling in: start from the loading equilibrium
        kw_load = dict(kw, unloading=False)
        first = solve_model(model, robot, top, **kw_load)
        start = first if first.converged else None

    def sweep() -> tuple[list, list, object]:
        tips, stats, shape, prev = [], [], None, start
        for lam in levels:
            res = solve_model(model, robot, lam * top, x0=prev, **kw)
            if res.converged:
                prev = res
            tips.append(res.tip_pose)
            stats.append(int(res.status))
            if lam == 1.0:
                shape = res
        return tips, stats, shape

    t0 = time.perf_counter()
    tips, stats, shape = sweep()
    seconds = time.perf_counter() - t0
    n_timed = len(levels)
    while n_timed < min_solves and seconds < min_seconds:
        t0 = time.perf_counter()
        sweep()
        seconds += time.perf_counter() - t0
        n_timed += len(levels)
    pts = np.concatenate(
        [np.zeros((1, 3)), shape.T_base_beam_tip[:, :3, 3], shape.tip_pose[None, :3, 3]]
    )
    return ModelRun(
        model,
        case,
        levels,
        np.array(tips),
        np.array(stats),
        seconds,
        pts,
        extra=dict(options or {}),
        n_timed=n_timed,
    )


#: Most tension levels of one sweep (a level is one solve per model and case).
MAX_STEPS = 10_000


def compare_models(
    models=DEFAULT_MODELS,
    cases=None,
    steps: int = 10,
    *,
    min_solves: int = MIN_SOLVES,
    min_seconds: float = MIN_SECONDS,
    progress=None,
) -> list[ModelRun]:
    """Run every model on every case; returns the runs (see the module docstring). Rates:
    each timed over ``min_solves`` solves or ``min_seconds`` [s], whichever comes first;
    ``progress(done, total)`` after each run."""
    for m in models:
        if m not in MODELS:
            raise ValueError(f"model {m!r}: must be one of {', '.join(MODELS)}")
    if isinstance(steps, bool) or not isinstance(steps, int) or not 1 <= steps <= MAX_STEPS:
        raise ValueError(f"steps = {steps!r}: must be an integer in [1, {MAX_STEPS}]")
    cases = default_cases() if cases is None else cases
    robots: dict = {}
    jobs = [(m, c) for c in cases for m in models]
    runs = []
    for k, (m, c) in enumerate(jobs, start=1):
        runs.append(
            run_case(m, c, steps, robots, min_solves=min_solves, min_seconds=min_seconds)
        )
        if progress is not None:
            progress(k, len(jobs))
    return runs


def pair_table(runs: list[ModelRun]) -> list[dict]:
    """Pairwise tip differences per case: mean / max over the sweep."""
    rows = []
    by_case: dict = {}
    for r in runs:
        by_case.setdefault(r.case.name, []).append(r)
    for case, rs in by_case.items():
        for a, b in itertools.combinations(rs, 2):
            da, dp = _tip_differences(a.tip, b.tip)
            rows.append(
                {
                    "case": case,
                    "model_a": a.model,
                    "model_b": b.model,
                    "pos_diff_mean_mm": dp.mean(),
                    "pos_diff_max_mm": dp.max(),
                    "angle_diff_mean_deg": da.mean(),
                    "angle_diff_max_deg": da.max(),
                }
            )
    return rows


def timing_note(runs: list[ModelRun]) -> str:
    """How the rates were timed, in words (printed by ``ccrobot compare`` and in compare.md).

    >>> run = ModelRun("tbcm", default_cases()[0], np.ones(10), None, None, 0.004, None,
    ...                n_timed=110)
    >>> timing_note([run])
    'each model timed over its sweep repeated to >= 100 solves or >= 1 s (whichever came first): 110-110 solves in 0.004-0.004 s'
    """
    n = [r.n_timed or len(r.levels) for r in runs]
    t = [r.seconds for r in runs]
    return (
        f"each model timed over its sweep repeated to >= {MIN_SOLVES} solves or >= "
        f"{MIN_SECONDS:g} s (whichever came first): {min(n)}-{max(n)} solves in "
        f"{min(t):.3g}-{max(t):.3g} s"
    )


def model_table(runs: list[ModelRun], reference: str = "tbcm") -> list[dict]:
    ref = {r.case.name: r for r in runs if r.model == reference}
    rows = []
    for r in runs:
        top = r.tip[np.argmax(r.levels)]
        row = {
            "model": r.model,
            "case": r.case.name,
            "robot": r.case.robot,
            "rate_hz": r.rate_hz,
            "n_solves": len(r.levels),
            "timed_solves": r.n_timed or len(r.levels),
            "timed_s": r.seconds,
            "n_converged": int(np.sum(r.status == 0)),
            "worst_status": int(r.status.max()),
            "tip_x_mm": top[0, 3] * 1e3,
            "tip_y_mm": top[1, 3] * 1e3,
            "tip_z_mm": top[2, 3] * 1e3,
            "tip_angle_deg": float(_tip_angle_deg(top)),
        }
        if r.case.name in ref:
            q = ref[r.case.name]
            da, dp = _tip_differences(r.tip, q.tip)
            row[f"pos_diff_max_vs_{reference}_mm"] = dp.max()
            row[f"angle_diff_max_vs_{reference}_deg"] = da.max()
        rows.append(row)
    return rows


def _write_csv(path: Path, rows: list[dict]) -> None:
    with atomic_write(path, newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=list(rows[0]))
        wr.writeheader()
        for row in rows:
            wr.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})


def _markdown(rows: list[dict], cols: list[str]) -> str:
    out = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for row in rows:
        out.append(
            "| "
            + " | ".join(
                f"{row[c]:.3g}" if isinstance(row[c], float) else str(row[c]) for c in cols
            )
            + " |"
        )
    return "\n".join(out)


def comparison_outputs(runs_or_case_names, out: Path, figures: bool = True) -> list[Path]:
    """The files :func:`write_comparison` writes into ``out`` (runs or case names)."""
    names = [getattr(r, "case", r) for r in runs_or_case_names]
    names = [getattr(n, "name", n) for n in names]
    out = Path(out)
    paths = [out / "compare.csv", out / "compare_pairs.csv", out / "compare.md"]
    if figures:
        paths += [out / f"compare-plane{p}.png" for p in sorted({n.split("-")[0] for n in names})]
    return paths


def write_comparison(
    runs: list[ModelRun], out: Path, figures: bool = True, *, force: bool = True
) -> dict:
    """Write compare.csv (one row per model and case), compare_pairs.csv, compare.md and the
    overlay figures into ``out``; returns their paths. Each file is written atomically; with
    ``force`` False an existing one is an error (:class:`ccrobot.files.OutputExistsError`)
    before anything is written."""
    out = Path(out)
    check_outputs(comparison_outputs(runs, out, figures), force=force)
    out.mkdir(parents=True, exist_ok=True)
    mrows = model_table(runs)
    prows = pair_table(runs)
    _write_csv(out / "compare.csv", mrows)
    if prows:
        _write_csv(out / "compare_pairs.csv", prows)
    rates: dict = {}
    for r in runs:
        rates.setdefault(r.model, []).append(r.rate_hz)
    md = [
        "# Model comparison",
        "",
        "Rates: solves per second of wall time of warm-started sweeps on one thread, this run;"
        f" {timing_note(runs)}.",
        "",
        _markdown(mrows, [c for c in mrows[0] if c != "robot"]),
        "",
    ]
    if prows:
        md += [
            "## Pairwise tip differences (mean / max over the sweep)",
            "",
            _markdown(prows, list(prows[0])),
            "",
        ]
    md += ["## Median rate per model", "", "| model | median rate [Hz] |", "|---|---|"]
    md += [f"| {m} | {np.median(v):.0f} |" for m, v in rates.items()]
    write_text(out / "compare.md", "\n".join(md) + "\n")
    paths = {"csv": out / "compare.csv", "markdown": out / "compare.md"}
    if figures:
        from ccrobot.bench.compare_figures import plot_overlays

        paths["figures"] = plot_overlays(runs, out)
    return paths
