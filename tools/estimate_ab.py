"""The weighted update's CPU time against a base revision, paired, in one process.

The package at ``--base`` is extracted as ``ccrobot_base`` (:func:`kernel_ab.base_package`);
both estimators (``estimator_for_session``) step through the quick ``contact`` session of
``--seed`` (each package simulates its own, the same frames) in blocks of 50 updates after the
tare, alternating which goes first, so that both see the machine's load alike; each update
timed in CPU time of the thread (``time.thread_time``). A warm-up pass compares the estimates
field by field (bit for bit) and is not timed; then ``--passes`` passes, each with fresh
estimators: rate (updates / CPU second), p50, p99, the tracking and the re-acquiring updates'
p50, both sides, and the ratios.

    python tools/estimate_ab.py --base 44b2e25 --passes 3

The interleaving shares the caches between the two estimators, so the absolute rates are
below ``ccrobot bench estimate``'s (one estimator alone); the ratio is the figure.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from kernel_ab import base_package  # noqa: E402

FIELDS = ("force", "force_std", "s", "s_low", "s_high", "theta", "contact", "observable",
          "T_base_tip", "status", "valid", "residual_force", "force_cov")  # fmt: skip
BLOCK = 50


def _after_tare(est, rec):
    for f in rec.frames(clock="ft"):
        if not est.tared:
            est.update(f)
            continue
        yield f


def _compare(outs) -> tuple[bool, float]:
    same, worst = True, 0.0
    for x, y in zip(*outs, strict=True):
        for k in FIELDS:
            u, v = np.asarray(getattr(x, k), float), np.asarray(getattr(y, k), float)
            if not np.array_equal(u, v, equal_nan=True):
                same = False
                d = np.abs(u - v)
                d = d[np.isfinite(d)]
                worst = max(worst, float(d.max()) if d.size else np.inf)
    return same, worst


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", default="main", help="git revision of the base estimator")
    ap.add_argument("--passes", type=int, default=3)
    ap.add_argument("--frames", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    sys.path.insert(0, str(base_package(args.base)))
    import numba
    from ccrobot_base.bench.perception import estimator_for_session as base_est
    from ccrobot_base.twin import run_protocol as base_run

    from ccrobot.bench.perception import estimator_for_session as new_est
    from ccrobot.twin import run_protocol as new_run

    numba.set_num_threads(1)
    rec = {"base": base_run("contact", seed=args.seed, quick=True),
           "new": new_run("contact", seed=args.seed, quick=True)}  # fmt: skip
    make = {"base": base_est, "new": new_est}
    print(f"base {args.base}; load average {os.getloadavg()[0]:.2f}", flush=True)
    ratios, p99s, ok = [], [], True
    for p in range(args.passes + 1):
        est = {k: make[k](rec[k], "weighted") for k in ("base", "new")}
        gen = {k: _after_tare(est[k], rec[k]) for k in est}
        cpu = {k: [] for k in est}
        searched = {k: [] for k in est}
        outs = {k: [] for k in est}
        for b in range(args.frames // BLOCK):
            names = ["base", "new"] if (b + p) % 2 == 0 else ["new", "base"]
            for k in names:
                e = est[k]
                for _ in range(BLOCK):
                    f = next(gen[k])
                    n0 = e.search_updates
                    c0 = time.thread_time()
                    out = e.update(f)
                    cpu[k].append(time.thread_time() - c0)
                    searched[k].append(e.search_updates > n0)
                    if p == 0:
                        outs[k].append(out)
        if p == 0:
            same, worst = _compare((outs["base"], outs["new"]))
            ok = same
            print(f"estimates bit for bit the same: {same} (largest difference {worst:.3g})")
            continue
        row = []
        for k in ("base", "new"):
            t = np.array(cpu[k]) * 1e3
            s = np.array(searched[k])
            r = t.size / t.sum() * 1e3
            row.append((r, np.percentile(t, 99)))
            print(f"pass {p} {k:4s}: {r:6.0f} updates/s, p50 / p99 {np.median(t):.3f} / "
                  f"{np.percentile(t, 99):.3f} ms, tracking p50 {np.median(t[~s]):.3f}, "
                  f"re-acquiring p50 {np.median(t[s]):.3f} ms", flush=True)
        ratios.append(row[1][0] / row[0][0])
        p99s.append(row[1][1] / row[0][1])
    print(f"new / base: rate x{np.median(ratios):.3f} ({min(ratios):.3f}-{max(ratios):.3f}), "
          f"p99 x{np.median(p99s):.3f} ({min(p99s):.3f}-{max(p99s):.3f}); load average "
          f"{os.getloadavg()[0]:.2f}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
