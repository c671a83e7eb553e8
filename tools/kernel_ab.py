"""Per-map cost of the batch kernel against a base revision, in one process.

The package at ``--base`` (a git revision, default ``main``) is extracted with ``git archive``
into ``.kernel_ab/<commit>/`` and renamed ``ccrobot_base`` (every ``ccrobot`` word of its
Python files rewritten), so both kernels import side by side in this process. Both solve the
same seeded working-range batch serially (``Solver.solve(..., parallel=False)``, one thread);
each round times both in CPU time of the thread (``time.thread_time``), interleaved, and the
best of ``--rounds`` is kept. Per map = the call's CPU time over its map evaluations (the
batch's summed ``iterations``), outputs and allocations included, as in ``ccrobot bench
speed``. The results are compared case by case: status codes, iteration counts, load
fractions, and the largest state difference (r and z over the beam length, theta in rad).

    python tools/kernel_ab.py --robot dual-linear --base main

Prints the machine and load average, both per-map figures, their ratio and the comparison;
exit code 1 when a status or an iteration count differs or a state differs by more than the
solver tolerance.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tarfile
import time
from io import BytesIO
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
_WORD = re.compile(r"\bccrobot\b")
_STAMP = b"\n# ccrobot_base: the base package of tools/kernel_ab.py\n"


def base_package(rev: str) -> Path:
    """Folder holding ``ccrobot_base``, the package at ``rev`` (extracted once per commit)."""
    commit = subprocess.run(
        ["git", "rev-parse", rev], cwd=ROOT, check=True, capture_output=True, text=True
    ).stdout.strip()
    dest = ROOT / ".kernel_ab" / commit
    pkg = dest / "ccrobot_base"
    init = pkg / "__init__.py"
    if not (init.is_file() and init.read_bytes().endswith(_STAMP)):
        tar = subprocess.run(
            ["git", "archive", commit, "src/ccrobot"], cwd=ROOT, check=True, capture_output=True
        ).stdout
        with tarfile.open(fileobj=BytesIO(tar)) as tf:
            for m in tf.getmembers():
                if not m.isfile():
                    continue
                rel = Path(m.name).relative_to("src/ccrobot")
                out = pkg / rel
                out.parent.mkdir(parents=True, exist_ok=True)
                data = tf.extractfile(m).read()
                if out.suffix == ".py":
                    # the stamp line keeps every module's cache key apart from ccrobot's,
                    # also for a module without the word (ccrobot keys its numba cache on
                    # module content: the two would share compiled code naming the other)
                    data = _WORD.sub("ccrobot_base", data.decode()).encode() + _STAMP
                out.write_bytes(data)
    return dest


def _per_map(solver, cases) -> tuple[float, object]:
    t0 = time.thread_time()
    res = solver.solve(cases, parallel=False)
    return time.thread_time() - t0, res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robot", default="dual-linear")
    ap.add_argument("--base", default="main", help="git revision of the base kernel")
    ap.add_argument("--cases", type=int, default=2000, help="serial batch size")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)

    sys.path.insert(0, str(base_package(args.base)))
    import ccrobot_base

    import ccrobot
    from ccrobot.bench.speed import machine_description, workspace_tensions

    cases = workspace_tensions(5 * args.cases, args.seed)[: args.cases]
    new = ccrobot.Solver(ccrobot.load_robot(args.robot))
    old = ccrobot_base.Solver(ccrobot_base.load_robot(args.robot))
    print(machine_description(), flush=True)
    for s in (old, new):  # compile / load the cache outside the timing
        s.solve(cases[:2], parallel=False)
    best = {"base": np.inf, "new": np.inf}
    for _ in range(args.rounds):
        for label, s in (("base", old), ("new", new)):
            dt, res = _per_map(s, cases)
            best[label] = min(best[label], dt)
            if label == "base":
                r_old = res
            else:
                r_new = res
    maps_old = int(r_old.iterations.sum())
    maps_new = int(r_new.iterations.sum())
    us_old = 1e6 * best["base"] / maps_old
    us_new = 1e6 * best["new"] / maps_new
    d = np.abs(r_new.state - r_old.state)
    d[..., :2] /= new.model.beam[:, 1, None]  # r and z over the (effective) beam length
    same_status = bool(np.array_equal(r_new.status, r_old.status))
    same_it = bool(np.array_equal(r_new.iterations, r_old.iterations))
    same_frac = bool(np.array_equal(r_new.load_fraction, r_old.load_fraction))
    print(f"load average at the end: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    print(
        f"{args.robot}, {args.cases} cases, best of {args.rounds} interleaved rounds, "
        "CPU time of the thread"
    )
    print(
        f"per map: base {us_old:.3f} us ({maps_old} maps), new {us_new:.3f} us "
        f"({maps_new} maps); new / base = {us_new / us_old:.3f} "
        f"({100 * (1 - us_new / us_old):.1f} % less)"
    )
    print(
        f"same status: {same_status}, same iterations: {same_it}, same load fraction: "
        f"{same_frac}, max state difference: {d.max():.3g} (tol {new.tol:g}); "
        f"tip difference {np.abs(r_new.tip_pose - r_old.tip_pose).max():.3g} m"
    )
    if not same_status:
        k = np.nonzero(r_new.status != r_old.status)[0]
        print("status differs at", k[:20].tolist())
    if not same_it:
        k = np.nonzero(r_new.iterations != r_old.iterations)[0]
        print("iterations differ at", k[:20].tolist())
    ok = same_status and same_it and d.max() <= new.tol
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
