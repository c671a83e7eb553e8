"""Figures of static results (matplotlib, headless-safe)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ccrobot.files import save_figure
from ccrobot.statics import StaticsResult


def backbone_points(result: StaticsResult) -> np.ndarray:
    """(..., 2 N + 2, 3) backbone polyline [m]: base, then each beam's base and tip face
    centres, then the tip frame origin."""
    base = np.zeros((*result.tip_pose.shape[:-2], 1, 3))
    b = result.T_base_beam_base[..., :3, 3]
    t = result.T_base_beam_tip[..., :3, 3]
    faces = np.stack([b, t], axis=-2).reshape(*b.shape[:-2], -1, 3)
    tip = result.tip_position[..., None, :]
    return np.concatenate([base, faces, tip], axis=-2)


def plot_shape(results: StaticsResult | list[StaticsResult], path: str | Path | None = None,
               labels: list[str] | None = None, title: str = "", show_cables: bool = True):
    """3D figure of one or more single-case results (backbone, cables, tip frame), in mm.

    Parameters
    ----------
    results : StaticsResult or list of StaticsResult
        Each with batch shape ``()``.
    path : str or Path, optional
        Write the figure there (PNG/PDF/SVG by suffix) and close it.
    labels : list of str, optional
        Legend entry per result.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    if isinstance(results, StaticsResult):
        results = [results]
    fig = plt.figure(figsize=(7, 7))
    ax = fig.add_subplot(projection="3d")
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    all_pts = [np.zeros((1, 3))]
    for n, res in enumerate(results):
        if res.tip_pose.shape != (4, 4):
            raise ValueError("plot_shape takes results of batch shape (); index a batch first")
        pts = backbone_points(res) * 1e3
        all_pts.append(pts)
        label = labels[n] if labels else None
        ax.plot(*pts.T, "-", color=colors[n % len(colors)], lw=3, label=label)
        ax.plot(*res.T_base_beam_tip[:, :3, 3].T * 1e3, "o", ms=2.5, color=colors[n % len(colors)])
        if show_cables:
            for a in range(res.cable_points.shape[0]):
                cp = res.cable_points[a]
                cp = cp[np.isfinite(cp[:, 0])] * 1e3
                loaded = np.nanmax(res.span_tensions[a]) > 1e-9
                ax.plot(*cp.T, "-", lw=0.8 if loaded else 0.4, alpha=0.9 if loaded else 0.35,
                        color="k" if loaded else "0.5")
        T = res.tip_pose
        scale = 3.0
        for k, c in enumerate("rgb"):
            ax.quiver(*(T[:3, 3] * 1e3), *(T[:3, k] * scale), color=c, lw=1.5)
    pts = np.concatenate(all_pts)
    center = (pts.max(0) + pts.min(0)) / 2
    half = max(np.ptp(pts, axis=0).max() / 2, 5.0)
    ax.set_xlim(center[0] - half, center[0] + half)
    ax.set_ylim(center[1] - half, center[1] + half)
    ax.set_zlim(max(center[2] - half, -1.0), max(center[2] - half, -1.0) + 2 * half)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_zlabel("z [mm]")
    ax.set_box_aspect((1, 1, 1))
    if title:
        ax.set_title(title)
    if labels:
        ax.legend(loc="upper left", fontsize=8)
    if path is not None:
        try:
            save_figure(fig, path, dpi=120, bbox_inches="tight")
        finally:
            plt.close(fig)
    return fig
