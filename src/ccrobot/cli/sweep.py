"""``ccrobot sweep SPEC.toml --out DIR``: a design study over robot-file keys on Dask (thin:
parse, check, call :mod:`ccrobot.bench.sweep`, write)."""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from ccrobot.cli._parse import add_force
from ccrobot.extras import require
from ccrobot.files import check_output_folder, check_outputs, check_regular_file
from ccrobot.progress import Progress

MAX_SPEC_BYTES = 2**20


def add_sweep_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="design study: vary robot-file keys, evaluate workspace, strain, stiffness",
        description="Evaluate every design point of a sweep spec (grid, uniform or Gaussian "
        "sample over robot-file keys; Gaussian: Monte Carlo over a manufacturing spread) on a "
        "Dask cluster: workspace sample, peak strain, tip stiffness. Writes sweep.csv, "
        "sweep.json (with each metric's spread) and sweep.png.",
    )
    p.add_argument("spec", type=Path, help="sweep spec (TOML)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument(
        "--workers",
        type=int,
        default=2,
        help="LocalCluster worker processes (default 2; 0: in this process, no Dask)",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        help="address of an existing Dask scheduler (tcp://host:port) instead",
    )
    p.add_argument(
        "--scaling",
        action="store_true",
        help="also time the sweep on 1 and 2 warmed-up workers (scaling.json)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_force(p)
    p.set_defaults(func=cmd_sweep)


def cmd_sweep(args: argparse.Namespace) -> int:
    import json

    from ccrobot.bench.sweep import SWEEP_FILES, load_spec, measure_scaling, run_sweep, write_sweep
    from ccrobot.files import write_text

    if args.workers < 0 or args.workers > 64:
        raise ValueError(f"--workers {args.workers}: must lie in [0, 64]")
    check_regular_file(args.spec, max_bytes=MAX_SPEC_BYTES, what="sweep spec")
    check_output_folder(args.out)
    outs = [args.out / n for n in SWEEP_FILES] + (
        [args.out / "scaling.json"] if args.scaling else []
    )
    check_outputs(outs, force=args.force, inputs=[args.spec])
    if args.workers != 0 or args.scheduler:
        require("distributed", "cluster", "ccrobot sweep on Dask (--workers 0: in this process)")
    spec = load_spec(args.spec)
    t0 = time.perf_counter()
    with Progress("sweep", unit="design points") as bar:
        rows = run_sweep(spec, scheduler=args.scheduler, workers=args.workers, progress=bar)
    seconds = time.perf_counter() - t0
    extra = {
        "seconds": seconds,
        "workers": args.workers,
        "scheduler": args.scheduler,
        "load_average": list(os.getloadavg()),
    }
    write_sweep(rows, spec, args.out, force=args.force, extra=extra)
    bad = sum(int(r.get("n_failed", 0) or 0) > 0 for r in rows)
    invalid = sum(bool(r.get("error")) for r in rows)
    print(
        f"wrote {args.out}/sweep.csv, sweep.json, sweep.png: {len(rows)} design points "
        f"({invalid} invalid designs, {bad} with load cases that did not converge) in "
        f"{seconds:.1f} s"
    )
    if args.scaling:
        sc = measure_scaling(spec)
        write_text(args.out / "scaling.json", json.dumps(sc, indent=1) + "\n")
        s = sc["seconds"]
        print(
            f"scaling: 1 worker {s[1]:.2f} s, 2 workers {s[2]:.2f} s: "
            f"{sc['speedup'][2]:.2f}x; cores the workers got: {sc['cores_used'][1]:.2f} and "
            f"{sc['cores_used'][2]:.2f} (load average {sc['load_before'][0]:.1f} on "
            f"{sc['cpu_count']} cores)"
        )
    return 1 if bad else 0
