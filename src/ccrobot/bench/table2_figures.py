"""The figures of the simulated Table 2 (``ccrobot experiment table2``): errors against the
truth, where shape overlays would hide them (the models differ from the truth by 0.2-1 mm on
a 20-40 mm robot, less than a line width at full scale).

- ``twin-shapes.png``: per case, each model's distance from the truth along the backbone
  (base, every beam tip, the tip), at half (dashed) and full (solid) travel of the first
  loading stroke: where along the robot a model goes wrong.
- ``twin-error-vs-travel.png``: per case, each model's tip position error against the
  tracker at every scored frame, over the cable travel.

The linear rod (CRM) errs up to several millimetres on planes A and B; it is drawn in both
figures, on the same axes as the others, with its larger errors off the top where they pass
the common scale (the panel's title says by how much).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ccrobot.bench.table2 import PAPER_NAMES, Table2Run, _shape_knots
from ccrobot.files import save_figure
from ccrobot.units import mm_from_m

__all__ = ["COLORS", "plot_figures"]

COLORS = {
    "tbcm": "C0",
    "tbcm_identified": "C6",
    "tbcm_ng": "C5",
    "bcm_sm": "C1",
    "crm_sm": "C2",
    "crm": "C3",
    "eb_sm": "C4",
}
#: The y scale is the largest error of the models other than CRM, times this.
HEADROOM = 1.15


def _arc_mm(points: np.ndarray) -> np.ndarray:
    """Cumulative length along a polyline (n, 3) [mm]."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def _panels(run: Table2Run, plt, row_height: float):
    """(the cases in order, figure, axes): one panel per case, three to a row, shared y."""
    cases = list(dict.fromkeys(s.case for s in run.scores))
    ncol = min(3, len(cases))
    nrow = -(-len(cases) // ncol)
    fig, axes = plt.subplots(
        nrow, ncol, figsize=(3.0 * ncol, row_height * nrow + 0.6), squeeze=False, sharey=True
    )
    return cases, fig, axes


def _legend(fig, axes) -> None:
    """One legend for the figure, below the panels (never on the data)."""
    handles, labels = {}, {}
    for ax in axes.flat:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(lab, h)
            labels.setdefault(lab, lab)
    fig.legend(
        list(handles.values()),
        list(labels.values()),
        loc="lower center",
        ncol=min(7, len(handles)),
        fontsize=7,
        frameon=False,
        markerscale=4,
    )


def _clip_note(ax, top: float, worst: float, model: str) -> None:
    """Say in the panel's title (off the data) how far ``model`` passes the scale."""
    if worst > top:
        ax.set_title(
            f"{ax.get_title()}\n{PAPER_NAMES[model]} up to {worst:.1f} mm, off the scale",
            fontsize=7,
        )


def _backbone_errors(run: Table2Run, out: Path, plt) -> None:
    cases, fig, axes = _panels(run, plt, 2.5)
    curves = []
    for ax, case in zip(axes.flat, cases, strict=False):
        s = run.sessions[case]
        knots = _shape_knots(s)
        truth = [mm_from_m(s["truth"]["ring_position"][k]) for k in knots]
        for sc in run.scores:
            if sc.case != case:
                continue
            for (_, p), t, style, when in zip(
                sorted(sc.shapes.items()), truth, ("--", "-"), ("half", "full"), strict=False
            ):
                d = np.linalg.norm(mm_from_m(p) - t, axis=1)
                ax.plot(
                    _arc_mm(t),
                    d,
                    style,
                    color=COLORS.get(sc.model),
                    lw=1,
                    label=PAPER_NAMES[sc.model] if when == "full" else None,
                )
                curves.append((ax, sc.model, float(d.max())))
        ax.set_title(f"{case} (solid: full travel, dashed: half)", fontsize=7)
        ax.tick_params(labelsize=7)
        ax.set_xlabel("arc length along the truth backbone [mm]", fontsize=7)
        ax.grid(alpha=0.3)
    _finish(fig, axes, len(cases), curves, "distance from the truth [mm]", out / "twin-shapes.png", plt)


def _tip_errors_over_travel(run: Table2Run, out: Path, plt) -> None:
    cases, fig, axes = _panels(run, plt, 2.3)
    curves = []
    for ax, case in zip(axes.flat, cases, strict=False):
        for sc in run.scores:
            if sc.case != case:
                continue
            err = sc.errors[1]
            ax.plot(
                mm_from_m(sc.travel),
                err,
                ".",
                ms=1.5,
                color=COLORS.get(sc.model),
                label=PAPER_NAMES[sc.model],
            )
            curves.append((ax, sc.model, float(np.nanmax(err)) if err.size else 0.0))
        ax.set_title(case, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.set_xlabel("cable travel [mm]", fontsize=7)
        ax.grid(alpha=0.3)
    _finish(fig, axes, len(cases), curves, "tip position error vs tracker [mm]", out / "twin-error-vs-travel.png", plt)


def _finish(fig, axes, n_cases: int, curves: list, ylabel: str, path: Path, plt) -> None:
    """Common y scale from every model but CRM, a note where CRM passes it, one legend; the
    figure written to ``path`` and closed."""
    others = [w for _, m, w in curves if m != "crm"] or [w for _, _, w in curves] or [1.0]
    top = HEADROOM * max(others)
    for ax in axes.flat[:n_cases]:
        ax.set_ylim(0, top)
        worst = max((w for a, m, w in curves if a is ax and m == "crm"), default=0.0)
        _clip_note(ax, top, worst, "crm")
    for ax in axes.flat[n_cases:]:
        ax.axis("off")
    for row in axes:
        row[0].set_ylabel(ylabel, fontsize=7)
    _legend(fig, axes)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    try:
        save_figure(fig, path, dpi=90)
    finally:
        plt.close(fig)


def plot_figures(run: Table2Run, out: Path) -> None:
    """Write ``twin-shapes.png`` and ``twin-error-vs-travel.png`` into ``out`` (see the module
    docstring)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    _backbone_errors(run, out, plt)
    _tip_errors_over_travel(run, out, plt)
