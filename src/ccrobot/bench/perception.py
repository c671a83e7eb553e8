"""Perception on the simulated bench: ``ccrobot estimate`` and ``ccrobot experiment
perception`` (docs/perception.md; ``ccrobot bench estimate``: :mod:`ccrobot.bench.estimate_rate`)."""

from __future__ import annotations

import csv
import io
import json
import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ccrobot.estimation import ContactEstimator, NoiseModel
from ccrobot.estimation.scoring import METRIC_KEYS, estimate_arrays, score_estimates
from ccrobot.files import save_figure, write_text
from ccrobot.frames import Recording, Stream, write_recording
from ccrobot.progress import phase
from ccrobot.robot import Robot, load_robot
from ccrobot.twin.sensors import CALIBRATION_KINDS

__all__ = [
    "estimate_session",
    "estimator_for_session",
    "load_direction_for_session",
    "noise_for_session",
    "run_perception_experiment",
    "write_estimates",
]


def load_direction_for_session(rec: Recording, load_direction) -> np.ndarray | None:
    """The known load direction (3,) for ``load_direction``: None (any direction),
    ``"gravity"`` (the session's mounting: its ``gravity`` metadata, base frame) or three
    numbers (base frame). ValueError naming the value when it cannot be used."""
    if load_direction is None:
        return None
    if isinstance(load_direction, str):
        if load_direction != "gravity":
            raise ValueError(
                f"load direction {load_direction!r}: must be 'gravity' or three numbers x,y,z"
            )
        g = rec.meta.get("gravity")
        if g is None or not np.any(np.asarray(g, dtype=float)):
            raise ValueError(
                "load direction 'gravity': the session has no gravity direction in its "
                "metadata (give x,y,z in the base frame)"
            )
        return np.asarray(g, dtype=float)
    return np.asarray(load_direction, dtype=float)


def estimator_for_session(
    rec: Recording,
    method: str = "weighted",
    *,
    robot: Robot | None = None,
    load_direction=None,
    load_site: str | None = None,
) -> ContactEstimator:
    """The estimator for a twin session: ``robot`` (default the session's robot preset:
    its geometry and the rig's drive compliance, ``cables.drive_compliance``), the rest
    state's known load (the calibrated tip weight of the ``contact`` protocol, as in the
    paper), an optional known load direction (:func:`load_direction_for_session`) and an
    optional known load site (``load_site``: None or ``"tip"``, a load hung from the tip;
    :class:`~ccrobot.estimation.ContactEstimator`). Nothing is taken from the session's
    truth."""
    meta = rec.meta
    robot = robot if robot is not None else load_robot(meta.get("robot", "dual"))
    rest = None
    if float(meta.get("load_g", 0.0) or 0.0) > 0:
        rest = meta.get("tip_force_N")
    return ContactEstimator(
        robot,
        method=method,
        noise=noise_for_session(rec),
        rest_force=rest,
        load_direction=load_direction_for_session(rec, load_direction),
        load_site=load_site,
    )


def noise_for_session(rec: Recording) -> NoiseModel | None:
    """The estimator's noise model for a twin session whose gauges were read through a
    named calibration (its ``tension_calibration`` metadata): the tension error model from
    that calibration's held-out errors (:func:`ccrobot.twin.tension_noise_of_calibration`),
    the other sensors' defaults. None (the defaults) for other sessions.

    The tension error is taken as slow (``tension_white`` 0: an averaged input keeps its
    per-sample tension covariance; the F/T's white noise still shrinks): the calibration's
    white part (7.5-8.4 mN per cable, as the sessions' own rest windows show it) is sound,
    but its per-sample fit leaves less slow error beside it than the bench's presses carry
    (drive unit 4: floor 3 mN against 7.5 mN white), so taking the white part off left the
    force's 95 % region too small (docs/perception.md, "The estimate's input")."""
    info = rec.meta.get("tension_calibration")
    if not isinstance(info, dict) or info.get("kind") not in CALIBRATION_KINDS:
        return None
    from ccrobot.twin.tension_noise import tension_noise_of_calibration

    fit = tension_noise_of_calibration(int(info.get("unit_seed", 0)), str(info["kind"]))
    return NoiseModel(**(fit | {"tension_white": 0.0}))


