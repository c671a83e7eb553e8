"""``ccrobot compare``: run chosen models on the same load cases and write the comparison."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ccrobot.cli._parse import add_force
from ccrobot.files import check_output_folder, check_outputs


def cmd_compare(args: argparse.Namespace) -> int:
    from ccrobot.baselines.models import MODELS
    from ccrobot.bench.compare import (
        compare_models,
        comparison_outputs,
        default_cases,
        write_comparison,
    )

    models = [m.strip() for m in args.models.split(",") if m.strip()]
    for m in models:
        if m not in MODELS:
            raise ValueError(f"--models: unknown model {m!r} (choose from {', '.join(MODELS)})")
    cases = default_cases()
    if args.cases:
        want = [c.strip() for c in args.cases.split(",") if c.strip()]
        cases = [c for c in cases if any(c.name == w or c.name.startswith(w + "-") for w in want)]
        if not cases:
            raise ValueError(f"--cases {args.cases!r}: matches no case (e.g. A, B-25g, C-0g-load)")
    steps = 2 if args.quick else args.steps
    if args.quick:
        cases = cases[:1]
    out = Path(args.out)
    check_output_folder(out)
    check_outputs(comparison_outputs(cases, out, not args.no_figures), force=args.force)
    runs = compare_models(models, cases, steps)
    paths = write_comparison(runs, out, figures=not args.no_figures, force=True)
    rates: dict = {}
    failed = 0
    for r in runs:
        rates.setdefault(r.model, []).append(r.rate_hz)
        bad = int(np.sum(r.status != 0))
        if bad:
            failed += bad
            print(
                f"{r.model} {r.case.name}: {bad} of {len(r.status)} solves did not converge "
                f"(worst status {int(r.status.max())})"
            )
    for m, v in rates.items():
        print(f"{m:8s} median rate {np.median(v):9.0f} Hz")
    print(f"wrote {paths['csv']} and {paths['markdown']}")
    return 0 if failed == 0 else 1


def add_compare_parser(sub) -> None:
    from ccrobot.baselines.models import DEFAULT_MODELS, MODELS

    p = sub.add_parser(
        "compare",
        help="compare the models (TBCM, BCM, EB, Cosserat rods)",
        description="Run the chosen models on the same load cases (planes A, B "
        "single segment; C dual; 0 / 25 g; loading / unloading) "
        "and write compare.csv, compare_pairs.csv, compare.md and "
        "shape-overlay figures.",
    )
    p.add_argument(
        "--models",
        default=",".join(DEFAULT_MODELS),
        help=f"comma-separated models from {','.join(MODELS)} "
        f"(default: {','.join(DEFAULT_MODELS)}; tbcm_ng is the slow loop version of tbcm)",
    )
    p.add_argument(
        "--cases",
        default=None,
        help="comma-separated case names or prefixes, e.g. A,C-25g (default: all)",
    )
    p.add_argument("--steps", type=int, default=10, help="tension levels per sweep (default 10)")
    p.add_argument("--out", default="compare-output", help="output folder")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--quick", action="store_true", help="one case, two levels (smoke test)")
    add_force(p)
    p.set_defaults(func=cmd_compare)
