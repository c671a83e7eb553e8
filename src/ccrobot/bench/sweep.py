"""Design sweeps: robot-file keys varied over a grid or a random sample, each design point
evaluated (workspace sample, peak strain, tip stiffness) on a Dask cluster.

A sweep spec is a TOML file::

    robot = "dual"                # preset or robot file: the base design
    sample = "grid"               # "grid": every combination; "random": uniform draws;
                                  # "normal": Gaussian draws (Monte Carlo over a spread)
    points = 200                  # random and normal only
    seed = 0                      # random and normal only
    [keys]                        # robot-file keys (designer units); "segment.*." = all
    "segment.*.beam_depth_mm" = [0.20, 0.225, 0.25]   # grid: values; random: [low, high];
                                                      # normal: [mean, standard deviation]
    "cables.pitch_diameter_mm" = [2.4, 2.6, 2.8]
    [evaluate]
    max_tension_N = 6.0           # workspace sample: each cable alone at `levels` tensions
    levels = 4                    # up to max_tension_N, the others at pretension_N
    pretension_N = 0.3
    stiffness_force_N = 0.01      # tip stiffness: this lateral tip force at the pretension

Robots travel to the workers as their SI description (:class:`ccrobot.robot.Robot`, frozen
and picklable); each worker process keeps its compiled Solvers (:func:`_solver`, an LRU
cache per process) and solves each point's batch serially (no nested threads: the cluster
is the parallelism). A point whose robot file is invalid is reported with its error, not
dropped; a point with load cases that did not converge reports how many. ``sweep.json``
summarises each metric over the valid points (mean, standard deviation, 5 / 50 / 95 %
percentiles, min, max): for a ``normal`` sample, the metrics' spread under that of the keys.
A ``normal`` draw of an integer key (mean and deviation both integers) is rounded; a draw
outside a key's valid range is an invalid point like any other (kept, with its error).
"""

from __future__ import annotations

import copy
import csv
import functools
import itertools
import math
import os
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ccrobot.cluster import chunks, dask_client
from ccrobot.extras import require
from ccrobot.files import atomic_write, check_outputs, save_figure, write_text
from ccrobot.robot import Robot, load_robot
from ccrobot.robot.loading import robot_from_toml_dict
from ccrobot.robot.writing import toml_from_robot

__all__ = [
    "SweepSpec",
    "design_points",
    "evaluate_design",
    "load_spec",
    "run_sweep",
    "measure_scaling",
    "write_sweep",
]

SAMPLES = ("grid", "random", "normal")
EVALUATE_DEFAULTS = {
    "max_tension_N": 6.0,
    "levels": 4,
    "pretension_N": 0.3,
    "stiffness_force_N": 0.01,
}
MAX_POINTS = 100_000
SWEEP_FILES = ("sweep.csv", "sweep.json", "sweep.png")


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep spec (see the module docstring)."""

    robot: str
    sample: str
    keys: dict
    points: int
    seed: int
    evaluate: dict
    source: str = "<spec>"


def load_spec(path) -> SweepSpec:
    """Read and check a sweep spec file (ValueError naming the file, key and value)."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"sweep spec {str(path)!r}: not valid TOML: {exc}") from None
    return spec_from_dict(doc, str(path))


