"""Outputs of an identification: the robot file with provenance, ``identify.json``, a
held-out error table and before/after figures. Every file is written atomically."""

from __future__ import annotations

import csv
import datetime
import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from ccrobot.files import atomic_write, check_outputs, save_figure, write_text
from ccrobot.identify.data import FitData
from ccrobot.identify.fit import IdentifyResult, predict
from ccrobot.robot.writing import toml_from_robot

__all__ = ["REPORT_FILES", "heldout_rows", "robot_file_text", "write_report"]

REPORT_FILES = (
    "identify.json",
    "heldout.csv",
    "heldout.md",
    "tip-error-before-after.png",
    "parameters.png",
)


def _num(v) -> float | None:
    v = float(v)
    return v if np.isfinite(v) else None


def robot_file_text(
    result: IdentifyResult, name: str | None = None, date: str | None = None, note: str = ""
) -> str:
    """The identified robot's TOML, with the provenance in its comment lines (``note``: one
    more, e.g. the multi-start's)."""
    date = date or datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    lines = [
        f"Identified by `ccrobot identify` on {date} from the robot {result.prior.name!r}.",
        f"Sessions ({result.n_frames} tracker frames): {', '.join(result.sessions)}.",
        f"Fit: {'converged' if result.converged else 'NOT converged'} ({result.message}); "
        f"mean tip error {result.residual_stats['before']['pos_mean_mm']:.3f} -> "
        f"{result.residual_stats['after']['pos_mean_mm']:.3f} mm on these sessions.",
        *([note] if note else []),
        "Parameters (prior -> value +- one standard error, file units):",
    ]
    for row in result.summary():
        if row["fitted"]:
            lines.append(
                f"  {row['name']} ({row['key']}): {row['prior']:.6g} -> "
                f"{row['value']:.6g} +- {row['standard_error']:.2g} {row['unit']}"
                + (" (on its bound: not determined by the data)" if row["at_bound"] else "")
            )
        else:
            lines.append(
                f"  {row['name']} ({row['key']}): held at {row['prior']:.6g} "
                f"{row['unit']}: {row['held_because']}"
            )
    desc = f"{result.prior.description} (identified from {len(result.sessions)} sessions)"
    robot = replace(
        result.robot, name=name or f"{result.prior.name}-identified", description=desc.strip()
    )
    return toml_from_robot(robot, lines)


def heldout_rows(result: IdentifyResult, data: FitData) -> list[dict]:
    """Per session of ``data``: mean and max tip position [mm] and angle [deg] errors of the
    prior and of the identified robot (friction with memory, as the fit)."""
    rows = []
    preds = {
        k: predict(r, data) for k, r in (("prior", result.prior), ("identified", result.robot))
    }
    for s, name in enumerate(data.names):
        m = data.session == s
        row = {"session": name, "n_frames": int(m.sum())}
        for k, (tip, status) in preds.items():
            T = data.T_meas[m]
            d = np.linalg.norm(tip[m, :3, 3] - T[:, :3, 3], axis=1) * 1e3
            c = np.clip(np.sum(tip[m, :3, 2] * T[:, :3, 2], axis=1), -1, 1)
            a = np.degrees(np.arccos(c))
            row.update(
                {
                    f"{k}_pos_mean_mm": float(d.mean()),
                    f"{k}_pos_max_mm": float(d.max()),
                    f"{k}_angle_mean_deg": float(a.mean()),
                    f"{k}_n_failed": int(np.sum(status[m] != 0)),
                }
            )
        rows.append(row)
    return rows


def _json(result: IdentifyResult, heldout: list[dict]) -> dict:
    fitted = [p.name for p, f in zip(result.parameters, result.fitted, strict=True) if f]
    return {
        "format": "ccrobot.identify",
        "format_version": 1,
        "prior_robot": result.prior.name,
        "sessions": list(result.sessions),
        "n_frames": result.n_frames,
        "converged": result.converged,
        "message": result.message,
        "seconds": result.seconds,
        "batch_solves": result.n_evaluations,
        "options": result.options,
        "parameters": [
            {k: (_num(v) if isinstance(v, float | np.floating) else v) for k, v in row.items()}
            for row in result.summary()
        ],
        "fit_variables": {
            p.name: {
                "prior": _num(x0),
                "value": _num(x),
                "standard_error": _num(se),
                "lower": p.lower,
                "upper": p.upper,
            }
            for p, x0, x, se in zip(
                result.parameters, result.x_prior, result.x, result.standard_error, strict=True
            )
        },
        "identifiability": {
            "fitted": fitted,
            "held": result.held,
            "singular_values_scaled": [_num(v) for v in result.singular_values],
            "correlation": [[_num(v) for v in r] for r in np.atleast_2d(result.correlation)],
        },
        "residuals": result.residual_stats,
        "heldout": heldout,
    }


