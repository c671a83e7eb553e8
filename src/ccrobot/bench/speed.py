"""Speed benchmark of the static solver (``ccrobot bench speed``).

Every figure comes from the run that prints it. Rates are solves per second of wall time
(``time.perf_counter``), best of ``repeats`` timed rounds to reject interference from other
processes on a shared machine; ratios are taken between figures of the same process.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import time
from dataclasses import dataclass

import numba
import numpy as np

import ccrobot
from ccrobot.robot.description import N_CABLES


def workspace_tensions(n: int, seed: int = 0, pretension: float = 0.3,
                       limits: tuple[float, float] = (6.0, 3.0)) -> np.ndarray:
    """(n, 8) seeded tension sets [N]: in each antagonistic pair (C1-C5, C2-C6, C3-C7, C4-C8)
    one cable is pulled with up to ``limits[0]`` (segment A pairs) or ``limits[1]`` (segment B
    pairs), the other keeps the pretension. The default is the working range of ``dual``
    (both segments up to roughly 60 deg per plane)."""
    rng = np.random.default_rng(seed)
    t = np.full((n, N_CABLES), pretension)
    limits = (limits[0], limits[1], limits[0], limits[1])
    for pair in range(4):
        active = rng.integers(0, 2, n)  # which cable of the pair pulls
        value = rng.uniform(pretension, limits[pair], n)
        idx = np.where(active == 0, pair, pair + 4)
        t[np.arange(n), idx] = value
    return t


@dataclass(frozen=True)
class SpeedFigures:
    robot: str
    single_rate_hz: float
    loop_rate_hz: float
    batch_rate_hz: float
    batch_light_rate_hz: float
    mean_iterations: float
    converged_fraction: float
    n_cases: int


def _best_rate(fn, n_calls: int, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return n_calls / best


def measure_robot(name: str, n_single: int = 2000, n_loop: int = 10, n_batch: int = 10000,
                  repeats: int = 5, seed: int = 0) -> SpeedFigures:
    """Figures for one robot: single solves (one call per case, cold start from straight),
    the per-beam loop reference on the first ``n_loop`` cases, and one batched call."""
    robot = ccrobot.load_robot(name)
    cases = workspace_tensions(max(n_single, n_loop), seed)
    ccrobot.solve(robot, cases[0])  # compile / load the cache outside the timing
    ccrobot.solve(robot, cases[:16], parallel=True)

    def singles():
        for t in cases[:n_single]:
            ccrobot.solve(robot, t)

    def loops():
        for t in cases[:n_loop]:
            ccrobot.solve(robot, t, method="loop")

    batch = workspace_tensions(n_batch, seed + 1)

    def batched():
        ccrobot.solve(robot, batch, parallel=True)

    def batched_light():
        ccrobot.solve(robot, batch, parallel=True, full_output=False)

    single = _best_rate(singles, n_single, repeats)
    loop = _best_rate(loops, n_loop, 1)
    batch_rate = _best_rate(batched, n_batch, repeats)
    light_rate = _best_rate(batched_light, n_batch, repeats)
    res = ccrobot.solve(robot, batch, parallel=True)
    return SpeedFigures(name, single, loop, batch_rate, light_rate, float(res.iterations.mean()),
                        float(res.converged.mean()), n_batch)


def acceleration_table(name: str = "dual", n: int = 2000, seed: int = 2) -> list[str]:
    """Plain fixed-point iteration against Anderson acceleration (and load continuation) on
    seeded load cases of the working range and of a large-deflection range (segment A pairs
    up to 9.5 N, segment B pairs up to 5 N): converged fraction, mean iterations, rate."""
    robot = ccrobot.load_robot(name)
    rows = [f"| solver on {name} | load cases | converged | mean iterations (converged) "
            "| batch [1/s] |", "|---|---|---|---|---|"]
    for cases_label, limits in (("working range", (6.0, 3.0)), ("large deflection", (9.5, 5.0))):
        cases = workspace_tensions(n, seed, limits=limits)
        rows += _acceleration_rows(robot, cases, cases_label)
    return rows


def _acceleration_rows(robot, cases: np.ndarray, cases_label: str) -> list[str]:
    rows = []
    n = len(cases)
    for label, kw in (("plain iteration", dict(anderson=0, continuation=False)),
                      ("Anderson m=3", dict(anderson=3, continuation=False)),
                      ("Anderson m=3 + continuation (default)", dict())):
        ccrobot.solve(robot, cases[:16], parallel=True, **kw)
        t0 = time.perf_counter()
        res = ccrobot.solve(robot, cases, parallel=True, **kw)
        rate = n / (time.perf_counter() - t0)
        ok = res.converged
        it = float(res.iterations[ok].mean()) if ok.any() else float("nan")
        rows.append(f"| {label} | {cases_label} | {100 * ok.mean():.1f} % | {it:.1f} | "
                    f"{rate:,.0f} |")
    return rows


def first_call_seconds() -> tuple[float, float]:
    """(import seconds, first solve seconds) in a fresh Python process (compiled code taken
    from the numba cache if it is warm)."""
    code = (
        "import time; t0 = time.perf_counter(); import ccrobot; t1 = time.perf_counter();"
        "r = ccrobot.load_robot('dual'); ccrobot.solve(r, {'C1': 3.0});"
        "t2 = time.perf_counter(); print(t1 - t0, t2 - t1)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=os.environ.copy())
    a, b = out.stdout.split()
    return float(a), float(b)


def machine_description() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return (f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
            f"numba {numba.__version__}, numpy {np.__version__}")


def run_speed_benchmark(robots=("dual-linear", "dual"), quick: bool = False) -> str:
    """Run the benchmark and return its report (Markdown table)."""
    kw = dict(n_single=300, n_loop=3, n_batch=2000, repeats=1) if quick else {}
    threads = numba.get_num_threads()
    lines = [
        f"machine: {machine_description()}; numba threads for batches: {threads}",
        "",
        "| robot | single solve [1/s] | loop (NG) [1/s] | fast / loop | batch, all cores [1/s] "
        "| batch, light output [1/s] | mean iterations | converged |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name in robots:
        f = measure_robot(name, **kw)
        lines.append(
            f"| {f.robot} | {f.single_rate_hz:,.0f} | {f.loop_rate_hz:,.1f} | "
            f"{f.single_rate_hz / f.loop_rate_hz:,.0f}x | {f.batch_rate_hz:,.0f} | "
            f"{f.batch_light_rate_hz:,.0f} | {f.mean_iterations:.1f} | "
            f"{100 * f.converged_fraction:.1f} % |"
        )
    lines += [""] + acceleration_table(n=400 if quick else 2000)
    imp, first = first_call_seconds()
    lines += ["", f"fresh process: import ccrobot {imp:.2f} s, first solve {first:.3f} s "
              "(with the compiled-code cache warm)"]
    return "\n".join(lines)
