"""``ccrobot calibrate simulate | fit | apply``: thin wrappers around ccrobot.sensing (fit,
apply), ccrobot.twin.calibration_rig (simulate) and ccrobot.bench.calibration_report."""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from ccrobot.cli._parse import add_force
from ccrobot.extras import require
from ccrobot.files import atomic_write, check_output_folder, check_outputs
from ccrobot.progress import Progress
from ccrobot.sensing.calibration import MODEL_KINDS
from ccrobot.sensing.drift import DRIFT_MODES, apply_calibration
from ccrobot.sensing.metrics import error_metrics


def add_calibrate_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``calibrate`` and its sub-subcommands on the top-level subparsers."""
    cal = subparsers.add_parser(
        "calibrate",
        help="strain-gauge tension calibration: simulate sessions, fit, apply",
        description="Cable-tension calibration of the motor-bracket strain gauges.",
    )
    sub = cal.add_subparsers(dest="calibrate_command", metavar="STEP")
    sub.required = True

    sim = sub.add_parser("simulate", help="write simulated calibration sessions")
    sim.add_argument("-o", "--out", required=True, type=Path, help="output folder")
    sim.add_argument("--sessions", type=int, default=9, help="number of sessions (default 9)")
    sim.add_argument("--duration-s", type=float, default=60.0, help="session length, s")
    sim.add_argument("--rate-Hz", type=float, default=1000.0, help="sample rate, Hz")
    sim.add_argument("--seed", type=int, default=0, help="seed of the session draws")
    sim.add_argument(
        "--unit-seed", type=int, default=0, help="seed of the drive unit's bracket scatter"
    )
    sim.add_argument("--first-session", type=int, default=1, help="number of the first session")
    sim.add_argument(
        "--drift-scale",
        type=float,
        default=1.0,
        help="multiply the zero offset, zero drift and motor heating (stress test)",
    )
    sim.add_argument("--format", choices=("csv", "hdf5"), default="csv", help="file format")
    add_force(sim)
    sim.set_defaults(func=run_simulate)

    fit = sub.add_parser("fit", help="fit a calibration to sessions with reference tensions")
    fit.add_argument("sessions", nargs="+", type=Path, help="session files or folders")
    fit.add_argument("-o", "--out", required=True, type=Path, help="calibration JSON to write")
    fit.add_argument("--report", type=Path, help="folder for metrics.json and figures")
    fit.add_argument(
        "--test-sessions",
        nargs="+",
        help="session ids to hold out, as listed (session07) or by number (7); default: the "
        "last third",
    )
    fit.add_argument(
        "--validation-sessions",
        nargs="+",
        help="session ids for model selection, as listed or by number; default: the last "
        "session before the test sessions",
    )
    fit.add_argument(
        "--candidates",
        nargs="+",
        choices=MODEL_KINDS,
        help="model kinds to compare (default: linear poly3 linear_hyst mlp)",
    )
    fit.add_argument(
        "--drift", choices=DRIFT_MODES, default="track", help="drift mode of the report"
    )
    fit.add_argument("--seed", type=int, default=0, help="seed of the MLP initialisation")
    add_force(fit)
    fit.set_defaults(func=run_fit)

    app = sub.add_parser("apply", help="tensions of a session from a calibration")
    app.add_argument("calibration", type=Path, help="calibration JSON")
    app.add_argument("session", type=Path, help="session file (CSV or HDF5)")
    app.add_argument("-o", "--out", type=Path, help="CSV of tensions to write")
    app.add_argument("--drift", choices=DRIFT_MODES, default="track", help="drift handling")
    app.add_argument(
        "--known-tension-N",
        type=float,
        nargs="+",
        help="cable tensions at the known rest state, N, C1..C8 (default: from calibration)",
    )
    add_force(app)
    app.set_defaults(func=run_apply)
    return cal


def _print_table(title: str, metrics: dict) -> None:
    print(title)
    print(f"  {'':8s} {'mean_N':>8s} {'max_N':>8s} {'rms_N':>8s}")
    rows = [("overall", metrics["overall"]), *metrics["per_channel"].items()]
    for name, m in rows:
        if m["n_samples"]:
            print(
                f"  {name:8s} {m['mean_abs_error_N']:8.3f} {m['max_abs_error_N']:8.3f} "
                f"{m['rmse_N']:8.3f}"
            )


def run_simulate(args: argparse.Namespace) -> int:
    """Write ``--sessions`` simulated sessions into ``--out``."""
    from ccrobot.sensing.sessions import write_session
    from ccrobot.twin.bracket import make_drive_unit
    from ccrobot.twin.calibration_rig import ProtocolParams, simulate_protocol

    protocol = ProtocolParams(
        n_sessions=args.sessions, sample_rate=args.rate_Hz, duration=args.duration_s
    )
    unit = make_drive_unit(seed=args.unit_seed)
    unit = replace(unit, drift=unit.drift.scaled(args.drift_scale))
    out: Path = args.out
    check_output_folder(out)
    suffix = ".csv" if args.format == "csv" else ".h5"
    with Progress("calibrate simulate", unit="sessions") as bar:
        sessions = simulate_protocol(
            unit, protocol, seed=args.seed, first_session=args.first_session, progress=bar
        )
    check_outputs([out / f"{s.session_id}{suffix}" for s in sessions], force=args.force)
    out.mkdir(parents=True, exist_ok=True)
    for s in sessions:
        path = write_session(s, out / f"{s.session_id}{suffix}")
        print(f"wrote {path} ({s.n_samples} samples, {s.counts.shape[1]} gauges)")
    return 0


def run_fit(args: argparse.Namespace) -> int:
    """Fit, save the calibration, optionally write the report; print the held-out table."""
    from ccrobot.bench.calibration_report import REPORT_FILES, write_report
    from ccrobot.sensing.calibration import save_calibration
    from ccrobot.sensing.fitting import FitOptions, fit_calibration
    from ccrobot.sensing.sessions import find_session_files, load_sessions

    candidates = tuple(args.candidates) if args.candidates else FitOptions().candidates
    needs_fit = [c for c in candidates if c in ("poly3", "mlp")]
    if needs_fit:
        require(
            "sklearn",
            "fit",
            f"the {' and '.join(needs_fit)} calibration candidates (without the extra: "
            "--candidates linear linear_hyst)",
        )
    outputs = [args.out]
    if args.report is not None:
        outputs += [args.report / name for name in REPORT_FILES]
    check_outputs(outputs, force=args.force, inputs=find_session_files(args.sessions))
    sessions = load_sessions(args.sessions, require_reference=True)
    for s in sessions:
        summary = s.summary()
        if summary["flagged_samples"]:
            print(f"note: {s.session_id}: {summary['flagged_samples']} flagged samples excluded")
    opts = FitOptions(
        test_sessions=tuple(args.test_sessions) if args.test_sessions else None,
        validation_sessions=tuple(args.validation_sessions) if args.validation_sessions else None,
        candidates=candidates,
        seed=args.seed,
    )
    with Progress("calibrate fit", len(candidates) + 1, "fitting stages") as bar:
        stage = iter(range(len(candidates) + 1))
        result = fit_calibration(sessions, opts, progress=lambda msg: bar(next(stage)))
    cal = result.calibration
    save_calibration(cal, args.out)
    print(f"wrote {args.out} (model {cal.model_kind}; test sessions {list(cal.sessions['test'])})")
    for kind, m in cal.selection["candidates"].items():
        print(
            f"  validation {kind:12s} mean {m['mean_abs_error_N']:.3f} N  max {m['max_abs_error_N']:.3f} N"
        )
    for mode in DRIFT_MODES:
        _print_table(f"held-out sessions, drift mode {mode}:", cal.metrics[mode])
    if args.report is not None:
        by_id = {s.session_id: s for s in sessions}
        paths = write_report(
            cal, result.test_predictions[args.drift], by_id, args.report, mode=args.drift,
            force=True,  # checked above, before the fit
        )
        print(f"wrote report to {args.report} ({', '.join(p.name for p in paths.values())})")
    return 0


def run_apply(args: argparse.Namespace) -> int:
    """Estimate the tensions of one session; write them as CSV; score if a reference exists."""
    from ccrobot.sensing.calibration import load_calibration
    from ccrobot.sensing.sessions import load_session

    if args.out is not None:
        check_outputs([args.out], force=args.force, inputs=[args.calibration, args.session])
    cal = load_calibration(args.calibration)
    session = load_session(args.session)
    if session.counts.shape[1] != cal.n_channels:
        raise ValueError(
            f"{args.session} has {session.counts.shape[1]} gauge channels but calibration "
            f"{args.calibration} is for {cal.n_channels}"
        )
    known = None
    if args.known_tension_N is not None:
        if len(args.known_tension_N) != cal.n_channels:
            raise ValueError(
                f"--known-tension-N needs {cal.n_channels} values (one per cable), got "
                f"{len(args.known_tension_N)}"
            )
        known = np.asarray(args.known_tension_N)
        bad = np.flatnonzero(~np.isfinite(known) | (known < 0))
        if bad.size:
            raise ValueError(
                f"--known-tension-N: value {bad[0] + 1} is {known[bad[0]]!r}: tensions must be "
                "finite and >= 0 N (a cable cannot push)"
            )
    result = apply_calibration(cal, session, args.drift, tension_known=known)
    est = result.estimate
    flagged = int(np.any(est.flags != 0, axis=1).sum())
    print(
        f"{session.session_id}: {session.n_samples} samples, drift mode {args.drift}, "
        f"{len(result.measurements)} zero measurement(s), {flagged} flagged samples (NaN)"
    )
    if args.out is not None:
        cols = ["time_s"] + [f"tension_C{c}_N" for c in cal.layout.cables]
        cols += [f"flags_C{c}" for c in cal.layout.cables]
        data = np.column_stack([session.time, est.tension, est.flags])
        fmt = ["%.6f"] + ["%.5f"] * cal.n_channels + ["%d"] * cal.n_channels
        with atomic_write(args.out) as f:
            np.savetxt(f, data, delimiter=",", header=",".join(cols), comments="", fmt=fmt,
                       footer=f"# end: {data.shape[0]} rows")  # the completion mark
        print(f"wrote {args.out}")
    if session.tension_ref is not None:
        metrics = error_metrics(est.tension, session.tension_ref, cal.layout.cables)
        _print_table("against the session's reference tensions:", metrics)
        print(json.dumps({"overall": metrics["overall"]}))
    return 0