def spec_from_dict(doc: dict, source: str = "<spec>") -> SweepSpec:
    allowed = {"robot", "sample", "points", "seed", "keys", "evaluate"}
    bad = sorted(set(doc) - allowed)
    if bad:
        raise ValueError(f"{source}: unknown key(s) {bad}; allowed: {sorted(allowed)}")
    sample = doc.get("sample", "grid")
    if sample not in SAMPLES:
        raise ValueError(f"{source}: sample = {sample!r}: must be one of {', '.join(SAMPLES)}")
    keys = doc.get("keys")
    if not isinstance(keys, dict) or not keys:
        raise ValueError(f"{source}: [keys] must name at least one robot-file key")
    for k, v in keys.items():
        if not (
            isinstance(v, list)
            and v
            and all(isinstance(x, int | float) and not isinstance(x, bool) for x in v)
        ):
            raise ValueError(f"{source}: keys.{k} = {v!r}: must be a list of numbers")
        if sample == "random" and (len(v) != 2 or not v[0] < v[1]):
            raise ValueError(f"{source}: keys.{k} = {v!r}: a random sweep takes [low, high]")
        if sample == "normal" and (len(v) != 2 or not v[1] > 0):
            raise ValueError(
                f"{source}: keys.{k} = {v!r}: a normal sweep takes [mean, standard deviation > 0]"
            )
    points = doc.get("points", 0 if sample == "grid" else 100)
    if sample != "grid" and not (isinstance(points, int) and 1 <= points <= MAX_POINTS):
        raise ValueError(f"{source}: points = {points!r}: must be an integer in [1, {MAX_POINTS}]")
    seed = doc.get("seed", 0)
    if not isinstance(seed, int):
        raise ValueError(f"{source}: seed = {seed!r}: must be an integer")
    ev = dict(EVALUATE_DEFAULTS)
    given = doc.get("evaluate", {})
    if not isinstance(given, dict):
        raise ValueError(f"{source}: [evaluate] must be a table")
    for k, v in given.items():
        if k not in EVALUATE_DEFAULTS:
            raise ValueError(
                f"{source}: evaluate.{k}: unknown; allowed: {', '.join(EVALUATE_DEFAULTS)}"
            )
        if (
            isinstance(v, bool)
            or not isinstance(v, int | float)
            or not (math.isfinite(v) and v > 0)
        ):
            raise ValueError(f"{source}: evaluate.{k} = {v!r}: must be a number > 0")
        ev[k] = v
    if not (isinstance(ev["levels"], int) and 1 <= ev["levels"] <= 64):
        raise ValueError(
            f"{source}: evaluate.levels = {ev['levels']!r}: must be an integer in [1, 64]"
        )
    spec = SweepSpec(str(doc.get("robot", "dual")), sample, dict(keys), int(points), seed, ev,
                     source)  # fmt: skip
    if sample == "grid":  # counted, not built: a 10^12-point grid is refused at once
        n = math.prod(len(v) for v in keys.values())
        if n > MAX_POINTS:
            raise ValueError(f"{source}: the grid has {n} points: at most {MAX_POINTS}")
    doc0 = set_keys(_doc_of(load_robot(spec.robot)), {k: v[0] for k, v in keys.items()}, source)
    try:  # the key names exist (a value out of range is the point's own error)
        robot_from_toml_dict(doc0, f"{source} (first design point)")
    except ValueError as exc:
        if "unknown key" in str(exc):
            raise
    return spec


def design_values(spec: SweepSpec) -> list[dict]:
    """One dict key -> value per design point."""
    names = list(spec.keys)
    if spec.sample == "grid":
        return [
            dict(zip(names, combo, strict=True))
            for combo in itertools.product(*(spec.keys[k] for k in names))
        ]
    rng = np.random.default_rng(spec.seed)
    out = []
    draw = rng.uniform if spec.sample == "random" else rng.normal  # (low, high) | (mean, sd)
    for _ in range(spec.points):
        d = {}
        for k in names:
            a, b = spec.keys[k]
            v = float(draw(a, b))
            d[k] = int(round(v)) if isinstance(a, int) and isinstance(b, int) else v
        out.append(d)
    return out


METRICS = (
    "reach_mm",
    "workspace_area_mm2",
    "tip_z_min_mm",
    "peak_strain",
    "n_over_strain_limit",
    "stiffness_x_N_per_mm",
    "stiffness_y_N_per_mm",
)


def summarize(rows: list[dict]) -> dict:
    """Per metric over the valid points: n, mean, std, p5, p50, p95, min, max (None where no
    point has it)."""
    out = {}
    for m in METRICS:
        v = np.array([float(r[m]) for r in rows if not r.get("error") and m in r], float)
        v = v[np.isfinite(v)]
        if v.size == 0:
            out[m] = None
            continue
        p5, p50, p95 = np.percentile(v, [5, 50, 95])
        out[m] = {
            "n": int(v.size),
            "mean": float(v.mean()),
            "std": float(v.std(ddof=1)) if v.size > 1 else 0.0,
            "p5": float(p5),
            "p50": float(p50),
            "p95": float(p95),
            "min": float(v.min()),
            "max": float(v.max()),
        }
    return out


