"""``ccrobot run``: the live loop from the rig, the simulated bench or a recording.

``ccrobot run --backend sim [--protocol A-0g] [--fast]``,
``ccrobot run --backend replay FILE [--speed X]``, ``ccrobot run --rig rig.toml`` (the rig
file names the robot and the calibration; ``--robot`` / ``--calibration`` override); with ``--log out.h5``, ``--view``, ``--duration-s T``,
``--stats stats.json``. Prints one summary line; ``stats.json`` holds ``rate_hz``,
``latency_p50_ms``, ``latency_p99_ms``, ``deadline_misses``, ``frames``, ``frames_dropped``,
``safe_state_events`` (and more). Exit code: 0, or 4 when the run ended in a safe state, 5 when
it made no valid estimate, 130 / 143 when SIGINT / SIGTERM ended it
(:func:`exit_code_of_run`).
"""

from __future__ import annotations

import argparse
import json
import sys

from ccrobot.cli._parse import add_force
from ccrobot.files import check_outputs, write_text


def _rt_priority(args: argparse.Namespace, backend: str) -> int:
    """``--rt-priority``, else ``DEFAULT_RT_PRIORITY`` for a live run (the rig, the sim in
    real time) and 0 (normal scheduling) offline."""
    from ccrobot.runtime.session import DEFAULT_RT_PRIORITY

    if args.rt_priority is not None:
        return args.rt_priority
    live = backend == "rig" or (backend == "sim" and not args.fast)
    return DEFAULT_RT_PRIORITY if live else 0


def cmd_run(args: argparse.Namespace) -> int:
    from ccrobot.runtime.session import RunOptions, run_session

    backend = "rig" if args.rig else (args.backend or "sim")
    if args.rig and args.backend:
        raise ValueError("give either --rig rig.toml or --backend sim|replay, not both")
    if args.estimate_every is not None and args.estimate_every < 1:
        raise ValueError(f"--estimate-every {args.estimate_every}: must be an integer >= 1")
    if backend == "replay" and not args.file:
        raise ValueError("--backend replay needs FILE (a runtime log or a twin session)")
    if args.foxglove:
        from ccrobot.interop import require

        # before any work: the one-line missing-extra error
        require("foxglove", what="ccrobot run --foxglove")
    outputs = [p for p in (args.log, args.stats) if p]
    inputs = [p for p in (args.file, args.rig, args.calibration) if p]
    check_outputs(outputs, force=args.force, inputs=inputs)
    if args.log:
        from ccrobot.runtime.log import partial_path_of

        partial = partial_path_of(args.log)
        if partial.exists() and not args.force:
            raise FileExistsError(
                f"{str(partial)!r}: the log of a run that did not finish; recover it with "
                f"`ccrobot recover {partial} -o FIXED.h5`, or replace it (--force)"
            )
    opts = RunOptions(
        backend=backend,
        replay_file=args.file,
        rig_file=args.rig,
        protocol=args.protocol,
        seed=args.seed,
        realtime=not args.fast,
        speed=args.speed,
        duration_s=args.duration_s,
        log=args.log,
        view=args.view,
        view_port=args.view_port,
        robot=args.robot,
        calibration=args.calibration,
        rt_priority=_rt_priority(args, backend),
        estimate=args.estimate,
        safe_state=args.safe_state,
        faults=tuple(args.fault or ()),
        estimate_every=args.estimate_every,
        estimate_average=args.estimate_average,
        replace_partial=args.force,
        foxglove=args.foxglove,
        foxglove_port=args.foxglove_port,
    )
    stats = run_session(opts)
    d = stats.as_dict()
    if args.stats:
        write_text(args.stats, json.dumps(d, indent=2) + "\n")
    ev = d["safe_state_events"]
    print(
        f"{d['frames']} frames in {d['duration_s']:.2f} s ({d['rate_hz']:.0f} Hz, "
        f"{d['x_real_time']:.1f}x real time), latency p50 {d['latency_p50_ms']:.3f} ms, "
        f"p99 {d['latency_p99_ms']:.3f} ms, {d['deadline_misses']} deadline misses, "
        f"{d['frames_dropped']} dropped; safe state: "
        + (f"{ev[0]['reason']} ({ev[0]['detail']})" if ev else "none")
    )
    if "refused" in d["scheduling"] and args.rt_priority:  # asked for it, the OS said no
        print(
            f"ccrobot run: warning: --rt-priority {args.rt_priority}: ran with {d['scheduling']}",
            file=sys.stderr,
        )
    code, why = exit_code_of_run(d)
    if why:
        print(f"ccrobot run: {why}", file=sys.stderr)
    return code


