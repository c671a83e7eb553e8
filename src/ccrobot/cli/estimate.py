"""``ccrobot estimate SESSION.h5 --out DIR``: the contact estimator over a session (thin).

A twin session is scored against its truth; a runtime log (``ccrobot run --log``) is
estimated by the replay's path (``ccrobot.runtime.offline``): the same estimates as
``ccrobot run --backend replay LOG`` bit for bit, with metrics and a figure without truth.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ccrobot.cli._parse import add_force
from ccrobot.files import check_output_folder, check_outputs
from ccrobot.progress import Progress

OUTPUTS = ("estimates.h5", "metrics.json", "perception.png")


def add_estimate_parser(sub) -> None:
    p = sub.add_parser(
        "estimate",
        help="contact force and location from a session (estimates.h5, metrics.json, figure)",
    )
    p.add_argument("session", type=Path, help="session file (.h5)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument(
        "--method",
        choices=("weighted", "paper"),
        default="weighted",
        help="weighted: every residual by the sensors' noise (default); paper: the paper's "
        "two-step method (docs/perception.md)",
    )
    p.add_argument(
        "--every",
        type=int,
        default=None,
        help="estimate every n-th F/T frame (default: all; a runtime log: as its replay, "
        "every 4th)",
    )
    p.add_argument(
        "--no-average",
        dest="average",
        action="store_false",
        help="with --every n > 1: estimate from every n-th frame alone (the frames between "
        "are only read for the tare); default: from the mean of the n frames up to it "
        "(docs/perception.md section 3)",
    )
    p.add_argument(
        "--load-direction",
        default=None,
        metavar="gravity|x,y,z",
        help="a contact force of known direction (a weight): 'gravity' (the session's "
        "mounting) or x,y,z in the base frame; its magnitude is estimated (default: any "
        "direction)",
    )
    p.add_argument(
        "--load-site",
        default=None,
        metavar="tip",
        help="tip: the load is known to hang from the tip (a weight, a tool): its site is "
        "not estimated, its direction is unless --load-direction gives it (weighted method; "
        "default: a contact anywhere on the surface)",
    )
    p.add_argument(
        "--calibration", default=None,
        help="runtime log: tension calibration JSON (default: the twin's for a simulated bench)",
    )  # fmt: skip
    add_force(p)
    p.set_defaults(func=cmd_estimate)


def _load_direction(text):
    """None, "gravity" or a (3,) tuple from --load-direction's text."""
    if text is None or text == "gravity":
        return text
    try:
        v = tuple(float(x) for x in text.split(","))
    except ValueError:
        v = ()
    if len(v) != 3 or not all(abs(x) < float("inf") for x in v) or not any(v):
        raise ValueError(
            f"--load-direction {text!r}: must be 'gravity' or three finite numbers x,y,z "
            "(base frame, not all zero)"
        )
    return v


def _read_session(path: Path):
    """A twin session (validated as one; format 1 converted), or any other session of the
    common format (an imported rig recording: ``ccrobot import``), whose metrics are NaN
    without a contact truth."""
    from ccrobot.frames import read_recording
    from ccrobot.twin.sessions import KIND, load_session, validate_session

    try:
        rec = read_recording(path)
    except ValueError as e:
        if "ccrobot.twin.session" not in str(e):
            raise
        return load_session(path)
    return validate_session(rec, f"session file {str(path)!r}") if rec.kind == KIND else rec


def cmd_estimate(args: argparse.Namespace) -> int:
    from ccrobot.bench.perception import estimate_session, write_estimates
    from ccrobot.files import check_regular_file
    from ccrobot.runtime.replay import is_runtime_log

    if args.every is not None and args.every < 1:
        raise ValueError(f"--every {args.every}: must be an integer >= 1")
    direction = _load_direction(args.load_direction)
    if args.load_site not in (None, "tip") or (args.load_site and args.method != "weighted"):
        raise ValueError(
            f"--load-site {args.load_site} with --method {args.method}: must be 'tip' (a load "
            "hung from the tip), with --method weighted (the paper's method locates the "
            "contact on its grid)"
        )
    out = check_output_folder(args.out)
    check_outputs([out / n for n in OUTPUTS], force=args.force, inputs=[args.session])
    check_regular_file(args.session, max_bytes=8 * 2**30, what="session file")
    log = is_runtime_log(args.session)
    if not args.average and (args.every or 1) == 1 and not log:
        raise ValueError(
            "--no-average: needs --every n > 1 (every frame is estimated: there is nothing "
            "to average)"
        )
    if log:
        if args.load_site is not None:
            raise ValueError(
                f"--load-site {args.load_site}: for simulated sessions; a runtime log is "
                "estimated as its replay is"
            )
        if direction is not None:
            raise ValueError(
                f"--load-direction {args.load_direction}: for simulated sessions; a runtime "
                "log is estimated as its replay is"
            )
        # a rig's (or the simulated bench's) own log: the replay's path, so the estimates
        # equal `ccrobot run --backend replay LOG`'s; metrics without a truth
        from ccrobot.runtime.log import read_log
        from ccrobot.runtime.offline import estimate_recording, metrics_without_truth

        rec = read_log(args.session)
        arrays, stats = estimate_recording(args.session, method=args.method, every=args.every,
                                           calibration=args.calibration,
                                           average=args.average)  # fmt: skip
        metrics = metrics_without_truth(arrays, stats)
    else:
        rec = _read_session(args.session)
        with Progress(f"estimate ({args.method})", unit="frames") as bar:
            arrays, metrics = estimate_session(
                rec,
                args.method,
                every=args.every or 1,
                progress=bar,
                load_direction=direction,
                average=None if args.average else False,
                load_site=args.load_site,
            )
    paths = write_estimates(out, rec, arrays, metrics, args.method)
    for k, v in metrics.items():
        print(f"{k}: {v:.4g}" if isinstance(v, float) else f"{k}: {v}")
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0
