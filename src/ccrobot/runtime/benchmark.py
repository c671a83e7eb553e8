"""Runtime benchmark: the live loop's rate and latency on this machine.

``python -m ccrobot.runtime.benchmark [--seconds 60] [--rt-priority 10]`` runs

1. the ``sim`` backend in real time (1 kHz) with the shape estimate for ``--seconds``
   (target: >= 1 kHz sustained, p99 latency <= 2 ms), and
2. ``replay`` of that run's log as fast as possible (target: >= 5x real time),

and prints one line per run plus the machine and its load. Timings depend on the load of
the machine: the load average before and after each run is printed with it.

(It lives in ``runtime/``, not ``bench/``: the layer contract keeps ``bench`` and ``runtime``
independent; ``ccrobot bench runtime`` in ``cli/bench.py`` would call :func:`main`.)
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

from ccrobot.files import write_text

__all__ = ["bench_runtime", "main"]


def _load() -> str:
    try:
        one, five, fifteen = os.getloadavg()
        return f"load average {one:.2f} {five:.2f} {fifteen:.2f}"
    except OSError:  # pragma: no cover
        return "load average unknown"


def bench_runtime(seconds: float = 60.0, rt_priority: int = 0, workdir=None,
                  estimate: str = "shape") -> dict:  # fmt: skip
    """Run the two measurements; returns ``{"sim": stats, "replay": stats, ...}`` (dicts)."""
    from ccrobot.runtime.session import RunOptions, run_session

    work = Path(workdir or tempfile.mkdtemp(prefix="ccrobot-bench-runtime-"))
    log = work / "sim.h5"
    out = {"machine": _machine(), "load_before_sim": _load()}
    sim = run_session(RunOptions(backend="sim", realtime=True, duration_s=seconds, log=str(log),
                                 rt_priority=rt_priority, estimate=estimate))  # fmt: skip
    out["sim"] = sim.as_dict()
    out["load_before_replay"] = _load()
    rep = run_session(RunOptions(backend="replay", replay_file=str(log), rt_priority=rt_priority,
                                 estimate=estimate))  # fmt: skip
    out["replay"] = rep.as_dict()
    out["load_after"] = _load()
    return out


def _machine() -> str:
    import platform

    import numpy

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if "model name" in line)
    except (OSError, StopIteration):
        pass
    return (
        f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"numpy {numpy.__version__}"
    )


def _line(name: str, d: dict) -> str:
    return (
        f"{name}: {d['frames']} frames, {d['rate_hz']:.0f} Hz ({d['x_real_time']:.2f}x real "
        f"time), latency p50 {d['latency_p50_ms']:.3f} / p99 {d['latency_p99_ms']:.3f} / max "
        f"{d['latency_max_ms']:.2f} ms, processing p99 {d['processing_p99_ms']:.3f} ms, "
        f"deadline misses {d['deadline_misses']}, dropped {d['frames_dropped']}, "
        f"safe state {[e['reason'] for e in d['safe_state_events']] or 'none'}"
    )


def _stages(d: dict) -> str:
    return ", ".join(
        f"{name} {v['p50']:.3f}/{v['p99']:.3f}" for name, v in d.get("stages_ms", {}).items()
    )


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m ccrobot.runtime.benchmark", description=__doc__)
    p.add_argument("--seconds", type=float, default=60.0, help="length of the sim run, s")
    p.add_argument("--rt-priority", type=int, default=0, help="SCHED_FIFO priority (0: off)")
    p.add_argument("--json", default=None, help="also write the figures here")
    p.add_argument("--estimate", choices=("shape", "contact"), default="shape",
                   help="estimate stage (default shape; contact: the contact estimator, on "
                        "its own thread in the real-time run, inline in the replay)")  # fmt: skip
    args = p.parse_args(argv)
    r = bench_runtime(args.seconds, args.rt_priority, estimate=args.estimate)
    print(f"machine: {r['machine']}; scheduling: priority {args.rt_priority or 'normal'}")
    print(f"sim (1 kHz real time, {args.estimate} estimate), {r['load_before_sim']}:")
    print("  " + _line("sim", r["sim"]))
    print("  stages p50/p99 ms: " + _stages(r["sim"]))
    print(f"  gc: {r['sim']['gc_collections']} young collections, longest "
          f"{r['sim']['gc_max_ms']:.3f} ms")  # fmt: skip
    print(f"replay (as fast as possible), {r['load_before_replay']}:")
    print("  " + _line("replay", r["replay"]))
    if args.json:
        write_text(args.json, json.dumps(r, indent=2) + "\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
