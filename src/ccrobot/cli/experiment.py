"""``ccrobot experiment``: the simulated bench from the command line (thin: parse, call, print)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from ccrobot.cli._parse import add_force, comma_list
from ccrobot.files import check_output_folder, check_outputs
from ccrobot.progress import Progress


def add_experiment_parser(subparsers) -> None:
    """Register ``experiment table2`` and ``experiment run`` under ``subparsers``."""
    p = subparsers.add_parser("experiment", help="simulated bench: the paper's experiments")
    sub = p.add_subparsers(dest="experiment_command", required=True)
    t = sub.add_parser("table2", help="regenerate Table 2 on the simulated bench")
    t.add_argument("--out", type=Path, default=Path("table2-output"), help="output folder")
    t.add_argument("--seed", type=int, default=0,
                   help="seed of the truth robot and every sensor (default 0)")
    t.add_argument("--quick", action="store_true", help="few truth knots (smoke test)")
    t.add_argument("--cases", default=None, help="comma list, e.g. A-0g,C-25g")
    t.add_argument(
        "--models",
        default=None,
        help="comma list of tbcm,tbcm_ng,bcm_sm,crm_sm,crm,eb_sm (default: all)",
    )
    t.add_argument("--no-noise-free", action="store_true", help="skip the noise-free run")
    t.add_argument("--friction", choices=("memory", "paper"), default="memory",
                   help="the models' capstan friction: with memory of the previous frame "
                        "(default, as the truth) or the paper's loading/unloading law")
    t.add_argument("--identify", action="store_true",
                   help="add the row 'This (identified)' (tbcm_identified): the robot "
                        "identified on the same cases recorded with --identify-seed")
    t.add_argument("--identify-seed", type=int, default=None,
                   help="seed of the identification sessions (default --seed + 1)")
    t.add_argument("--identify-on", choices=("same-robot", "other-robot"), default="same-robot",
                   help="identify on the scored sessions' truth robot recorded again (default) "
                        "or on another seed's robot (another unit of the same drawing)")
    add_force(t)
    t.set_defaults(func=cmd_table2)
    q = sub.add_parser("perception", help="contact and probe sessions, both estimator "
                                          "methods: perception.csv")
    q.add_argument("--out", type=Path, default=Path("perception-output"), help="output folder")
    q.add_argument("--seed", type=int, default=1, help="session seed (default 1: the "
                                                       "estimator was developed on seed 0)")
    q.add_argument("--quick", action="store_true", help="short sessions (smoke test)")
    q.add_argument("--every", type=int, default=1, help="estimate every n-th F/T frame")
    q.add_argument("--no-average", dest="average", action="store_false",
                   help="with --every n > 1: from every n-th frame alone, not the mean of "
                        "the n frames up to it")
    add_force(q)
    q.set_defaults(func=cmd_perception)
    r = sub.add_parser("run", help="simulate one protocol and write its session (HDF5)")
    r.add_argument("protocol", help="A-0g, A-25g, B-0g, B-25g, C-0g, C-25g, contact or probe")
    r.add_argument("-o", "--output", type=Path, required=True, help="session file (.h5)")
    r.add_argument("--seed", type=int, default=0,
                   help="seed of the truth robot and every sensor (default 0)")
    r.add_argument("--quick", action="store_true",
                   help="fewer truth knots and a faster stroke (smoke test)")
    r.add_argument("--noise-free", action="store_true", help="ideal sensors")
    add_force(r)
    r.set_defaults(func=cmd_run)


def _split(text, name):
    return comma_list(text, f"--{name}")


def cmd_table2(args: argparse.Namespace) -> int:
    from ccrobot.bench.table2 import (
        TABLE2_CASES,
        TABLE2_FILES,
        TABLE2_MODELS,
        markdown_table,
        run_table2,
    )

    out = Path(args.out)
    check_output_folder(out)
    cases = _split(args.cases, "cases") or TABLE2_CASES
    models = _split(args.models, "models") or TABLE2_MODELS
    names = [out / n for n in TABLE2_FILES] + [out / "sessions" / f"{c}.h5" for c in cases]
    if args.identify:
        from ccrobot.twin.protocols import get_protocol

        if args.identify_seed == args.seed:
            raise ValueError(f"--identify-seed {args.identify_seed}: must differ from --seed "
                             f"{args.seed} (the identified robot is scored on other sessions)")
        names += [out / "identify_targets.csv", out / "identify_error_budget.csv"]
        for rname in sorted({get_protocol(c).robot for c in cases}):
            names += [out / "identified" / f"{rname}-identified.toml",
                      out / "identified" / rname / "identify.json"]
    check_outputs(names, force=args.force)
    # before the run; write_outputs checks again with the exact session names
    t0 = time.perf_counter()
    with Progress("table2", unit="steps") as bar:
        run = run_table2(
            cases,
            models,
            seed=args.seed,
            quick=args.quick,
            noise_free=not args.no_noise_free,
            out=args.out,
            log=print,
            force=args.force,
            friction=args.friction,
            identify=args.identify,
            identify_seed=args.identify_seed,
            identify_on=args.identify_on,
            progress=bar,
        )
    print(markdown_table(run.rows))
    if run.rows_noise_free:
        print("\nnoise-free sensors:")
        print(markdown_table(run.rows_noise_free))
    print(
        f"\nwrote {args.out}/table2.csv, table2.md, figures and sessions "
        f"in {time.perf_counter() - t0:.0f} s"
    )
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from ccrobot.twin.protocols import run_protocol
    from ccrobot.twin.sessions import write_session

    if args.output.suffix.lower() not in (".h5", ".hdf5"):
        raise ValueError(f"-o {str(args.output)!r}: a session file must end in .h5 or .hdf5")
    check_outputs([args.output], force=args.force)
    if args.protocol == "probe":
        from ccrobot.twin.probe import run_probe

        with Progress(f"experiment run {args.protocol}", unit="truth knots") as bar:
            s = run_probe(seed=args.seed, noise=not args.noise_free, quick=args.quick,
                          n_presses=4 if args.quick else 12, progress=bar)
    else:
        with Progress(f"experiment run {args.protocol}", unit="truth knots") as bar:
            s = run_protocol(args.protocol, seed=args.seed, noise=not args.noise_free,
                             quick=args.quick, progress=bar)
    path = write_session(s, args.output)
    bad = int((s["truth"]["status"] != 0).sum())
    print(
        f"wrote {path} ({s.meta['protocol']}, {len(s['truth'].time)} truth knots, "
        f"{bad} not converged)"
    )
    return 0


def cmd_perception(args: argparse.Namespace) -> int:
    from ccrobot.bench.perception import run_perception_experiment

    if args.every < 1:
        raise ValueError(f"--every {args.every}: must be an integer >= 1")
    if not args.average and args.every == 1:
        raise ValueError("--no-average: needs --every n > 1 (there is nothing to average)")
    out = check_output_folder(args.out)
    check_outputs([out / "perception.csv"], force=args.force)
    t0 = time.perf_counter()
    with Progress("perception", unit="estimates") as bar:
        rows = run_perception_experiment(out, seed=args.seed, quick=args.quick,
                                         every=args.every, progress=bar,
                                         average=None if args.average else False)
    for r in rows:
        print(f"{r['protocol']:8s} {r['method']:9s} force {r['force_error_mean_mN']:.3g} / "
              f"{r['force_error_max_mN']:.3g} mN, location (observable) "
              f"{r['location_error_mean_mm']:.3g} / {r['location_error_p95_mm']:.3g} / "
              f"{r['location_error_max_mm']:.3g} mm, observable {r['observable_fraction']:.3g}, "
              f"coverage {r['coverage_95']:.3g}, false contact {r['false_contact_rate']:.3g}")
    print(f"wrote {out / 'perception.csv'} ({time.perf_counter() - t0:.0f} s)")
    return 0
