"""Table 2 of the paper regenerated on the simulated bench: scoring, table, figures.

As in the paper, each model is fed the *measured* tensions (the gauge chain's calibrated
estimate, sampled at each tracker frame), the loading/unloading flag from the commanded
motion direction and the known tip weight (a dead tip force), on the *preset* robot (not the
truth robot), and scored against the tracker's tip pose:

* angle error: angle between the model's and the tracker's tip axes (z of the tip frame) [deg]
* position error: distance between the tip positions [mm]

mean and max over every tracker frame of the run. A model's rate is the number of solves per
second of that same warm-started sweep (one thread, after one warm-up solve). A solve that did
not converge still counts in the errors (its last iterate) and is reported in ``n_failed``; a
non-finite prediction cannot be scored and is counted in ``n_unscored``. Tracker frames
interpolated from a truth knot that did not converge are left out (``n_truth_not_converged``).
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ccrobot.baselines import solve_model
from ccrobot.files import atomic_write, check_outputs, write_text
from ccrobot.frames import Recording, Stream
from ccrobot.metrics import tip_errors
from ccrobot.robot import load_robot
from ccrobot.twin.protocols import TABLE2_CASES, get_protocol, run_protocol
from ccrobot.twin.sessions import validate_session, write_session
from ccrobot.units import deg_from_rad, mm_from_m

from .table2_identify import (  # re-exported: the identified row's parts
    IDENTIFY_ON,
    error_budget,
    identify_robots,
    identify_targets,
    write_identified,
)

__all__ = [
    "COLUMNS",
    "IDENTIFY_ON",
    "PAPER_NAMES",
    "TABLE2_MODELS",
    "ModelScore",
    "error_budget",
    "identify_robots",
    "identify_targets",
    "Table2Run",
    "markdown_table",
    "model_inputs",
    "run_table2",
    "score_model",
    "targets",
    "truth_valid",
    "write_outputs",
]

TABLE2_MODELS = ("tbcm", "tbcm_ng", "bcm_sm", "crm_sm", "crm", "eb_sm")
PAPER_NAMES = {
    "tbcm": "This",
    "tbcm_identified": "This (identified)",
    "tbcm_ng": "This(NG)",
    "bcm_sm": "BCM(SM)",
    "crm_sm": "CRM(SM)",
    "crm": "CRM",
    "eb_sm": "EB(SM)",
}
COLUMNS = (
    "case",
    "load_g",
    "model",
    "angle_mean_deg",
    "angle_max_deg",
    "pos_mean_mm",
    "pos_max_mm",
    "rate_hz",
)


@dataclass(frozen=True, eq=False)
class ModelScore:
    """One model on one session: inputs at the tracker frames and the predictions."""

    model: str
    case: str
    load_g: float
    travel: np.ndarray
    tip_model: np.ndarray
    tip_ref: np.ndarray
    status: np.ndarray
    seconds: float
    shapes: dict = field(default_factory=dict)
    n_excluded: int = 0

    @property
    def errors(self) -> tuple[np.ndarray, np.ndarray]:
        """(angle [deg], position [mm]) per tracker frame: the table's units."""
        angle, distance = tip_errors(self.tip_model, self.tip_ref)
        return deg_from_rad(angle), mm_from_m(distance)

    @property
    def rate_hz(self) -> float:
        return len(self.status) / self.seconds

    def row(self) -> dict:
        ang, pos = self.errors
        ok = np.isfinite(ang) & np.isfinite(pos)  # a non-finite prediction cannot be scored
        ang, pos = (ang[ok], pos[ok]) if ok.any() else (np.array([np.nan]), np.array([np.nan]))
        return {
            "case": self.case,
            "load_g": self.load_g,
            "model": self.model,
            "angle_mean_deg": float(ang.mean()),
            "angle_max_deg": float(ang.max()),
            "pos_mean_mm": float(pos.mean()),
            "pos_max_mm": float(pos.max()),
            "rate_hz": self.rate_hz,
            "n_samples": int(len(self.status)),
            "n_failed": int(np.sum(self.status != 0)),
            "n_unscored": int(np.sum(~ok)),
            "n_truth_not_converged": self.n_excluded,
        }