def _write_csv(path: Path, rows: list[dict]) -> None:
    with atomic_write(path, newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=list(rows[0]))
        wr.writeheader()
        for r in rows:
            wr.writerow({k: f"{v:.6g}" if isinstance(v, float) else v for k, v in r.items()})


def _markdown(rows: list[dict], what: str) -> str:
    out = [
        f"# Tip errors on the {what} sessions: prior robot vs identified robot",
        "",
        "| session | frames | prior pos mean / max | identified pos mean / max | "
        "prior angle mean | identified angle mean |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        out.append(
            f"| {r['session']} | {r['n_frames']} | {r['prior_pos_mean_mm']:.3f} / "
            f"{r['prior_pos_max_mm']:.3f} mm | {r['identified_pos_mean_mm']:.3f} / "
            f"{r['identified_pos_max_mm']:.3f} mm | {r['prior_angle_mean_deg']:.2f} deg"
            f" | {r['identified_angle_mean_deg']:.2f} deg |"
        )
    return "\n".join(out) + "\n"


def write_report(
    result: IdentifyResult,
    folder,
    train: FitData,
    validate: FitData | None = None,
    *,
    force: bool = False,
    starts: list[dict] | None = None,
) -> list[dict]:
    """Write ``identify.json``, ``heldout.csv`` / ``.md`` (on ``validate``, else on the
    training sessions, marked so) and the figures into ``folder``; returns the table rows.
    ``starts``: a multi-start run's rows (:meth:`MultiStartResult.rows`), kept in the json."""
    folder = Path(folder)
    check_outputs([folder / n for n in REPORT_FILES], force=force)
    data = validate if validate is not None else train
    rows = heldout_rows(result, data)
    for r in rows:
        r["role"] = "held-out" if validate is not None else "training"
    folder.mkdir(parents=True, exist_ok=True)
    doc = _json(result, rows)
    if starts is not None:
        doc["starts"] = [
            {k: (_num(v) if isinstance(v, float) else v) for k, v in r.items()} for r in starts
        ]
    write_text(folder / "identify.json", json.dumps(doc, indent=1) + "\n")
    _write_csv(folder / "heldout.csv", rows)
    write_text(
        folder / "heldout.md",
        _markdown(
            rows, "held-out" if validate is not None else "training (no held-out sessions given)"
        ),
    )
    _figures(result, data, folder)
    return rows


def _figures(result: IdentifyResult, data: FitData, folder: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    preds = {
        k: predict(r, data)[0] for k, r in (("prior", result.prior), ("identified", result.robot))
    }
    n = len(data.names)
    fig, axes = plt.subplots(1, n, figsize=(2.8 * n, 2.6), squeeze=False, sharey=True)
    for s, ax in enumerate(axes[0]):
        m = data.session == s
        for k, color in (("prior", "C3"), ("identified", "C0")):
            d = np.linalg.norm(preds[k][m, :3, 3] - data.T_meas[m, :3, 3], axis=1) * 1e3
            ax.plot(data.time[m], d, ".", ms=2, color=color, label=f"{k} (mean {d.mean():.2f} mm)")
        ax.set_title(data.names[s], fontsize=8)
        ax.set_xlabel("time [s]", fontsize=7)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=6, markerscale=3)
    axes[0][0].set_ylabel("tip position error [mm]", fontsize=7)
    fig.tight_layout()
    try:
        save_figure(fig, folder / "tip-error-before-after.png", dpi=90)
    finally:
        plt.close(fig)
    rows = result.summary()
    fig, ax = plt.subplots(figsize=(max(3.0, 0.5 * len(rows) + 1.5), 2.6))
    for k, r in enumerate(rows):
        rel = r["value"] / r["prior"] if r["prior"] else r["value"]
        err = r["standard_error"] / r["prior"] if r["prior"] else r["standard_error"]
        ax.errorbar(
            [k],
            [rel],
            yerr=[2 * err] if np.isfinite(err) else None,
            fmt="o",
            color="C0" if r["fitted"] else "0.6",
            ms=4,
            capsize=2,
        )
    ax.axhline(1.0, color="k", lw=0.5)
    ax.set_xticks(range(len(rows)), [r["name"] for r in rows], rotation=45, ha="right", fontsize=6)
    ax.set_ylabel("value / prior (+-2 SE); grey: held", fontsize=7)
    ax.tick_params(labelsize=7)
    fig.tight_layout()
    try:
        save_figure(fig, folder / "parameters.png", dpi=90)
    finally:
        plt.close(fig)