def estimate_session(
    rec: Recording,
    method: str = "weighted",
    *,
    every: int = 1,
    progress: Callable[[int, int], None] | None = None,
    robot: Robot | None = None,
    load_direction=None,
    average: bool | None = None,
    load_site: str | None = None,
) -> tuple[dict, dict]:
    """(estimate arrays, metrics) of one session; ``every``: estimate every n-th F/T frame
    (the tare window is always read in full); ``average`` (default: on when ``every`` > 1):
    each estimate from the mean of the ``every`` frames up to it, False: from its own frame
    (``ContactEstimator.run``); ``robot``, ``load_direction``, ``load_site``: as
    :func:`estimator_for_session`."""
    est = estimator_for_session(
        rec, method, robot=robot, load_direction=load_direction, load_site=load_site
    )
    t0 = time.perf_counter()
    out = list(est.run(rec, every=every, progress=progress, average=average))
    wall = time.perf_counter() - t0
    arrays = estimate_arrays(out)
    rate = len(out) / wall if wall > 0 else math.nan
    try:
        metrics = score_estimates(rec, arrays, rate_hz=rate)
    except ValueError:  # no contact truth (a rig's own recording): nothing to score against
        metrics = {k: math.nan for k in METRIC_KEYS} | {"rate_hz": rate, "n_frames": len(out)}
    return arrays, metrics