def model_inputs(session: Recording):
    """Per tracker frame: measured tensions (n, 8) [N] (latest gauge sample at or before the
    frame), unloading flags (n,) from the commanded direction, travel [m], tracker poses
    (n, 4, 4) [m]."""
    trk, g, cmd = session["tracker"], session["gauges"], session["command"]
    t = trk.time
    i = np.clip(np.searchsorted(g.time, t, side="right") - 1, 0, len(g.time) - 1)
    tens = np.nan_to_num(np.clip(g["tension"][i], 0.0, None), nan=0.0)
    j = np.clip(np.searchsorted(cmd.time, t, side="right") - 1, 0, len(cmd.time) - 1)
    d = cmd["direction"]
    unl = np.zeros(len(t), dtype=bool)
    last = 0
    k = 0
    for n, jj in enumerate(j):  # the direction of the last motion (rests keep it)
        while k <= jj:
            if d[k] != 0:
                last = d[k]
            k += 1
        unl[n] = last < 0
    return tens, unl, cmd["travel"][j], np.array(trk["T_base_tip"])


def truth_valid(session: Recording, time) -> np.ndarray:
    """True where ``time`` [s] lies between (or on) truth knots that both converged: frames
    interpolated from a truth knot that did not converge are not scored."""
    tk, ok = session["truth"].time, session["truth"]["status"] == 0
    t = np.asarray(time, dtype=float)
    k0 = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, len(tk) - 1)
    k1 = np.clip(np.searchsorted(tk, t, side="left"), 0, len(tk) - 1)
    return ok[k0] & ok[k1]


FRICTION_LAWS = ("memory", "paper")


def score_model(model: str, session: Recording, robot=None, shape_frames=(),
                friction: str = "memory") -> ModelScore:
    """Run ``model`` over a session's tracker frames (those with a converged truth),
    warm-started, timed.

    ``friction="memory"`` (default, as the truth): each frame is solved with capstan friction
    with memory of the previous frame's result (``previous=``); ``"paper"``: the paper's law,
    loading or unloading by the commanded direction of each frame."""
    if friction not in FRICTION_LAWS:
        raise ValueError(f"friction = {friction!r}: must be one of {', '.join(FRICTION_LAWS)}")
    memory = friction == "memory"
    robot = robot or load_robot(session.meta["robot"])
    tens, unl, travel, T_ref = model_inputs(session)
    valid = truth_valid(session, session["tracker"].time)
    index = np.flatnonzero(valid)
    shape_frames = {int(np.searchsorted(index, f)) for f in shape_frames}
    tens, unl, travel, T_ref = tens[valid], unl[valid], travel[valid], T_ref[valid]
    tf = np.asarray(session.meta["tip_force_N"], dtype=float)
    kw = {"tip_force": tf} if np.any(tf) else {}
    solve_model(model, robot, tens[0], **kw)  # warm-up: compilation, caches
    tips, stats, shapes = [], [], {}
    prev = None
    t0 = time.perf_counter()
    for n in range(len(tens)):
        if memory:
            res = solve_model(model, robot, tens[n], x0=prev, previous=prev, **kw)
        else:
            res = solve_model(model, robot, tens[n], unloading=bool(unl[n]), x0=prev, **kw)
        if res.converged:
            prev = res
        tips.append(res.tip_pose)
        stats.append(int(res.status))
        if n in shape_frames:
            shapes[n] = res
    seconds = time.perf_counter() - t0
    pts = {  # backbone points [m]: base, beam tips, tip
        n: np.concatenate([np.zeros((1, 3)), r.T_base_beam_tip[:, :3, 3], r.tip_pose[None, :3, 3]])
        for n, r in shapes.items()
    }
    return ModelScore(
        model,
        session.meta["case"],
        float(session.meta["load_g"]),
        travel,
        np.array(tips),
        T_ref,
        np.array(stats),
        seconds,
        pts,
        int(np.sum(~valid)),
    )


@dataclass(frozen=True, eq=False)
class Table2Run:
    rows: list
    rows_noise_free: list
    scores: list
    sessions: dict
    seconds: float
    identified: dict = field(default_factory=dict)  # robot name -> (IdentifyResult, FitData)


