"""Calibration report: ``metrics.json`` and figures of the held-out sessions."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ccrobot.files import check_outputs, save_figure, write_text
from ccrobot.sensing.calibration import Calibration, to_jsonable
from ccrobot.sensing.metrics import PAPER_RANGE_MAX
from ccrobot.sensing.sessions import Session

__all__ = ["metrics_document", "write_report"]

def metrics_document(cal: Calibration, mode: str = "track") -> dict[str, Any]:
    """The ``metrics.json`` content: held-out errors for ``mode`` at the top level, all modes
    under ``by_drift_mode``, and the model comparison."""
    if mode not in cal.metrics:
        raise ValueError(f"calibration has no held-out metrics for drift mode {mode!r}")
    m = cal.metrics[mode]
    return to_jsonable(
        {
            "model_kind": cal.model_kind,
            "drift_mode": mode,
            "test_sessions": list(cal.sessions.get("test", ())),
            "train_sessions": list(cal.sessions.get("train", ())),
            "validation_sessions": list(cal.sessions.get("validation", ())),
            "range_N": [0.0, PAPER_RANGE_MAX],
            **m["overall"],
            "per_channel": m["per_channel"],
            "n_flagged": m["n_flagged"],
            "by_drift_mode": {k: v for k, v in cal.metrics.items() if isinstance(v, dict)},
            "selection": cal.selection,
        }
    )


def _pooled(
    cal: Calibration, predictions: dict[str, NDArray], sessions: dict[str, Session]
) -> tuple[NDArray, NDArray]:
    pred = np.concatenate([predictions[k] for k in predictions])
    ref = np.concatenate([sessions[k].tension_ref for k in predictions])
    ok = np.isfinite(pred) & np.isfinite(ref) & (ref <= PAPER_RANGE_MAX)
    return pred[ok] - ref[ok], ref[ok]


def _plot_time(ax, cal, predictions, sessions, window_s: float = 20.0) -> None:
    sid = sorted(predictions)[0]
    s = sessions[sid]
    keep = s.time - s.time[0] <= window_s
    ia, ib = cal.layout.bracket_tension_index[0]
    ca, cb = cal.layout.bracket_cables[0]
    for j, c, color in ((ia, ca, "C0"), (ib, cb, "C1")):
        ax.plot(s.time[keep], s.tension_ref[keep, j], color="0.6", lw=2.0)
        ax.plot(s.time[keep], predictions[sid][keep, j], color=color, lw=0.8, label=f"C{c}")
    ax.plot([], [], color="0.6", lw=2.0, label="reference")
    ax.set_xlabel("time_s")
    ax.set_ylabel("tension_N")
    ax.set_title(f"{sid} (held out), bracket 1", fontsize=9)
    ax.legend(fontsize=7, loc="upper right")


def _plot_hist(ax, err: NDArray) -> None:
    ax.hist(err, bins=120, color="C0")
    ax.set_xlabel("error_N (predicted - reference)")
    ax.set_ylabel("samples")
    ax.set_yscale("log")
    ax.set_title(f"mean |e| {np.abs(err).mean():.3f} N, max {np.abs(err).max():.3f} N", fontsize=9)


def _plot_vs_tension(ax, err: NDArray, ref: NDArray) -> None:
    from matplotlib.colors import LogNorm

    ax.hist2d(ref, err, bins=(60, 60), cmap="Blues", norm=LogNorm())
    edges = np.linspace(0.0, PAPER_RANGE_MAX, 20)
    k = np.digitize(ref, edges)
    centers, mae = [], []
    for i in range(1, edges.size):
        sel = k == i
        if sel.any():
            centers.append(0.5 * (edges[i - 1] + edges[i]))
            mae.append(np.abs(err[sel]).mean())
    ax.plot(centers, mae, color="C3", label="mean |error|")
    ax.set_xlabel("reference tension_N")
    ax.set_ylabel("error_N")
    ax.legend(fontsize=7)


#: The files :func:`write_report` writes into its folder.
REPORT_FILES = (
    "metrics.json", "predicted_vs_reference.png", "error_histogram.png", "error_vs_tension.png",
    "summary.png",
)  # fmt: skip


def write_report(
    cal: Calibration,
    predictions: dict[str, NDArray],
    sessions: dict[str, Session],
    out_dir: str | Path,
    *,
    mode: str = "track",
    force: bool = True,
) -> dict[str, Path]:
    """Write ``metrics.json`` and the figures of the held-out sessions.

    Parameters
    ----------
    cal : Calibration
        With held-out ``metrics`` (from :func:`ccrobot.sensing.fitting.fit_calibration`).
    predictions : dict of str to ndarray, shape (n_samples, n_channels)
        Held-out predictions for ``mode``, N, per session id.
    sessions : dict of str to Session
        The sessions, by id (with reference tensions).
    out_dir : str or Path
        Created if missing.
    mode : str
        Drift mode the figures and top-level metrics refer to.
    force : bool
        Replace existing files; False: an existing output is an error
        (:class:`ccrobot.files.OutputExistsError`) before anything is written.

    Returns
    -------
    dict of str to Path
        ``metrics``, ``time``, ``histogram``, ``error_vs_tension``, ``summary``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    check_outputs([out / n for n in REPORT_FILES], force=force)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"metrics": out / "metrics.json"}
    write_text(paths["metrics"], json.dumps(metrics_document(cal, mode), indent=1) + "\n")
    err, ref = _pooled(cal, predictions, sessions)
    figs = {
        "time": (
            "predicted_vs_reference.png",
            lambda ax: _plot_time(ax, cal, predictions, sessions),
        ),
        "histogram": ("error_histogram.png", lambda ax: _plot_hist(ax, err)),
        "error_vs_tension": ("error_vs_tension.png", lambda ax: _plot_vs_tension(ax, err, ref)),
    }
    for key, (name, draw) in figs.items():
        fig, ax = plt.subplots(figsize=(6.0, 3.6), dpi=100)
        draw(ax)
        fig.tight_layout()
        try:
            save_figure(fig, out / name)
        finally:
            plt.close(fig)
        paths[key] = out / name
    fig, axes = plt.subplots(1, 3, figsize=(11.0, 3.2), dpi=80)
    _plot_time(axes[0], cal, predictions, sessions)
    _plot_hist(axes[1], err)
    _plot_vs_tension(axes[2], err, ref)
    fig.suptitle(
        f"Held-out calibration sessions ({cal.model_kind}, drift mode {mode})", fontsize=10
    )
    fig.tight_layout()
    paths["summary"] = out / "summary.png"
    try:
        save_figure(fig, paths["summary"])
    finally:
        plt.close(fig)
    return paths