def _figure(rec: Recording, arrays: dict, path: Path) -> None:
    """Estimates against the truth: force and location over time, the location error against
    the true force and location. A frame the estimator reports as no contact is drawn as no
    contact (a mark at 0), not as the force below its threshold; a reported contact where
    the truth has none is marked apart. Legends sit below their axes, off the data."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ccrobot.estimation.scoring import truth_at

    t = arrays["time"]
    tr = truth_at(rec, t)
    on = np.asarray(arrays["contact"], bool)
    true_on = np.asarray(tr["in_contact"], bool)
    fig, ax = plt.subplots(2, 2, figsize=(11, 8.2))
    below = dict(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=4, frameon=False,
                 fontsize=8)
    fm = np.linalg.norm(arrays["force"], axis=1) * 1e3
    if "residual_force" in arrays:  # the step-1 force (the tension errors in it), for contrast
        rm = np.linalg.norm(arrays["residual_force"], axis=1) * 1e3
        ax[0, 0].plot(t, rm, ".", color="0.75", ms=1, label="step-1 residual", zorder=0)
    sd = np.linalg.norm(arrays["force_std"], axis=1) * 1e3
    a = ax[0, 0]
    a.plot(t, np.linalg.norm(tr["force"], axis=1) * 1e3, "k-", lw=1, label="truth")
    a.fill_between(t, np.maximum(fm - 1.96 * sd, 0), fm + 1.96 * sd, where=on, color="C0",
                   alpha=0.2, label="95 % interval")
    a.plot(t[on & true_on], fm[on & true_on], "C0.", ms=1.5, label="estimate")
    a.plot(t[on & ~true_on], fm[on & ~true_on], "C3.", ms=2.5, label="contact where none is")
    a.plot(t[~on], np.zeros((~on).sum()), "|", color="0.55", ms=4,
           label="no contact reported (drawn at 0)")
    a.set(xlabel="time [s]", ylabel="|F| [mN]", title="contact force")
    a.legend(**below)
    a = ax[0, 1]
    a.plot(t, tr["s"] * 1e3, "k-", lw=1, label="truth")
    a.fill_between(t, arrays["s_low"] * 1e3, arrays["s_high"] * 1e3, where=on, color="C1",
                   alpha=0.2, label="95 % interval")
    a.plot(t[on], arrays["s"][on] * 1e3, "C1.", ms=1.5, label="estimate")
    a.set(xlabel="time [s]", ylabel="arc length s [mm]", title="contact location")
    a.legend(**below)
    err = np.abs(arrays["s"] - tr["s"]) * 1e3
    obs = np.asarray(arrays["observable"], bool)
    ftrue = np.linalg.norm(tr["force"], axis=1) * 1e3
    for a, x, lab in ((ax[1, 0], ftrue, "true |F| [mN]"), (ax[1, 1], tr["s"] * 1e3,
                                                          "true arc length s [mm]")):
        a.plot(x[~obs], err[~obs], ".", color="0.6", ms=2, label="not observable")
        a.plot(x[obs], err[obs], "C2.", ms=2, label="observable")
        a.set(xlabel=lab, ylabel="location error [mm]")
        a.set_ylim(bottom=0)
        a.legend(**below)
    fig.suptitle(f"{rec.meta.get('protocol', '')}: estimates against the truth")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def write_estimates(
    out: Path, rec: Recording, arrays: dict, metrics: dict, method: str
) -> list[Path]:
    """estimates.h5 (the ``estimate`` stream beside the session's truth), metrics.json and
    the figure perception.png in ``out``."""
    out = Path(out)
    streams = {"estimate": Stream(arrays["time"], {k: v for k, v in arrays.items() if k != "time"})}
    if "truth" in rec.streams:
        streams["truth"] = rec["truth"]
    meta = {
        "method": method,
        "session": rec.meta.get("protocol", ""),
        "seed": rec.meta.get("seed"),
        "metrics": metrics,
    }
    paths = [write_recording(Recording("estimates", streams, meta), out / "estimates.h5")]
    paths.append(write_text(out / "metrics.json", json.dumps(metrics, indent=2) + "\n"))
    try:
        _figure(rec, arrays, out / "perception.png")
    except ValueError:  # a session without the contact truth: the estimates alone
        _figure_estimates(rec, arrays, out / "perception.png")
    paths.append(out / "perception.png")
    return paths


def _figure_estimates(rec: Recording, arrays: dict, path: Path) -> None:
    """The estimates of a recording without a truth (a rig's log): force and location with
    their intervals over time, valid estimates only."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(arrays["time"], dtype=float)
    ok = np.asarray(arrays["valid"], dtype=bool)
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    fm = np.linalg.norm(arrays["force"], axis=1)[ok] * 1e3
    sd = np.linalg.norm(arrays["force_std"], axis=1)[ok] * 1e3
    ax[0].plot(t[ok], fm, "C0.", ms=1, label="estimate")
    ax[0].fill_between(t[ok], fm - 1.96 * sd, fm + 1.96 * sd, color="C0", alpha=0.2)
    ax[0].set(xlabel="time [s]", ylabel="|F| [mN]", title="contact force (valid estimates)")
    ax[1].plot(t[ok], arrays["s"][ok] * 1e3, "C1.", ms=1, label="estimate")
    ax[1].fill_between(t[ok], arrays["s_low"][ok] * 1e3, arrays["s_high"][ok] * 1e3,
                       color="C1", alpha=0.2, label="95 % interval")  # fmt: skip
    ax[1].set(xlabel="time [s]", ylabel="s [mm]", title="contact location")
    for a in ax:
        a.legend()
    fig.suptitle(f"{rec.meta.get('rig') or rec.meta.get('protocol') or ''}: estimates (no truth)")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def run_perception_experiment(
    out: Path, *, seed: int = 1, quick: bool = False, every: int = 1, progress=None,
    average: bool | None = None,
) -> list[dict]:
    """``contact`` and ``probe`` with both methods on the same sessions (the tip weight also
    with its direction known: method ``weighted-gravity``), every ``every``-th frame
    (``average``: as :func:`estimate_session`); writes perception.csv (one row per protocol
    and method) in ``out``; returns the rows."""
    from ccrobot.twin import run_probe, run_protocol

    phase(progress, "contact session", unit="truth knots")
    sessions = {"contact": run_protocol("contact", seed=seed, quick=quick, progress=progress)}
    phase(progress, "probe session", unit="truth knots")
    sessions["probe"] = run_probe(
        seed=seed, quick=quick, n_presses=4 if quick else 12, progress=progress
    )
    rows = []
    for name, rec in sessions.items():
        # the tip weight also with its direction known (gravity: the paper's weight)
        runs = [("weighted", None), ("paper", None)]
        if name == "contact":
            runs.insert(1, ("weighted", "gravity"))
        for method, direction in runs:
            label = method if direction is None else f"{method}-{direction}"
            phase(progress, f"{name}, {label}", unit="frames")
            _, m = estimate_session(
                rec, method, every=every, progress=progress, load_direction=direction,
                average=average,
            )
            rows.append({"protocol": name, "method": label, "seed": seed, **m})
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=["protocol", "method", "seed", *METRIC_KEYS])
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    write_text(Path(out) / "perception.csv", buf.getvalue())
    return rows