def run_table2(
    cases=TABLE2_CASES,
    models=TABLE2_MODELS,
    *,
    seed: int = 0,
    quick: bool = False,
    noise_free: bool = True,
    out: str | Path | None = None,
    log=None,
    force: bool = True,
    friction: str = "memory",
    identify: bool = False,
    identify_seed: int | None = None,
    identify_on: str = "same-robot",
    progress=None,
) -> Table2Run:
    """Simulate every case, score every model (with and without sensor noise), write the
    table (``table2.csv``, ``table2.md``, ``table2_noise_free.csv``), the sessions and the
    figures to ``out``.

    ``identify``: add the row "This (identified)" (``tbcm_identified``): the TBCM on the
    robot identified (:func:`identify_robots`) on the same cases recorded with
    ``identify_seed`` (default ``seed + 1``), never on the scored sessions.
    ``progress(done, total)`` after each case's simulation and each model's scoring."""
    for c in cases:
        get_protocol(c)
    for m in models:
        if m not in PAPER_NAMES:
            raise ValueError(f"model {m!r}: must be one of {', '.join(PAPER_NAMES)}")
    t_start = time.perf_counter()
    rows, rows_nf, scores, sessions = [], [], [], {}
    robots: dict = {}
    identified = {}
    if identify:
        identified = identify_robots(
            cases, seed=seed, train_seed=seed + 1 if identify_seed is None else identify_seed,
            identify_on=identify_on, quick=quick, log=log)
    n_runs = len(models) + (1 if identify else 0)
    total, done = len(cases) * (1 + n_runs * (2 if noise_free else 1)), 0

    def step() -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, total)

    for case in cases:
        s = run_protocol(case, seed=seed, quick=quick)
        sessions[case] = s
        step()
        robot = robots.setdefault(s.meta["robot"], load_robot(s.meta["robot"]))
        frames = tuple(
            int(np.argmin(np.abs(s["tracker"].time - s["truth"].time[k])))
            for k in _shape_knots(s)
        )
        runs = [(m, m, robot) for m in models]
        if s.meta["robot"] in identified:
            runs.append(("tbcm", "tbcm_identified", identified[s.meta["robot"]][0].robot))
        for m, key, rob in runs:
            sc = score_model(m, s, rob, frames, friction=friction)
            if key != m:
                sc = replace(sc, model=key)
            scores.append(sc)
            rows.append(sc.row())
            step()
            if log:
                r = rows[-1]
                log(
                    f"{case:6s} {key:7s} pos {r['pos_mean_mm']:.3f}/{r['pos_max_mm']:.3f} mm "
                    f"angle {r['angle_mean_deg']:.2f}/{r['angle_max_deg']:.2f} deg "
                    f"{r['rate_hz']:.0f} Hz failed {r['n_failed']}"
                )
        if noise_free:
            s0 = _noise_free_twin(s, case, seed, quick)
            sessions[case + "-noise-free"] = s0
            for m, key, rob in runs:
                r0 = score_model(m, s0, rob, friction=friction).row()
                rows_nf.append(dict(r0, model=key))
                step()
    run = Table2Run(rows, rows_nf, scores, sessions, time.perf_counter() - t_start, identified)
    if out is not None:
        write_outputs(run, Path(out), force=force)
    return run


def _shape_knots(s: Recording) -> tuple[int, int]:
    """Truth knots at half and full travel of the first loading stroke."""
    tr = s["truth"]["travel"]
    top = int(np.argmax(tr))
    half = int(np.argmin(np.abs(tr[: top + 1] - tr[top] / 2)))
    return half, top


def _noise_free_twin(s: Recording, case: str, seed: int, quick: bool) -> Recording:
    """The same truth with ideal sensors, sampled at the truth knots (model error only)."""
    tr = s["truth"]
    # scored exactly at the truth knots: no interpolation, no sensor
    gauges = Stream(tr.time, {"tension": tr["tension"], "known_state": tr["travel"] == 0})
    tracker = Stream(tr.time, {"T_base_tip": tr["T_base_tip"]})
    streams = dict(s.streams, gauges=gauges, tracker=tracker)
    return validate_session(Recording(s.kind, streams, dict(s.meta, sensor_noise=False)))


def _fmt(v):
    return f"{v:.6g}" if isinstance(v, float) else v


def write_csv(path: Path, rows: list) -> None:
    with atomic_write(path, newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=list(rows[0]))
        wr.writeheader()
        for r in rows:
            wr.writerow({k: _fmt(v) for k, v in r.items()})


