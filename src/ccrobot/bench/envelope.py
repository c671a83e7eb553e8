"""The strain-safe envelope of two-cable tension sets (docs/model.md section 5).

One segment-A cable (0 to the top of A's range) with one segment-B cable (0 to the top of B's
range), every pairing, on a grid: the peak beam strain of each combination, the fraction past
the robot's ``strain_limit`` and a figure. ``ccrobot bench envelope`` prints the figures and
writes ``strain-envelope.png``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ccrobot.robot.description import N_CABLES, Robot
from ccrobot.statics import Solver

__all__ = ["StrainEnvelope", "plot_strain_envelope", "strain_envelope"]

#: Segment-A cables of the presets (C1, C3, C5, C7) and segment-B cables (C2, C4, C6, C8).
A_CABLES = (0, 2, 4, 6)
B_CABLES = (1, 3, 5, 7)


@dataclasses.dataclass(frozen=True)
class StrainEnvelope:
    """Peak strain over two-cable combinations (:func:`strain_envelope`).

    Attributes
    ----------
    a_cables, b_cables : tuple of int
        Cable indices (0 = C1) of the two families.
    a_tensions : (na,) [N]; b_tensions : (nb,) [N]
        The grid of each family.
    peak_strain : (len(a_cables), len(b_cables), na, nb) [-]
        The largest beam peak strain of each combination (loading law, no other load).
    converged : same shape, bool
    strain_limit : float [-]
    """

    a_cables: tuple
    b_cables: tuple
    a_tensions: np.ndarray
    b_tensions: np.ndarray
    peak_strain: np.ndarray
    converged: np.ndarray
    strain_limit: float

    @property
    def fraction_exceeding(self) -> float:
        """Fraction of the combinations whose peak strain exceeds the limit [-]."""
        return float(np.mean(self.peak_strain > self.strain_limit))

    @property
    def worst(self) -> float:
        """The largest peak strain of the grid [-]."""
        return float(self.peak_strain.max())


def strain_envelope(
    robot: Robot,
    *,
    a_max: float = 9.5,
    b_max: float = 4.3,
    a_step: float = 0.25,
    b_step: float = 0.1,
    a_cables: tuple = A_CABLES,
    b_cables: tuple = B_CABLES,
) -> StrainEnvelope:
    """Peak strain of every (A cable at T_a, B cable at T_b) pair on the grid 0..a_max by
    a_step, 0..b_max by b_step [N], the other cables slack, loading (one batched solve).

    Examples
    --------
    >>> import ccrobot
    >>> env = strain_envelope(ccrobot.load_robot("dual"), a_step=4.75, b_step=2.15)
    >>> env.peak_strain.shape, bool(env.converged.all())
    ((4, 4, 3, 3), True)
    """
    for name, v in (("a_max", a_max), ("b_max", b_max), ("a_step", a_step), ("b_step", b_step)):
        if not (isinstance(v, int | float) and 0 < v < 1e3):
            raise ValueError(f"{name} = {v!r}: must be a number in (0, 1000) [N]")
    ta = np.linspace(0.0, a_max, int(round(a_max / a_step)) + 1)
    tb = np.linspace(0.0, b_max, int(round(b_max / b_step)) + 1)
    t = np.zeros((len(a_cables), len(b_cables), ta.size, tb.size, N_CABLES))
    for i, a in enumerate(a_cables):
        for j, b in enumerate(b_cables):
            t[i, j, :, :, a] = ta[:, None]
            t[i, j, :, :, b] = tb[None, :]
    res = Solver(robot).solve(t)
    return StrainEnvelope(
        tuple(a_cables),
        tuple(b_cables),
        ta,
        tb,
        res.peak_strain.max(axis=-1),
        res.converged,
        float(robot.material.strain_limit),
    )


def plot_strain_envelope(env: StrainEnvelope, path: str | Path) -> Path:
    """One panel per cable pair: peak strain [%] over (T_a, T_b), the limit as a black line;
    written atomically to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ccrobot.files import save_figure

    na, nb = len(env.a_cables), len(env.b_cables)
    fig, axes = plt.subplots(
        na, nb, figsize=(2.3 * nb + 1.2, 2.0 * na + 0.8), sharex=True, sharey=True, squeeze=False
    )
    levels = np.linspace(0.0, max(env.worst, env.strain_limit) * 100, 17)
    for i in range(na):
        for j in range(nb):
            ax = axes[i, j]
            pct = env.peak_strain[i, j] * 100
            cs = ax.contourf(env.b_tensions, env.a_tensions, pct, levels=levels, cmap="viridis")
            if pct.max() > env.strain_limit * 100:
                ax.contour(
                    env.b_tensions,
                    env.a_tensions,
                    pct,
                    levels=[env.strain_limit * 100],
                    colors="k",
                    linewidths=1.2,
                )
            ax.set_title(f"C{env.a_cables[i] + 1} x C{env.b_cables[j] + 1}", fontsize=8)
            ax.tick_params(labelsize=7)
            if i == na - 1:
                ax.set_xlabel("segment-B tension [N]", fontsize=7)
            if j == 0:
                ax.set_ylabel("segment-A tension [N]", fontsize=7)
    fig.colorbar(cs, ax=axes, shrink=0.8, label="peak strain [%]")
    fig.suptitle(
        f"peak beam strain, two cables (black: {env.strain_limit * 100:g} %; "
        f"{env.fraction_exceeding * 100:.1f} % of the grid past it, worst "
        f"{env.worst * 100:.1f} %)",
        fontsize=9,
    )
    path = Path(path)
    save_figure(fig, path, dpi=80)
    plt.close(fig)
    return path