def _doc_of(robot: Robot) -> dict:
    return tomllib.loads(toml_from_robot(robot))


def set_keys(doc: dict, values: dict, source: str = "<spec>") -> dict:
    """``doc`` (a parsed robot file) with the dotted keys set: ``outer_diameter_mm``,
    ``material.E_GPa``, ``cables.mu``, ``segment.A.beam_depth_mm``, ``segment.*.X``."""
    for key, v in values.items():
        parts = key.split(".")
        if len(parts) == 1:
            tables = [doc]
        elif parts[0] == "segment" and len(parts) == 3:
            segs = doc["segment"]
            tables = segs if parts[1] == "*" else [s for s in segs if s.get("name") == parts[1]]
            if not tables:
                raise ValueError(
                    f"{source}: key {key!r}: no segment named {parts[1]!r} "
                    f"(segments: {', '.join(s.get('name', '?') for s in segs)})"
                )
        elif len(parts) == 2 and parts[0] in ("material", "cables", "ft_sensor"):
            tables = [doc[parts[0]]]
        else:
            raise ValueError(
                f"{source}: key {key!r}: must be TOPKEY, material.KEY, cables.KEY "
                "or segment.NAME.KEY (NAME or *)"
            )
        for t in tables:
            t[parts[-1]] = v  # an unknown key is refused by the robot-file loader
    return doc


def design_points(spec: SweepSpec) -> list[tuple[dict, Robot | str]]:
    """(values, Robot or the error message) per design point: invalid designs are kept with
    their reason (e.g. a pitch radius outside the tube)."""
    base = _doc_of(load_robot(spec.robot))
    out = []
    for k, vals in enumerate(design_values(spec)):
        doc = set_keys(copy.deepcopy(base), vals, spec.source)
        doc["name"] = f"{spec.robot}-sweep-{k}"
        try:
            out.append((vals, robot_from_toml_dict(doc, f"design point {k}")))
        except ValueError as exc:
            out.append((vals, str(exc)))
    return out


@functools.lru_cache(maxsize=32)
def _solver(robot: Robot):
    """The worker's compiled Solver of ``robot`` (kept per process)."""
    from ccrobot.statics import Solver

    return Solver(robot, full_output=False)


def evaluate_design(robot: Robot, evaluate: dict) -> dict:
    """Workspace sample, peak strain and tip stiffness of one design (one batch solve).

    Workspace: each cable alone at ``levels`` tensions up to ``max_tension_N`` (the others at
    ``pretension_N``): reach (largest lateral tip offset) [mm], area of the convex hull of the
    tip's lateral positions [mm^2], lowest tip height [mm]. Peak strain: the largest beam
    surface strain over those cases, and how many pass the robot's strain limit. Tip
    stiffness: lateral tip force ``stiffness_force_N`` along x and y at the pretension,
    force / tip displacement [N/mm]."""
    t0, c0 = time.perf_counter(), time.process_time()
    ev = {**EVALUATE_DEFAULTS, **evaluate}
    L, T, p = int(ev["levels"]), float(ev["max_tension_N"]), float(ev["pretension_N"])
    levels = np.linspace(T / L, T, L)
    ten = np.full((8 * L + 3, 8), p)
    for a in range(8):
        ten[a * L : (a + 1) * L, a] = levels
    F = float(ev["stiffness_force_N"])
    tf = np.zeros((len(ten), 3))
    tf[-2, 0], tf[-1, 1] = F, F
    res = _solver(robot).solve(ten, tip_force=tf, parallel=False)
    ok = np.asarray(res.status) == 0
    xy = res.tip_pose[: 8 * L, :2, 3] * 1e3
    okw = ok[: 8 * L]
    area = float("nan")
    if okw.sum() >= 3:
        from scipy.spatial import ConvexHull, QhullError

        try:
            area = float(ConvexHull(xy[okw]).volume)
        except QhullError:
            area = 0.0
    d0 = res.tip_pose[-3, :3, 3]
    kx = F / (np.linalg.norm(res.tip_pose[-2, :3, 3] - d0) * 1e3)
    ky = F / (np.linalg.norm(res.tip_pose[-1, :3, 3] - d0) * 1e3)
    strain = np.max(res.peak_strain, axis=-1)
    return {
        "reach_mm": float(np.max(np.linalg.norm(xy[okw], axis=1))) if okw.any() else math.nan,
        "workspace_area_mm2": area,
        "tip_z_min_mm": float(np.min(res.tip_pose[: 8 * L, 2, 3][okw]) * 1e3)
        if okw.any()
        else math.nan,
        "peak_strain": float(np.max(strain[ok])) if ok.any() else math.nan,
        "n_over_strain_limit": int(np.sum(strain[ok] > robot.material.strain_limit)),
        "stiffness_x_N_per_mm": float(kx) if ok[-3] and ok[-2] else math.nan,
        "stiffness_y_N_per_mm": float(ky) if ok[-3] and ok[-1] else math.nan,
        "n_failed": int(np.sum(~ok)),
        "seconds": time.perf_counter() - t0,
        "cpu_seconds": time.process_time() - c0,
    }


