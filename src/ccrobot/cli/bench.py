"""``ccrobot bench ...``: benchmarks that print the figures quoted in the README."""

from __future__ import annotations

import argparse
import math

from ccrobot.progress import Progress


def cmd_bench_speed(args: argparse.Namespace) -> int:
    from ccrobot.bench.speed import run_speed_benchmark
    from ccrobot.robot import load_robot

    robots = tuple(args.robot) if args.robot else ("dual-linear", "dual")
    for name in robots:  # a bad --robot fails here, before minutes of benchmarking
        load_robot(name)
    with Progress("bench speed", unit="parts") as bar:
        report = run_speed_benchmark(robots=robots, quick=args.quick, progress=bar)
    print(report)
    return 0


def cmd_bench_sensing(args: argparse.Namespace) -> int:
    from ccrobot.bench.inference import bench_inference
    from ccrobot.bench.speed import machine_description

    with Progress("bench sensing", 1, "parts") as bar:
        figures = bench_inference()
        bar(1)
    print(f"machine: {machine_description()}")
    print(f"single 8-channel sample: {figures['single_sample_latency_us']:.1f} us median, "
          f"{figures['single_sample_latency_p99_us']:.1f} us p99")
    print(f"batch: {figures['batch_throughput_samples_per_s']:,.0f} samples/s")
    return 0

def cmd_bench_runtime(args: argparse.Namespace) -> int:
    from ccrobot.runtime.benchmark import main as run_runtime_benchmark

    argv = ["--seconds", str(args.seconds), "--rt-priority", str(args.rt_priority),
            "--estimate", args.estimate]  # fmt: skip
    if args.json:
        argv += ["--json", args.json]
    return run_runtime_benchmark(argv)


def _kind(r: dict, kind: str) -> str:
    """p50 / p99 / max of one kind of update (CPU), or "none" when no update was of it."""
    if math.isnan(r[f"{kind}_p50_ms"]):
        return "none"
    return (f"p50 / p99 / max {r[f'{kind}_p50_ms']:.3f} / {r[f'{kind}_p99_ms']:.3f} / "
            f"{r[f'{kind}_max_ms']:.3f} ms CPU")


def _estimate_line(label: str, r: dict) -> str:
    return (f"{label}: {r['rate_hz']:.0f} updates/s on one core (CPU time; "
            f"{r['rate_wall_hz']:.0f} wall), p50 / p99 / max {r['p50_ms']:.3f} / "
            f"{r['p99_ms']:.3f} / {r['max_ms']:.3f} ms CPU, {r['p50_wall_ms']:.3f} / "
            f"{r['p99_wall_ms']:.3f} / {r['max_wall_ms']:.3f} ms wall; tracking updates "
            f"{_kind(r, 'tracking')}, re-acquiring updates {_kind(r, 'search')}; "
            "re-acquisition in "
            f"{100 * r['search_share']:.1f} % of the updates ({r['lost_tracks']} lost tracks, "
            f"{100 * r['searching_share']:.1f} % SEARCHING); force-only path p50 / p99 "
            f"{r['force_only_p50_us']:.1f} / {r['force_only_p99_us']:.1f} us")


def cmd_bench_estimate(args: argparse.Namespace) -> int:
    from ccrobot.bench.estimate_rate import bench_estimate
    from ccrobot.bench.speed import machine_description
    from ccrobot.twin import run_protocol

    if args.frames < 10:
        raise ValueError(f"--frames {args.frames}: must be >= 10")
    if args.repeats < 1:
        raise ValueError(f"--repeats {args.repeats}: must be >= 1")
    methods = args.method or ("weighted", "paper")
    bar = Progress("bench estimate", len(methods) + 1, "parts")
    rec = run_protocol("contact", seed=args.seed, quick=True)
    bar(1)
    print(f"machine: {machine_description()}")
    print(f"{args.frames} timed updates of the quick contact session (seed {args.seed}) after "
          f"its tare, numba on one thread, best of {args.repeats} runs")
    for k, method in enumerate(methods):
        r = bench_estimate(rec, method=method, frames=args.frames, repeats=args.repeats)
        bar(k + 2)
        print(_estimate_line(method, r))
        if "whole_grid" in r:
            w = r["whole_grid"]
            print(_estimate_line(f"{method}, whole grid in one update (former path)", w))
            print(f"{method}: bounded / former, same process: rate x{r['rate_hz'] / w['rate_hz']:.2f}"
                  f", p99 x{r['p99_ms'] / w['p99_ms']:.2f} (CPU time)")
    import os

    print("load average after: " + " ".join(f"{v:.2f}" for v in os.getloadavg()))
    bar.close()
    return 0


