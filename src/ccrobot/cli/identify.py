"""``ccrobot identify SESSIONS... -o ROBOT.toml --report DIR``: a robot's parameters from its
own recordings (thin: parse, check, call :mod:`ccrobot.identify`, write)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from ccrobot.cli._parse import add_force, comma_list
from ccrobot.extras import require
from ccrobot.files import check_output_folder, check_outputs, write_text
from ccrobot.progress import Progress

#: Largest session file read [bytes].
MAX_SESSION_BYTES = 2**31


def add_identify_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "identify",
        help="identify a robot's parameters from its recorded sessions",
        description="Fit robot-file parameters (web depth, root length, superelastic law, "
        "friction, per-beam thickness) to tracked tip poses under measured tensions; writes "
        "the robot file (with provenance comments) and a report folder.",
    )
    p.add_argument("sessions", nargs="+", type=Path, help="session files (.h5) of one robot")
    p.add_argument("-o", "--output", type=Path, required=True, help="robot file to write (.toml)")
    p.add_argument(
        "--report",
        type=Path,
        required=True,
        help="folder for identify.json, heldout.csv/.md and figures",
    )
    p.add_argument(
        "--params",
        default=None,
        help="comma list of parameters, e.g. beam_depth,root_length:A,E_m "
        "(kinds: beam_depth, root_length, thickness, thickness_odd, thickness_even, E, E_m, "
        "eps_onset, mu; "
        "default root_length,thickness_odd,thickness_even,E_m,eps_onset)",
    )
    p.add_argument(
        "--validate",
        nargs="+",
        type=Path,
        default=None,
        help="held-out session files scored before/after (not fitted)",
    )
    p.add_argument(
        "--robot",
        default=None,
        help="starting robot (preset or file); default: the sessions' robot",
    )
    p.add_argument("--name", default=None, help="name of the identified robot")
    p.add_argument(
        "--angle-sigma-deg",
        type=float,
        default=1.0,
        help="weight of the tip-axis residual: its assumed RMS [deg] (default 1; "
        "the tip position's is the tracker's 0.1 mm)",
    )
    p.add_argument(
        "--max-evaluations",
        type=int,
        default=40,
        help="budget of the optimiser's residual evaluations, each one batch solve of every "
        "frame (default 40); the finite-difference Jacobians add about one batch solve per "
        "fitted parameter each, so the total printed at the end is larger",
    )
    p.add_argument(
        "--starts",
        type=int,
        default=1,
        help="fit from this many starting points and keep the best (default 1: the prior; "
        "more run in parallel on Dask)",
    )
    p.add_argument(
        "--seed", type=int, default=None, help="with --starts > 1: seed of the starts (default 0)"
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="with --starts > 1: LocalCluster worker processes (default 2; 0: in this process)",
    )
    p.add_argument(
        "--scheduler", default=None, help="with --starts > 1: an existing Dask scheduler address"
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    add_force(p)
    p.set_defaults(func=cmd_identify)


def _read(paths):
    from ccrobot.files import check_regular_file
    from ccrobot.frames import read_recording

    out = []
    for path in paths:
        check_regular_file(path, max_bytes=MAX_SESSION_BYTES, what="session file")
        out.append(read_recording(path))
    return out


def cmd_identify(args: argparse.Namespace) -> int:
    from ccrobot.identify import DEFAULT_PARAMETERS, fit_data_from_sessions, identify
    from ccrobot.identify.report import REPORT_FILES, robot_file_text, write_report
    from ccrobot.robot import load_robot

    if args.output.suffix.lower() != ".toml":
        raise ValueError(f"-o {str(args.output)!r}: a robot file must end in .toml")
    if not (math.isfinite(args.angle_sigma_deg) and args.angle_sigma_deg > 0):
        raise ValueError(f"--angle-sigma-deg = {args.angle_sigma_deg!r}: must be a number > 0")
    if args.max_evaluations < 2:
        raise ValueError(f"--max-evaluations = {args.max_evaluations}: must be >= 2")
    if not 1 <= args.starts <= 1000:
        raise ValueError(f"--starts = {args.starts}: must be in 1..1000")
    if args.workers is not None and args.workers < 0:
        raise ValueError(f"--workers = {args.workers}: must be >= 0")
    if args.starts == 1:
        given = [f"--{k}" for k in ("seed", "workers", "scheduler") if getattr(args, k) is not None]
        if given:
            raise ValueError(f"{' / '.join(given)} need --starts > 1 (one fit runs here)")
    if args.starts > 1 and (args.workers != 0 or args.scheduler):
        require("distributed", "cluster", "identify --starts N on Dask (--workers 0: here)")
    params = comma_list(args.params, "--params") or DEFAULT_PARAMETERS
    check_output_folder(args.report)
    inputs = list(args.sessions) + list(args.validate or [])
    check_outputs(
        [args.output] + [args.report / n for n in REPORT_FILES], force=args.force, inputs=inputs
    )
    log = None if args.quiet else (lambda m: print(m, file=sys.stderr, flush=True))
    train = _read(args.sessions)
    held = _read(args.validate) if args.validate else None
    robot_name = args.robot or str(train[0].meta.get("robot", ""))
    if not robot_name:
        raise ValueError(
            f"session {str(args.sessions[0])!r} names no robot (metadata 'robot'): pass --robot"
        )
    prior = load_robot(robot_name)
    names = [p.stem for p in args.sessions]
    data = fit_data_from_sessions(train, prior, names)
    vdata = fit_data_from_sessions(held, prior, [p.stem for p in args.validate]) if held else None
    import numpy as np

    fit_options = {
        "angle_sigma": float(np.radians(args.angle_sigma_deg)),
        "max_evaluations": args.max_evaluations,
    }
    multi = None
    if args.starts == 1:
        with Progress("identify", unit="evaluations (at most)") as bar:
            res = identify(prior, data, params, log=log, progress=bar, **fit_options)
    else:
        multi = _multistart(prior, data, params, args, fit_options, log)
        res = multi.best
    if not res.converged:
        print(
            f"ccrobot identify: the fit did not converge: {res.message}; nothing written",
            file=sys.stderr,
        )
        return 1
    note = ""
    if multi:
        note = (
            f"Multi-start: the best of {args.starts} starts (seed {_multi_seed(args)}): start "
            f"{multi.best_index}; {sum(r.converged for r in multi.results)} converged"
            + (f", starts {multi.distinct} at other minima" if multi.distinct else "")
            + "."
        )
    text = robot_file_text(res, args.name, note=note)
    load_robot_check = _check_loads(text)
    rows = write_report(
        res, args.report, data, vdata, force=args.force, starts=multi.rows() if multi else None
    )
    write_text(args.output, text)
    for r in res.summary():
        tag = (
            f"{r['value']:.5g} +- {r['standard_error']:.2g} {r['unit']}"
            + (" (on its bound)" if r["at_bound"] else "")
            if r["fitted"]
            else f"held at {r['prior']:.5g} {r['unit']} ({r['held_because']})"
        )
        print(f"{r['name']:16s} {tag}")
    for r in rows:
        print(
            f"{r['session']} ({r['role']}): mean tip error {r['prior_pos_mean_mm']:.3f} -> "
            f"{r['identified_pos_mean_mm']:.3f} mm"
        )
    print(
        f"wrote {args.output} ({load_robot_check}) and {args.report}/ in {(multi or res).seconds:.0f} s"
    )
    return 0


def _multistart(prior, data, params, args, fit_options, log):
    """``--starts N``: the fits on Dask, a line per start, the best kept."""
    from ccrobot.identify import identify_multistart

    workers = 2 if args.workers is None else args.workers
    if log:
        where = args.scheduler or (f"{workers} local workers" if workers else "in this process")
        log(f"{args.starts} starts ({where})")
    bar = Progress("identify", args.starts, "starts")
    m = identify_multistart(
        prior,
        data,
        params,
        starts=args.starts,
        seed=_multi_seed(args),
        workers=workers,
        scheduler=args.scheduler,
        progress=bar,
        **fit_options,
    )
    bar.close()
    for r in m.rows():
        if not r["converged"]:  # (its tip error may be of frames that did not solve)
            print(f"start {r['start']}: cost {r['cost']:.6g}, not converged: {r['message']}")
            continue
        tag = ", best" if r["best"] else (", a distinct minimum" if r["distinct"] else "")
        print(
            f"start {r['start']}: cost {r['cost']:.6g}, mean tip error {r['pos_mean_mm']:.3f} mm,"
            f" converged{tag}"
        )
    if m.distinct:
        print(
            f"ccrobot identify: starts {m.distinct} converged elsewhere (beyond 2 standard "
            f"errors of the best, start {m.best_index}): the data hold more than one minimum",
            file=sys.stderr,
        )
    return m


def _multi_seed(args) -> int:
    return 0 if args.seed is None else args.seed


def _check_loads(text: str) -> str:
    """The robot file must load back (a bug otherwise, caught before anything is written)."""
    import tomllib

    from ccrobot.robot.loading import robot_from_toml_dict

    r = robot_from_toml_dict(tomllib.loads(text), "<identified robot>")
    return f"robot {r.name!r}, {r.n_beams} beams"
