"""The model comparison's figures: one PNG per plane (``compare-plane{A,B,C}.png``).

Shapes of different models overlap within a line width (they differ by 0.2-1 mm on a 20-40 mm
robot), so the figure's main panel is the difference that matters: each model's tip position
against the reference model along the tension sweep, 0 g solid, 25 g dashed. The reference is
``crm_sm`` when it ran (the Cosserat rod with the superelastic law: the highest-fidelity model,
and the simulated bench's truth model), else the first model. A small panel beside it shows the
backbones at the top tension (equal aspect) so the reader sees what bends where.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ccrobot.bench.compare import ModelRun
from ccrobot.files import save_figure
from ccrobot.metrics import tip_errors
from ccrobot.units import mm_from_m

__all__ = ["COLORS", "plot_overlays", "reference_model"]

COLORS = {
    "tbcm": "k",
    "tbcm_ng": "0.5",
    "bcm_sm": "tab:blue",
    "eb_sm": "tab:green",
    "crm": "tab:red",
    "crm_sm": "tab:orange",
}
STYLES = {"0g": "-", "25g": "--"}


def reference_model(runs: list[ModelRun]) -> str:
    """``crm_sm`` if it ran, else the first model of ``runs``."""
    models = list(dict.fromkeys(r.model for r in runs))
    return "crm_sm" if "crm_sm" in models else models[0]


def _lead_tension(run: ModelRun) -> tuple[np.ndarray, str]:
    """(tension of the case's largest cable at each level [N], its name)."""
    top = np.asarray(run.case.tensions, dtype=float)
    k = int(np.argmax(top))
    return run.levels * top[k], f"C{k + 1}"


def plot_overlays(runs: list[ModelRun], out: Path, prefix: str = "compare") -> list[Path]:
    """One PNG per plane (see the module docstring); returns the paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ref_name = reference_model(runs)
    paths = []
    for plane in sorted({r.case.name.split("-")[0] for r in runs}):
        sel = [r for r in runs if r.case.name.startswith(plane + "-") and not r.case.unloading]
        if not sel:
            continue
        fig, (ax_err, ax_shape) = plt.subplots(
            1, 2, figsize=(8.4, 4.6), dpi=110, gridspec_kw={"width_ratios": [2.4, 1]}
        )
        refs = {r.case.name: r for r in sel if r.model == ref_name}
        for r in sel:
            load = r.case.name.split("-")[1]
            style = STYLES.get(load, ":")
            color = COLORS.get(r.model, "0.3")
            ang = math.radians(r.case.plane_deg)
            u = r.shape[:, 0] * math.cos(ang) + r.shape[:, 1] * math.sin(ang)
            ax_shape.plot(u * 1e3, r.shape[:, 2] * 1e3, style, color=color, lw=1.0)
            ref = refs.get(r.case.name)
            if r.model == ref_name or ref is None:
                continue
            dist = mm_from_m(tip_errors(r.tip, ref.tip)[1])
            ok = (r.status == 0) & (ref.status == 0)
            tension, cable = _lead_tension(r)
            order = np.argsort(tension)
            # tbcm wide and pale underneath: bcm_sm lies on it to a few um
            wide = dict(lw=3.0, alpha=0.45, zorder=1) if r.model == "tbcm" else dict(lw=1.2)
            ax_err.plot(
                tension[order][ok[order]],
                dist[order][ok[order]],
                style,
                color=color,
                marker=".",
                ms=3,
                label=f"{r.model}, {load}",
                **wide,
            )
        ax_err.plot([], [], "-", color=COLORS.get(ref_name, "0.3"), label=f"{ref_name} (reference)")
        ax_err.set_xlabel(f"{cable} tension [N] (the other cables in proportion)")
        ax_err.set_ylabel(f"tip distance from {ref_name} [mm]")
        ax_err.set_ylim(bottom=0)
        ax_err.set_xlim(left=0)
        ax_err.grid(alpha=0.3)
        ax_err.set_title(f"plane {plane}, loading: each model against {ref_name}", fontsize=9)
        ax_err.legend(
            fontsize=7, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.2), frameon=False
        )  # below the axes: never on the data
        ax_shape.set_aspect("equal")
        ax_shape.set_xlabel(f"deflection in plane {plane} [mm]")
        ax_shape.set_ylabel("z [mm]")
        ax_shape.set_title("backbones at the top tension", fontsize=9)
        fig.tight_layout()
        p = Path(out) / f"{prefix}-plane{plane}.png"
        try:
            save_figure(fig, p)
        finally:
            plt.close(fig)
        paths.append(p)
    return paths
