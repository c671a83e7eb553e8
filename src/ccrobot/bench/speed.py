"""Speed benchmark of the static solver (``ccrobot bench speed``).

Every figure comes from the run that prints it. Rows that run in one thread (single solves,
the loop reference, a serial batch, the per-call overhead) are timed in CPU time of this
thread (``time.thread_time``), which other processes on a shared machine do not inflate;
the batch rows over all cores in wall time (``time.perf_counter``). Each is the best of
``repeats`` timed rounds (or the median over interleaved rounds where so named); ratios are
taken between figures of the same process. The report names the CPU model and the load
average it ran under.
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
    single_rate_hz: float         # one thread, CPU time
    loop_rate_hz: float           # one thread, CPU time
    batch_rate_hz: float          # all cores, wall time
    batch_light_rate_hz: float    # all cores, wall time
    mean_iterations: float
    converged_fraction: float
    n_cases: int
    serial_rate_hz: float = float("nan")  # the batch in one call, one thread, CPU time
    per_map_us: float = float("nan")      # that call's CPU time per map evaluation


def _best_rate(fn, n_calls: int, repeats: int, clock=time.perf_counter) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = clock()
        fn()
        best = min(best, clock() - t0)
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

    solver = ccrobot.Solver(robot)
    serial_cases = batch[:max(1, n_batch // 5)]

    def serial():
        solver.solve(serial_cases, parallel=False)

    cpu = time.thread_time
    single = _best_rate(singles, n_single, repeats, cpu)
    loop = _best_rate(loops, n_loop, 1, cpu)
    serial_rate = _best_rate(serial, len(serial_cases), repeats, cpu)
    batch_rate = _best_rate(batched, n_batch, repeats)
    light_rate = _best_rate(batched_light, n_batch, repeats)
    res = ccrobot.solve(robot, batch, parallel=True)
    maps = float(solver.solve(serial_cases, parallel=False).iterations.mean())
    return SpeedFigures(name, single, loop, batch_rate, light_rate, float(res.iterations.mean()),
                        float(res.converged.mean()), n_batch, serial_rate,
                        1e6 / (serial_rate * maps))


@dataclass(frozen=True)
class SolverFigures:
    """Figures of the reusable forward model (``ccrobot.Solver``) on one robot."""

    robot: str
    n_contacts: int
    contact_singles_s: float      # n_contacts single Solver.solve calls, one contact each
    contact_singles_built_s: float  # the same, each call building its Contact
    contact_batch_built_s: float  # the one call (default) building its one array Contact
    contact_batch_s: float        # the same n_contacts cases in one call (default: parallel)
    contact_batch_serial_s: float  # the same one call, serial
    overhead_plain_us: float      # median Solver.solve - kernel-only time, no external load
    overhead_contact_us: float    # the same with one contact
    overhead_solve_us: float      # median ccrobot.solve - kernel-only time, no external load
    kernel_plain_us: float        # median kernel-only time of that element
    warm_contact_us: float        # median Solver.solve with a contact, x0 = the last result
    warm_contact_iterations: float  # its mean iterations


def _median_us(fn, n: int, clock=time.thread_time) -> float:
    times = np.empty(n)
    for k in range(n):
        t0 = clock()
        fn()
        times[k] = clock() - t0
    return float(np.median(times)) * 1e6


def single_call_overhead(name: str = "dual-linear", rounds: int = 20,
                         calls: int = 100) -> tuple[float, float]:
    """(kernel [us], Solver.solve [us]): median CPU time of a warm single solve through a
    ``Solver`` and of its compiled kernel alone on the same element (prebuilt buffers), over
    ``rounds`` interleaved rounds of ``calls`` calls each."""
    solver = ccrobot.Solver(ccrobot.load_robot(name))
    t = np.zeros(N_CABLES)
    t[0], t[1] = 2.5, 0.8
    solver.solve(t)
    kernel = solver.kernel_call(t)
    kern, full = [], []
    for _ in range(rounds):
        kern.append(_median_us(kernel, calls))
        full.append(_median_us(lambda: solver.solve(t), calls))
    return float(np.median(kern)), float(np.median(full))


def measure_solver(name: str = "dual", n_contacts: int = 40, n_calls: int = 2000,
                   repeats: int = 5) -> SolverFigures:
    """Batch-contact speed-up and per-call Python overhead of a warm ``ccrobot.Solver``.

    Contacts: ``n_contacts`` candidate points (arc length spread over the robot, angle and
    force varying) under one tension set, as single calls and as one call (CPU time where
    one thread runs, wall time for the parallel call). Overhead: the median CPU time of a
    warm single solve through the Solver, minus the median time of the compiled entry point
    alone on the same element with prebuilt buffers (interleaved rounds).
    """
    robot = ccrobot.load_robot(name)
    solver = ccrobot.Solver(robot)
    t = np.zeros(N_CABLES)
    t[0], t[1] = 2.5, 0.8
    s = np.linspace(0.05, 0.95, n_contacts) * robot.length
    theta = np.linspace(-np.pi, np.pi, n_contacts)
    force = np.zeros((n_contacts, 3))
    force[:, 1] = 0.05
    contacts = [ccrobot.Contact(force[k], s=float(s[k]), theta=float(theta[k]))
                for k in range(n_contacts)]
    batch_contact = ccrobot.Contact(force, s=s, theta=theta)
    solver.solve(t, contacts=contacts[0])  # compile / load the cache outside the timing
    solver.solve(t, contacts=batch_contact)
    solver.solve(t, contacts=batch_contact, parallel=False)

    def singles():
        for c in contacts:
            solver.solve(t, contacts=c)

    def timed(fn, clock=time.thread_time):  # one thread: CPU time; parallel: wall time
        return n_contacts / _best_rate(fn, n_contacts, repeats, clock)

    def singles_built():
        for k in range(n_contacts):
            solver.solve(t, contacts=ccrobot.Contact(force[k], s=float(s[k]),
                                                     theta=float(theta[k])))

    singles_s = timed(singles)
    singles_built_s = timed(singles_built)
    batch_built_s = timed(lambda: solver.solve(t, contacts=ccrobot.Contact(force, s=s,
                                                                           theta=theta)),
                          time.perf_counter)
    batch_s = timed(lambda: solver.solve(t, contacts=batch_contact), time.perf_counter)
    serial_s = timed(lambda: solver.solve(t, contacts=batch_contact, parallel=False))

    # kernel-only: the compiled entry point on prebuilt buffers of the same element
    kernel = solver.kernel_call(t)
    kernel_c = solver.kernel_call(t, contacts=contacts[0])

    ccrobot.solve(robot, t)
    rounds = max(1, n_calls // 100)
    kern, kern_c, plain, with_c, conv = [], [], [], [], []
    for _ in range(rounds):  # interleaved medians
        kern.append(_median_us(kernel, 100))
        plain.append(_median_us(lambda: solver.solve(t), 100))
        kern_c.append(_median_us(kernel_c, 100))
        with_c.append(_median_us(lambda: solver.solve(t, contacts=contacts[0]), 100))
        conv.append(_median_us(lambda: ccrobot.solve(robot, t), 100))
    k, kc = float(np.median(kern)), float(np.median(kern_c))
    warm_us, warm_it = warm_contact_solve(solver, t, n_calls)
    return SolverFigures(name, n_contacts, singles_s, singles_built_s, batch_built_s, batch_s,
                         serial_s,
                         float(np.median(plain)) - k, float(np.median(with_c)) - kc,
                         float(np.median(conv)) - k, k, warm_us, warm_it)


def warm_contact_solve(solver, tensions: np.ndarray, n_calls: int = 2000,
                       seed: int = 0) -> tuple[float, float]:
    """(median CPU time [us], mean iterations) of a warm-started contact solve through a
    ``Solver``: a tracking sequence of ``n_calls`` contacts (a seeded random walk of the
    contact force, about 2 mN per step, 0 .. 0.3 N, at an arc length and angle that drift
    along the robot), each solved with ``x0`` = the previous result, the way an estimator
    refines its candidate; the Contacts are built before the timing."""
    rng = np.random.default_rng(seed)
    length = solver.robot.length
    s = length * (0.5 + 0.4 * np.sin(np.linspace(0.0, 2.0 * np.pi, n_calls)))
    theta = np.linspace(-np.pi, np.pi, n_calls)
    force = np.clip(0.1 + np.cumsum(rng.normal(0.0, 0.002, (n_calls, 3)), axis=0), -0.3, 0.3)
    contacts = [ccrobot.Contact(force[k], s=float(s[k]), theta=float(theta[k]))
                for k in range(n_calls)]
    prev = solver.solve(tensions, contacts=contacts[0])
    times = np.empty(n_calls)
    iterations = np.empty(n_calls)
    for k, c in enumerate(contacts):
        t0 = time.thread_time()
        prev = solver.solve(tensions, contacts=c, x0=prev)
        times[k] = time.thread_time() - t0
        iterations[k] = prev.iterations
    return float(np.median(times)) * 1e6, float(iterations.mean())


def solver_lines(f: SolverFigures) -> list[str]:
    """Markdown lines of the Solver figures, the single-call path beside the batched one."""
    return [
        f"| Solver on {f.robot} | {f.n_contacts} single calls, CPU [ms] | one call, default "
        "(parallel), wall [ms] | speed-up | one call, serial, CPU [ms] | speed-up |",
        "|---|---|---|---|---|---|",
        f"| {f.n_contacts} candidate contact points | {1e3 * f.contact_singles_s:.2f} | "
        f"{1e3 * f.contact_batch_s:.2f} | {f.contact_singles_s / f.contact_batch_s:.2f}x | "
        f"{1e3 * f.contact_batch_serial_s:.2f} | "
        f"{f.contact_singles_s / f.contact_batch_serial_s:.2f}x |",
        f"| the same, each call building its Contact | {1e3 * f.contact_singles_built_s:.2f} | "
        f"{1e3 * f.contact_batch_built_s:.2f} | "
        f"{f.contact_singles_built_s / f.contact_batch_built_s:.2f}x | | |",
        "",
        f"per-call Python overhead of a warm single solve on {f.robot} (median CPU time less "
        f"the compiled kernel's {f.kernel_plain_us:.1f} us on the same element): "
        f"Solver.solve {f.overhead_plain_us:.1f} us, with a contact "
        f"{f.overhead_contact_us:.1f} us; ccrobot.solve {f.overhead_solve_us:.1f} us",
        "",
        f"warm-started contact solve through a Solver on {f.robot} (x0 = the previous result "
        f"along a tracking sequence, median CPU time): {f.warm_contact_us:.1f} us, "
        f"{f.warm_contact_iterations:.1f} iterations",
    ]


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
    """(import, first solve) [s of CPU time] in a fresh Python process (compiled code taken
    from the numba cache if it is warm)."""
    code = (
        "import time; t0 = time.process_time(); import ccrobot; t1 = time.process_time();"
        "r = ccrobot.load_robot('dual'); ccrobot.solve(r, {'C1': 3.0});"
        "t2 = time.process_time(); print(t1 - t0, t2 - t1)"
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
    try:
        load = "load average " + " ".join(f"{v:.2f}" for v in os.getloadavg())
    except OSError:
        load = "load average unknown"
    return (f"{cpu}, {os.cpu_count()} cores, {load}, Python {platform.python_version()}, "
            f"numba {numba.__version__}, numpy {np.__version__}")


def run_speed_benchmark(robots=("dual-linear", "dual"), quick: bool = False, progress=None) -> str:
    """Run the benchmark and return its report (Markdown table); ``progress(done, total)``
    after each of its parts (each robot, the Solver, the acceleration table, a fresh process)."""
    kw = dict(n_single=300, n_loop=3, n_batch=2000, repeats=1) if quick else {}
    total = len(robots) + 3
    say = progress or (lambda done, total: None)
    threads = numba.get_num_threads()
    lines = [
        f"machine: {machine_description()}; numba threads for batches: {threads}",
        "",
        "one thread: CPU time of this thread, best of several rounds; all cores: wall time",
        "",
        "| robot | single solve, one thread [1/s] | loop (NG), one thread [1/s] | fast / loop "
        "| batch, one thread [1/s] | per map, one thread [us] | batch, all cores [1/s] "
        "| batch, light output [1/s] | mean iterations | converged |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for k, name in enumerate(robots):
        f = measure_robot(name, **kw)
        say(k + 1, total)
        lines.append(
            f"| {f.robot} | {f.single_rate_hz:,.0f} | {f.loop_rate_hz:,.1f} | "
            f"{f.single_rate_hz / f.loop_rate_hz:,.0f}x | {f.serial_rate_hz:,.0f} | "
            f"{f.per_map_us:.2f} | {f.batch_rate_hz:,.0f} | "
            f"{f.batch_light_rate_hz:,.0f} | {f.mean_iterations:.1f} | "
            f"{100 * f.converged_fraction:.1f} % |"
        )
    kern, full = single_call_overhead(rounds=5 if quick else 20)
    lines += ["", "| warm single solve on dual-linear, one thread (median CPU time) | kernel "
              "call [us] | Solver.solve [us] | Python around the kernel [us] |",
              "|---|---|---|---|",
              f"| {{'C1': 2.5, 'C2': 0.8}} | {kern:.1f} | {full:.1f} | {full - kern:.1f} |"]
    lines += [""] + solver_lines(measure_solver(n_calls=500 if quick else 2000,
                                                repeats=1 if quick else 5))
    say(len(robots) + 1, total)
    lines += [""] + acceleration_table(n=400 if quick else 2000)
    say(len(robots) + 2, total)
    imp, first = first_call_seconds()
    say(total, total)
    lines += ["", f"fresh process (CPU time): import ccrobot {imp:.2f} s, first solve "
              f"{first:.3f} s (with the compiled-code cache warm)"]
    return "\n".join(lines)