def evaluate_designs(robots: list, evaluate: dict) -> list[dict]:
    """:func:`evaluate_design` of each robot of a chunk (one task on a worker: a few design
    points per task keep the scheduler's per-task cost small against the work)."""
    return [evaluate_design(r, evaluate) for r in robots]


def _warm() -> str:
    """Run on each worker before timing: imports and loads the compiled kernels."""
    evaluate_design(load_robot("single"), {"levels": 1})
    return str(os.getpid())


def _rows(points, results) -> list[dict]:
    rows = []
    for k, ((vals, robot), r) in enumerate(zip(points, results, strict=True)):
        row = {"point": k, **vals}
        if isinstance(robot, str):
            row.update({"error": robot})
        else:
            row.update(r)
            row["error"] = ""
        rows.append(row)
    return rows


def run_sweep(
    spec: SweepSpec,
    *,
    scheduler: str | None = None,
    workers: int = 2,
    timeout: float | None = None,
    progress=None,
    client=None,
) -> list[dict]:
    """Evaluate every design point of ``spec`` on a Dask cluster: ``client`` (an open
    ``distributed.Client``), else the scheduler at ``scheduler`` (``tcp://host:port``), else a
    LocalCluster of ``workers`` processes; ``workers=0`` runs in this process (no Dask).
    ``progress(done, total)`` after each point; ``timeout`` [s] bounds the whole gather
    (TimeoutError). Returns one row per point (keys, metrics, ``error``)."""
    points = design_points(spec)
    valid = [(k, r) for k, (_, r) in enumerate(points) if not isinstance(r, str)]
    results: list = [None] * len(points)
    if workers == 0 and client is None and scheduler is None:
        for n, (k, r) in enumerate(valid):
            results[k] = evaluate_design(r, spec.evaluate)
            if progress:
                progress(n + 1, len(valid))
        return _rows(points, results)
    require("distributed", "cluster", "a sweep on Dask (--workers 0 runs it here)")
    from distributed import as_completed

    with dask_client(client, scheduler, workers) as client:
        n_workers = max(1, len(client.scheduler_info().get("workers", {})))
        parts = chunks(valid, n_workers)
        futs = [
            client.submit(evaluate_designs, [r for _, r in c], spec.evaluate, pure=False)
            for c in parts
        ]
        index = {f.key: c for f, c in zip(futs, parts, strict=True)}
        done = 0
        deadline = None if timeout is None else time.monotonic() + timeout
        for f in as_completed(futs, timeout=timeout):
            rows = f.result(
                timeout=None if deadline is None else max(deadline - time.monotonic(), 0.1)
            )
            for (k, _), r in zip(index[f.key], rows, strict=True):
                results[k] = r
            done += len(rows)
            if progress:
                progress(done, len(valid))
    return _rows(points, results)