def exit_code_of_run(stats: dict) -> tuple[int, str]:
    """The exit code of a finished run from its ``stats.json`` and why (docs/files-and-errors.md):
    a signal (130 SIGINT, 143 SIGTERM) first, then a safe state (4), then no valid estimate
    (5); 0 otherwise."""
    from ccrobot.cli import EXIT_NO_ESTIMATE, EXIT_OK, EXIT_SAFE_STATE

    sig = stats.get("stop_signal")
    if sig:
        return 128 + int(sig), f"interrupted by signal {int(sig)} (log and statistics written)"
    ev = stats["safe_state_events"]
    if ev:
        e = ev[0]
        why = f"ended in the safe state: {e['reason']} at {e['time_s']:.3f} s ({e['detail']})"
        if "injected" in e:
            why += (f"; injected {e['injected']} at {e['injected_s']:.3f} s, detected after "
                    f"{e['detected_after_ms']:.1f} ms")  # fmt: skip
        return EXIT_SAFE_STATE, why
    if stats["estimates_valid"] == 0:
        return EXIT_NO_ESTIMATE, (
            f"no valid estimate ({stats['estimates_invalid']} invalid; a run shorter than the "
            "tare window, about 1 s of rest, has none)"
        )
    return EXIT_OK, ""


def add_run_parser(sub) -> None:
    """Register ``ccrobot run``."""
    p = sub.add_parser("run", help="live loop: rig, simulated bench or recording -> estimates")
    p.add_argument("file", nargs="?", default=None, help="recording to replay (--backend replay)")
    p.add_argument("--rig", default=None, help="rig TOML file (hardware: [ads], [netft])")
    p.add_argument("--backend", choices=("sim", "replay"), default=None,
                   help="sim: the simulated bench; replay: FILE")  # fmt: skip
    p.add_argument("--protocol", default="A-0g", help="sim: twin protocol (default A-0g)")
    p.add_argument("--seed", type=int, default=0, help="sim: seed of the truth and sensors")
    p.add_argument("--fast", action="store_true",
                   help="sim: as fast as possible instead of 1 kHz real time")  # fmt: skip
    p.add_argument("--speed", type=float, default=None,
                   help="replay: 1 = recorded speed (default: as fast as possible)")  # fmt: skip
    p.add_argument("--duration-s", type=float, default=None, help="run this long (backend time)")
    p.add_argument("--log", default=None, help="write the runtime log (HDF5 session format)")
    p.add_argument("--view", action="store_true", help="live 3D view in the browser (viser)")
    p.add_argument("--view-port", type=int, default=8080, help="port of the view (127.0.0.1)")
    p.add_argument("--foxglove", action="store_true",
                   help="stream the live topics to Foxglove (ws://127.0.0.1:PORT, the "
                        "interop extra; docs/interop.md)")  # fmt: skip
    p.add_argument("--foxglove-port", type=int, default=8765, help="port of the Foxglove server")
    p.add_argument("--stats", default=None, help="write the loop statistics (JSON)")
    add_force(p)
    p.add_argument(
        "--robot",
        default=None,
        help="robot preset or robot file (default: the rig file's, the backend's)",
    )
    p.add_argument(
        "--calibration", default=None, help="sensing calibration JSON (default: the rig file's)"
    )
    p.add_argument("--estimate", choices=("shape", "contact"), default=None,
                   help="estimate stage: the shape from the tensions, or the contact "
                        "estimator (default: contact when there is an F/T stream and the "
                        "contact estimator is installed, else shape)")  # fmt: skip
    p.add_argument("--estimate-every", type=int, default=None, metavar="N",
                   help="estimate every N-th reading once tared, a deterministic decimation "
                        "(default: every reading; a replay with the contact estimator: every "
                        "4th, for >= 2x real time)")  # fmt: skip
    p.add_argument("--no-estimate-average", dest="estimate_average", action="store_false",
                   help="contact estimates from their own reading alone (default: the mean "
                        "of the readings since the last estimate: offline those not "
                        "estimated, live those the worker could not take)")  # fmt: skip
    p.add_argument("--safe-state", choices=("hold", "release"), default="hold",
                   help="what a watchdog trip commands: hold the setpoints (default) or "
                        "release the cables to their pretension")  # fmt: skip
    p.add_argument("--fault", action="append", metavar="KIND@T",
                   help="sim: rehearse a fault at T s (ft_stall, gauge_stall, nan_wrench, "
                        "nan_encoder, plc_error, ads_disconnect); repeatable; --rig: "
                        "ads_disconnect@T only (the host drops its ADS link)")  # fmt: skip
    p.add_argument("--rt-priority", type=int, default=None,
                   help="SCHED_FIFO priority for the loop (Linux, needs the right; 0: off; "
                        "default: 10 for a live run, the rig or the real-time sim, where "
                        "granted; stats.json 'scheduling' says what ran)")  # fmt: skip
    p.set_defaults(func=cmd_run)
