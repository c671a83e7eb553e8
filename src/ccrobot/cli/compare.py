"""``ccrobot compare``: run chosen models on the same load cases and write the comparison."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ccrobot.cli._parse import add_force, comma_list
from ccrobot.files import check_output_folder, check_outputs
from ccrobot.progress import Progress


def cmd_compare(args: argparse.Namespace) -> int:
    from ccrobot.baselines.models import MODELS
    from ccrobot.bench.compare import (
        compare_models,
        comparison_outputs,
        default_cases,
        timing_note,
        write_comparison,
    )
    from ccrobot.bench.matched import matched_comparison, matched_outputs, write_matched

    models = list(comma_list(args.models, "--models"))
    for m in models:
        if m not in MODELS:
            raise ValueError(f"--models: unknown model {m!r} (choose from {', '.join(MODELS)})")
    cases = default_cases()
    if args.cases is not None:
        want = comma_list(args.cases, "--cases")
        cases = [c for c in cases if any(c.name == w or c.name.startswith(w + "-") for w in want)]
        if not cases:
            raise ValueError(f"--cases {args.cases!r}: matches no case (e.g. A, B-25g, C-0g-load)")
    steps = 2 if args.quick else args.steps
    if args.quick:
        cases = cases[:1]
    out = Path(args.out)
    check_output_folder(out)
    matched_models = [m for m in ("tbcm", "crm_sm") if m in models] if args.matched else []
    wanted = comparison_outputs(cases, out, not args.no_figures)
    if matched_models:
        wanted += matched_outputs(out)
    check_outputs(wanted, force=args.force)
    with Progress("compare", len(models) * len(cases), "model runs") as bar:
        runs = compare_models(models, cases, steps, progress=bar)
    paths = write_comparison(runs, out, figures=not args.no_figures, force=True)
    rates: dict = {}
    for r in runs:
        rates.setdefault(r.model, []).append(r.rate_hz)
        bad = int(np.sum(r.status != 0))
        if bad:  # reported in the tables too; not a failure of the command
            print(
                f"{r.model} {r.case.name}: {bad} of {len(r.status)} solves did not converge "
                f"(worst status {int(r.status.max())})"
            )
    for m, v in rates.items():
        print(f"{m:8s} median rate {np.median(v):9.0f} Hz (default settings)")
    print(f"rates: wall time, one thread; {timing_note(runs)}")
    print(f"wrote {paths['csv']} and {paths['markdown']}")
    if matched_models:
        with Progress("compare, matched accuracy", len(matched_models) * len(cases),
                      "model runs") as bar:
            mruns = matched_comparison(cases, matched_models, steps, quick=args.quick,
                                       progress=bar)
        mpaths = write_matched(mruns, out)
        print("matched accuracy (each model within 0.01 mm of its own reference):")
        by_case: dict = {}
        for r in mruns:
            by_case.setdefault(r.case, {})[r.model] = r
        for case, rs in by_case.items():
            parts = [
                f"{m} {r.rate_hz:8.0f} Hz err {r.error_mm:.4f} mm"
                + ("" if r.matched else " (NOT matched)")
                + (f" {r.n_failed}/{r.n_levels} not converged" if r.n_failed else "")
                for m, r in rs.items()
            ]
            ratio = ""
            if "tbcm" in rs and "crm_sm" in rs:
                ratio = f"  ratio {rs['tbcm'].rate_hz / rs['crm_sm'].rate_hz:.1f}x"
            print(f"  {case:14s} " + " | ".join(parts) + ratio)
        print(f"wrote {mpaths['csv']} and {mpaths['markdown']}")
    return 0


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
    p.add_argument(
        "--no-matched",
        dest="matched",
        action="store_false",
        help="skip the matched-accuracy comparison of tbcm and crm_sm (compare_matched.*)",
    )
    add_force(p)
    p.set_defaults(func=cmd_compare)