def measure_scaling(
    spec: SweepSpec, workers=(1, 2), *, repeats: int = 3, timeout: float = 600
) -> dict:
    """Wall time of the whole sweep on LocalClusters of each worker count, after each
    worker has warmed up (imports, compiled kernels); the best of ``repeats`` runs (the
    machine is shared: the least disturbed run), every run kept in ``runs``. The ratio of the
    best times is the scaling."""
    from distributed import wait

    out = {
        "points": len(design_values(spec)),
        "cpu_count": os.cpu_count(),
        "load_before": list(os.getloadavg()),
        "seconds": {},
        "runs": {},
    }
    valid = [r for _, r in design_points(spec) if not isinstance(r, str)]
    for n in workers:
        with dask_client(None, None, n) as client:
            client.run(_warm)
            runs, cpu = [], []
            for _ in range(repeats):
                t0 = time.perf_counter()
                futs = [
                    client.submit(evaluate_designs, c, spec.evaluate, pure=False)
                    for c in chunks(valid, n)
                ]
                wait(futs, timeout=timeout)
                rows = [r for chunk in client.gather(futs) for r in chunk]
                runs.append(time.perf_counter() - t0)
                cpu.append(sum(r["cpu_seconds"] for r in rows))
            out["runs"][n] = runs
            out["seconds"][n] = min(runs)
            # CPU the workers got per second of wall time: the cores the machine gave them
            out.setdefault("cores_used", {})[n] = cpu[int(np.argmin(runs))] / min(runs)
    out["load_after"] = list(os.getloadavg())
    if 1 in out["seconds"]:
        out["speedup"] = {n: out["seconds"][1] / s for n, s in out["seconds"].items()}
    return out


def _fmt(v):
    return f"{v:.6g}" if isinstance(v, float) else v


def write_sweep(
    rows: list[dict], spec: SweepSpec, out, *, force: bool = False, extra: dict | None = None
) -> None:
    """``sweep.csv`` (one row per design point), ``sweep.json`` (the spec and the run) and
    ``sweep.png`` (each metric against the first key)."""
    import json

    out = Path(out)
    check_outputs([out / n for n in SWEEP_FILES], force=force)
    out.mkdir(parents=True, exist_ok=True)
    fields = list(dict.fromkeys(k for r in rows for k in r))
    with atomic_write(out / "sweep.csv", newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=fields)
        wr.writeheader()
        for r in rows:
            wr.writerow({k: _fmt(r.get(k, "")) for k in fields})
    doc = {
        "spec": {
            "robot": spec.robot,
            "sample": spec.sample,
            "keys": spec.keys,
            "points": len(rows),
            "seed": spec.seed,
            "evaluate": spec.evaluate,
        },
        "n_invalid": sum(bool(r.get("error")) for r in rows),
        "n_with_failed_cases": sum(int(r.get("n_failed", 0) or 0) > 0 for r in rows),
        "summary": summarize(rows),
        **(extra or {}),
    }
    write_text(out / "sweep.json", json.dumps(doc, indent=1, default=float) + "\n")
    _plot(rows, spec, out)


def _plot(rows, spec, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    key = next(iter(spec.keys))
    other = list(spec.keys)[1:]
    metrics = ("reach_mm", "workspace_area_mm2", "peak_strain", "stiffness_x_N_per_mm")
    good = [r for r in rows if not r.get("error")]
    fig, axes = plt.subplots(1, len(metrics), figsize=(2.7 * len(metrics), 2.6))
    c = [r[other[0]] for r in good] if other else None
    for ax, m in zip(axes, metrics, strict=True):
        kw = {"c": c, "cmap": "viridis"} if c is not None else {}
        sc = ax.scatter([r[key] for r in good], [r[m] for r in good], s=8, **kw)
        ax.set_xlabel(key, fontsize=7)
        ax.set_ylabel(m, fontsize=7)
        ax.tick_params(labelsize=7)
    if other:
        fig.colorbar(sc, ax=axes[-1]).set_label(other[0], fontsize=7)
    fig.tight_layout()
    try:
        save_figure(fig, out / "sweep.png", dpi=90)
    finally:
        plt.close(fig)