def cmd_bench_envelope(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ccrobot.bench.envelope import plot_strain_envelope, strain_envelope
    from ccrobot.files import check_output_folder, check_outputs
    from ccrobot.robot import load_robot

    robot = load_robot(args.robot)
    out = check_output_folder(args.out)
    png = Path(out) / "strain-envelope.png"
    check_outputs([png], force=args.force)
    out.mkdir(parents=True, exist_ok=True)
    env = strain_envelope(robot)
    plot_strain_envelope(env, png)
    print(f"{robot.name}: one segment-A cable 0-9.5 N x one segment-B cable 0-4.3 N, "
          f"{env.peak_strain.size} combinations, all converged: {bool(env.converged.all())}")
    print(f"past the {env.strain_limit * 100:g} % limit: {env.fraction_exceeding * 100:.1f} % "
          f"of the combinations, worst {env.worst * 100:.1f} %; figure {png}")
    return 0


def add_bench_parser(sub) -> None:
    """Register ``bench speed``, ``bench sensing``, ``bench runtime``, ``bench estimate`` and
    ``bench envelope``."""
    p = sub.add_parser("bench", help="benchmarks")
    bench = p.add_subparsers(dest="bench", metavar="BENCH")
    bench.required = True
    q = bench.add_parser("speed", help="static solver speed (single, loop, batch, first call)")
    q.add_argument("--robot", action="append", default=None,
                   help="robots to time (repeatable; default: dual-linear and dual)")
    q.add_argument("--quick", action="store_true", help="short run (for smoke tests)")
    q.set_defaults(func=cmd_bench_speed)
    q = bench.add_parser("sensing", help="tension-calibration inference speed")
    q.set_defaults(func=cmd_bench_sensing)
    q = bench.add_parser("runtime", help="live loop on the sim backend at 1 kHz, and replay "
                                         "as fast as possible")
    q.add_argument("--seconds", type=float, default=60.0, help="length of the sim run [s]")
    q.add_argument("--rt-priority", type=int, default=0, help="SCHED_FIFO priority (0: off)")
    q.add_argument("--json", default=None, help="also write the figures to this file")
    q.add_argument("--estimate", choices=("shape", "contact"), default="shape",
                   help="estimate stage of the loop (default shape)")
    q.set_defaults(func=cmd_bench_runtime)
    q = bench.add_parser("estimate", help="online contact estimator: update rate, p50/p99 "
                                          "latency (CPU and wall) on one core, the former "
                                          "path beside it, the force-only path")
    q.add_argument("--method", action="append", choices=("weighted", "paper"), default=None,
                   help="repeatable (default both)")
    q.add_argument("--frames", type=int, default=2000, help="timed updates (default 2000)")
    q.add_argument("--seed", type=int, default=1, help="seed of the contact session (default 1)")
    q.add_argument("--repeats", type=int, default=2,
                   help="runs of each configuration, interleaved; the best is reported "
                        "(default 2)")
    q.set_defaults(func=cmd_bench_estimate)
    q = bench.add_parser("envelope", help="peak strain over two-cable tension sets (one "
                                          "segment-A x one segment-B cable): the strain-safe "
                                          "envelope figure")
    q.add_argument("--robot", default="dual", help="robot (default dual)")
    q.add_argument("--out", default=".", help="folder for strain-envelope.png (default .)")
    q.add_argument("--force", action="store_true", help="replace an existing figure")
    q.set_defaults(func=cmd_bench_envelope)


