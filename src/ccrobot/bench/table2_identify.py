"""The row "This (identified)" of Table 2 (``run_table2(identify=True)``): the robots
identified on sessions of another seed, the targets for them, the error budget, and
their files. Split from :mod:`ccrobot.bench.table2` (which re-exports these names)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ccrobot.files import write_text
from ccrobot.frames import Recording
from ccrobot.robot import load_robot
from ccrobot.twin.protocols import get_protocol, run_protocol
from ccrobot.twin.truth import make_truth

__all__ = ["IDENTIFY_ON", "error_budget", "identify_robots", "identify_targets", "write_identified"]


#: Which truth robot the "This (identified)" row is identified on (``identify_on``):
#: "same-robot": the scored sessions' truth robot (the same unit, its manufacturing spread),
#: recorded again with the sensor noise, drive-unit calibration and tracker of another seed;
#: "other-robot": the sessions of another seed entirely (another unit of the same drawing:
#: its own beam-thickness spread), i.e. what a robot identified on one unit gives on the next.
IDENTIFY_ON = ("same-robot", "other-robot")


def identify_robots(
    cases,
    *,
    seed: int,
    train_seed: int,
    identify_on: str = "same-robot",
    quick: bool = False,
    parameters=None,
    log=None,
) -> dict:
    """Identify each robot of ``cases`` on its cases recorded with ``train_seed`` (see
    :data:`IDENTIFY_ON`); returns robot name -> (IdentifyResult, FitData of the training
    sessions)."""
    from ccrobot.identify import DEFAULT_PARAMETERS, fit_data_from_sessions, identify

    if identify_on not in IDENTIFY_ON:
        raise ValueError(f"identify_on = {identify_on!r}: must be one of {', '.join(IDENTIFY_ON)}")
    if train_seed == seed:
        raise ValueError(f"train_seed = {train_seed}: must differ from the scored seed {seed}")
    by_robot: dict = {}
    for case in cases:
        by_robot.setdefault(get_protocol(case).robot, []).append(case)
    out = {}
    for name, rcases in by_robot.items():
        train = []
        for case in rcases:
            p = get_protocol(case)
            truth = (
                make_truth(p.robot, seed=seed, gravity=p.gravity)
                if identify_on == "same-robot"
                else None
            )
            train.append(run_protocol(case, seed=train_seed, quick=quick, truth=truth))
        prior = load_robot(name)
        data = fit_data_from_sessions(train, prior, [f"{c} (seed {train_seed})" for c in rcases])
        res = identify(prior, data, parameters or DEFAULT_PARAMETERS)
        if log:
            log(
                f"identified {name} on {', '.join(data.names)} ({identify_on}): "
                f"{'converged' if res.converged else 'NOT converged: ' + res.message}, "
                f"{res.seconds:.0f} s, train mean tip error "
                f"{res.residual_stats['before']['pos_mean_mm']:.3f} -> "
                f"{res.residual_stats['after']['pos_mean_mm']:.3f} mm"
            )
        out[name] = (res, data)
    return out


#: The targets for "This (identified)": mean tip position error [mm] at most this on
#: every case, at most this fraction of the preset's ("This"), max error at most [mm].
IDENTIFIED_MEAN_MM, IDENTIFIED_FRACTION, IDENTIFIED_MAX_MM = 0.35, 0.5, 1.2


def identify_targets(rows: list, rows_noise_free: list = ()) -> list[dict]:
    """Per case: This (identified) against the preset's This, with the sensors (scored on the
    tracker) and, where given, noise-free (model error only), and whether each target is met."""
    out = []
    for label, rs in (("sensors", rows), ("noise_free", rows_noise_free)):
        by = {(r["case"], r["model"]): r for r in rs}
        for case in dict.fromkeys(r["case"] for r in rs):
            a, b = by.get((case, "tbcm_identified")), by.get((case, "tbcm"))
            if not (a and b):
                continue
            out.append(
                {
                    "case": case,
                    "scoring": label,
                    "tbcm_pos_mean_mm": b["pos_mean_mm"],
                    "identified_pos_mean_mm": a["pos_mean_mm"],
                    "identified_pos_max_mm": a["pos_max_mm"],
                    "ratio": a["pos_mean_mm"] / b["pos_mean_mm"],
                    "mean_met": a["pos_mean_mm"] <= IDENTIFIED_MEAN_MM,
                    "half_met": a["pos_mean_mm"] <= IDENTIFIED_FRACTION * b["pos_mean_mm"],
                    "max_met": a["pos_max_mm"] <= IDENTIFIED_MAX_MM,
                }
            )
    return out


def error_budget(session: Recording, robot) -> dict:
    """Where a model's mean tip position error [mm] on ``session`` comes from, at the tracker
    frames (friction with memory): ``full`` (measured tensions, scored on the tracker, as
    Table 2), ``measured_tensions`` (scored on the true tip: no tracker noise),
    ``model`` (true tensions, true tip: the model error alone) and ``tracker_floor`` (the
    true tip scored on the tracker: what a perfect model would err)."""
    from dataclasses import replace as _replace

    from ccrobot.identify import fit_data_from_sessions, predict

    d = fit_data_from_sessions([session], robot)
    tr = session["truth"]

    def at_frames(values):
        v = np.asarray(values, dtype=float).reshape(len(tr.time), -1)
        return np.column_stack([np.interp(d.time, tr.time, v[:, j]) for j in range(v.shape[1])])

    p_true = at_frames(tr["T_base_tip"][:, :3, 3])
    tip, _ = predict(robot, d)
    tip_true_t, _ = predict(robot, _replace(d, tensions=at_frames(tr["tension"])))

    def mean_mm(a, b):
        return float(np.linalg.norm(a - b, axis=1).mean() * 1e3)

    return {
        "full_mm": mean_mm(tip[:, :3, 3], d.T_meas[:, :3, 3]),
        "measured_tensions_mm": mean_mm(tip[:, :3, 3], p_true),
        "model_mm": mean_mm(tip_true_t[:, :3, 3], p_true),
        "tracker_floor_mm": mean_mm(p_true, d.T_meas[:, :3, 3]),
    }


def write_identified(run, out: Path, *, force: bool) -> None:
    """The identified robots (TOML with provenance), their reports (scored sessions as the
    held-out set), the target table and the error budget of a :class:`Table2Run`."""
    from ccrobot.bench.table2 import write_csv  # at call time: table2 imports this module
    from ccrobot.identify import fit_data_from_sessions
    from ccrobot.identify.report import robot_file_text, write_report

    for rname, (res, train) in run.identified.items():
        scored = [
            s
            for k, s in run.sessions.items()
            if not k.endswith("-noise-free") and s.meta["robot"] == rname
        ]
        held = fit_data_from_sessions(scored, res.prior, [s.meta["case"] for s in scored])
        write_report(res, out / "identified" / rname, train, held, force=force)
        write_text(out / "identified" / f"{rname}-identified.toml", robot_file_text(res))
    it = identify_targets(run.rows, run.rows_noise_free)
    if it:
        write_csv(out / "identify_targets.csv", it)
    budget = []
    for k, s in run.sessions.items():
        if k.endswith("-noise-free") or s.meta["robot"] not in run.identified:
            continue
        res = run.identified[s.meta["robot"]][0]
        for key, rob in (("tbcm", res.prior), ("tbcm_identified", res.robot)):
            budget.append({"case": k, "model": key, **error_budget(s, rob)})
    if budget:
        write_csv(out / "identify_error_budget.csv", budget)
