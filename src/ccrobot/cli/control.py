"""``ccrobot control track|force``: closed-loop runs on the interactive simulated plant.

``ccrobot control track --trajectory circle|line|FILE --backend sim --duration-s T
--stats S.json --log L.h5`` tracks a tip reference; ``ccrobot control force --newton 0.1
--backend sim ...`` presses a probe with a force. FILE: a CSV with the header
``t_s,x_mm,y_mm,z_mm`` (docs/control.md). Prints one summary line; ``stats.json`` holds
``tracking_rms_mm``, ``tracking_max_mm``, ``force_error_mean_mN``, ``tension_max_N``,
``strain_max``, ``rate_hz``, ``latency_p99_ms``, ``safe_state_events`` (and more). Exit code 0,
or 4 when the run ended in a safe state.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from ccrobot.cli._parse import add_force, parse_vector
from ccrobot.files import check_outputs, write_text


def _finite(flag: str, value: float, lo: float, hi: float) -> float:
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ValueError(f"{flag} {value!r}: must be in [{lo:g}, {hi:g}]")
    return float(value)


def cmd_control(args: argparse.Namespace) -> int:
    from ccrobot.cli import EXIT_SAFE_STATE
    from ccrobot.control.closed_loop import Limits
    from ccrobot.runtime.control_run import ControlOptions, run_control

    if args.backend != "sim":
        raise ValueError(f"--backend {args.backend!r}: only sim (the interactive plant) for now")
    outputs = [p for p in (args.log, args.stats) if p]
    inputs = [args.trajectory] if getattr(args, "trajectory", None) not in (None, "circle",
                                                                              "line") else []  # fmt: skip
    check_outputs(outputs, force=args.force, inputs=inputs)
    if not args.max_tension_N > args.floor_N:
        raise ValueError(f"--max-tension-N {args.max_tension_N:g}: must be above --floor-N "
                         f"{args.floor_N:g}")  # fmt: skip
    limits = Limits(
        floor=_finite("--floor-N", args.floor_N, 0.0, 20.0),
        max_tension=_finite("--max-tension-N", args.max_tension_N, 0.0, 20.0),
        rate=_finite("--rate-N-per-s", args.rate_N_per_s, 1e-3, 1e4),
        strain_limit=None if args.strain_limit is None else _finite(
            "--strain-limit", args.strain_limit, 1e-4, 0.5),
    )  # fmt: skip
    kw = {}
    if args.mode == "track":
        kw = dict(trajectory=args.trajectory,
                  radius=_finite("--radius-mm", args.radius_mm, 0.01, 10.0) * 1e-3,
                  frequency=_finite("--frequency-hz", args.frequency_hz, 0.01, 5.0))  # fmt: skip
    else:
        kw = dict(newton=_finite("--newton", args.newton, 0.001, 2.0), direction=args.direction,
                  probe_gap=_finite("--probe-gap-mm", args.probe_gap_mm, 0.0, 10.0) * 1e-3)  # fmt: skip
    opts = ControlOptions(
        mode=args.mode,
        robot=args.robot,
        duration_s=_finite("--duration-s", args.duration_s, 0.01, 3600.0),
        realtime=not args.fast,
        seed=args.seed,
        faults=tuple(args.fault or ()),
        limits=limits,
        log=args.log,
        safe_state=args.safe_state,
        **kw,
    )
    out, _, _ = run_control(opts)
    if args.stats:
        write_text(args.stats, json.dumps(out, indent=2) + "\n")
    if args.mode == "track":
        what = (f"tracking RMS {out['tracking_rms_mm']:.3f} mm, max {out['tracking_max_mm']:.3f} mm"
                if out["tracking_rms_mm"] is not None else "no tracking window (run longer)")  # fmt: skip
    else:
        what = (f"force error mean {out['force_error_mean_mN']:.1f} mN, max force "
                f"{out['force_max_N']:.3f} N" if out["force_error_mean_mN"] is not None
                else "no settled window (run longer)")  # fmt: skip
    ev = out["safe_state_reasons"]
    print(f"{what}; tension max {out['tension_max_N']:.2f} N, strain max "
          f"{out['strain_max']:.4f}, {out['rate_hz']:.0f} Hz, latency p99 "
          f"{out['latency_p99_ms']:.2f} ms; safe state: {ev[0] if ev else 'none'}")  # fmt: skip
    if ev:
        print(f"ccrobot control: ended in the safe state: {ev[0]}", file=sys.stderr)
        return EXIT_SAFE_STATE
    return 0


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backend", default="sim",
                   help="sim: the interactive simulated plant (the only backend for now)")  # fmt: skip
    p.add_argument("--robot", default="dual", help="the controller's robot preset (default dual)")
    p.add_argument("--duration-s", type=float, default=5.0,
                   help="control time after the plant's 0.5 s rest window, s (default 5)")  # fmt: skip
    p.add_argument("--fast", action="store_true",
                   help="as fast as possible instead of 1 kHz real time")  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="seed of the sensors")
    p.add_argument("--stats", default=None, help="write the run's statistics (JSON)")
    p.add_argument("--log", default=None, help="write the runtime log (HDF5 session format)")
    add_force(p)
    p.add_argument("--floor-N", type=float, default=0.3, help="least cable tension, N")
    p.add_argument("--max-tension-N", type=float, default=4.3, help="most cable tension, N")
    p.add_argument("--rate-N-per-s", type=float, default=20.0,
                   help="largest tension change of a cable, N/s")  # fmt: skip
    p.add_argument("--strain-limit", type=float, default=None,
                   help="largest model peak strain at a command (default: the robot's)")  # fmt: skip
    p.add_argument("--safe-state", choices=("hold", "release"), default="hold",
                   help="what a watchdog trip commands: hold the tensions or release them "
                        "to the pretension")  # fmt: skip
    p.add_argument("--fault", action="append", metavar="KIND@T",
                   help="rehearse a fault at T s (as ccrobot run --fault); repeatable")  # fmt: skip


def add_control_parser(sub) -> None:
    """Register ``ccrobot control track`` and ``ccrobot control force``."""
    p = sub.add_parser("control", help="closed-loop tip tracking or contact-force control (sim)")
    modes = p.add_subparsers(dest="mode", metavar="MODE")
    modes.required = True
    t = modes.add_parser("track", help="track a tip reference (circle, line or a CSV file)")
    t.add_argument("--trajectory", default="circle",
                   help="circle, line, or a CSV file t_s,x_mm,y_mm,z_mm (base frame)")  # fmt: skip
    t.add_argument("--radius-mm", type=float, default=2.5,
                   help="circle radius / line half-length, mm (default 2.5: a 5 mm circle)")  # fmt: skip
    t.add_argument("--frequency-hz", type=float, default=0.25, help="turns per second")
    _common(t)
    t.set_defaults(func=cmd_control)
    f = modes.add_parser("force", help="press the simulated probe with a force")
    f.add_argument("--newton", type=float, default=0.1, help="contact force to hold, N")
    f.add_argument("--direction", type=parse_vector, default=(1.0, 0.0, 0.0),
                   help="pressing direction of the tip, base frame (default 1,0,0)")  # fmt: skip
    f.add_argument("--probe-gap-mm", type=float, default=1.0,
                   help="distance of the probe face from the rest tip, mm (default 1)")  # fmt: skip
    _common(f)
    f.set_defaults(func=cmd_control)