def markdown_table(rows: list) -> str:
    """Table-2-shaped Markdown: one line per case, load and model."""
    out = [
        "| case | load | model | angle mean | angle max | pos mean | pos max | rate |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        out.append(
            f"| {r['case'].split('-')[0]} | {r['load_g']:.0f} g | "
            f"{PAPER_NAMES.get(r['model'], r['model'])} | {r['angle_mean_deg']:.2f} deg | "
            f"{r['angle_max_deg']:.2f} deg | {r['pos_mean_mm']:.2f} mm | "
            f"{r['pos_max_mm']:.2f} mm | {_rate(r['rate_hz'])} |"
        )
    return "\n".join(out)


def _rate(hz: float) -> str:
    return f"{hz / 1e3:.1f} kHz" if hz >= 1e3 else f"{hz:.0f} Hz"


def targets(rows: list) -> list[dict]:
    """Per case: tbcm mean position error vs CRM(SM) + 0.1 mm, and the rate ratio."""
    out = []
    by = {(r["case"], r["model"]): r for r in rows}
    for case in dict.fromkeys(r["case"] for r in rows):
        a, b = by.get((case, "tbcm")), by.get((case, "crm_sm"))
        if a and b:
            out.append(
                {
                    "case": case,
                    "tbcm_pos_mean_mm": a["pos_mean_mm"],
                    "crm_sm_pos_mean_mm": b["pos_mean_mm"],
                    "accuracy_met": a["pos_mean_mm"] <= b["pos_mean_mm"] + 0.1,
                    "rate_ratio": a["rate_hz"] / b["rate_hz"],
                    "rate_met": a["rate_hz"] >= 50 * b["rate_hz"],
                }
            )
    return out


#: The fixed file names :func:`write_outputs` writes (plus ``sessions/<case>.h5``).
TABLE2_FILES = (
    "table2.csv", "table2_full.csv", "table2_noise_free.csv", "targets.csv", "table2.md",
    "twin-shapes.png", "twin-error-vs-travel.png",
)  # fmt: skip


def write_outputs(run: Table2Run, out: Path, *, force: bool = True) -> None:
    """Write the tables, sessions and figures of ``run`` into ``out``, each file atomically;
    with ``force`` False an existing output is an error before anything is written."""
    from ccrobot.identify.report import REPORT_FILES

    out = Path(out)
    names = [out / n for n in TABLE2_FILES] + [out / "sessions" / f"{n}.h5" for n in run.sessions]
    if run.identified:
        names += [out / "identify_targets.csv", out / "identify_error_budget.csv"]
    for rname in run.identified:
        names.append(out / "identified" / f"{rname}-identified.toml")
        names += [out / "identified" / rname / n for n in REPORT_FILES]
    check_outputs(names, force=force)
    out.mkdir(parents=True, exist_ok=True)
    keep = [{k: r[k] for k in COLUMNS} for r in run.rows]
    write_csv(out / "table2.csv", keep)
    write_csv(out / "table2_full.csv", run.rows)
    if run.rows_noise_free:
        write_csv(
            out / "table2_noise_free.csv", [{k: r[k] for k in COLUMNS} for r in run.rows_noise_free]
        )
    tg = targets(run.rows)
    if tg:
        write_csv(out / "targets.csv", tg)
    if run.identified:
        write_identified(run, out, force=force)
    md = [
        "# Table 2 on the simulated bench (simulated experiments, not measurements)",
        "",
        "With sensor noise (measured tensions from the gauge chain, tracker noise):",
        "",
        markdown_table(run.rows),
        "",
    ]
    if run.rows_noise_free:
        md += [
            "Noise-free sensors (model error only):",
            "",
            markdown_table(run.rows_noise_free),
            "",
        ]
    md += [f"Wall time of the run: {run.seconds:.0f} s."]
    if run.identified:
        import os

        parts = [f"{k} {r.seconds:.0f} s on {len(r.sessions)} sessions ({r.n_frames} frames, "
                 f"{r.n_evaluations} batch solves)" for k, (r, _) in run.identified.items()]
        total = sum(r.seconds for r, _ in run.identified.values())
        md += ["", f"Identification (This (identified), on the same cases recorded with "
               f"another seed): {total:.0f} s in all: {'; '.join(parts)}; load average at "
               f"the end {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores."]
    write_text(out / "table2.md", "\n".join(md) + "\n")
    sdir = out / "sessions"
    for name, s in run.sessions.items():
        write_session(s, sdir / f"{name}.h5")
    from ccrobot.bench.table2_figures import plot_figures

    plot_figures(run, out)
