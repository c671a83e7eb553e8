"""Where a ccrobot command spends its numba compile time: run the command in this process
with a listener on numba's compile events and print, per compiled function, the CPU time of
its own compile (its callees' compiles subtracted) and how many signatures it got.

    NUMBA_CACHE_DIR=$(mktemp -d) .venv/bin/python tools/compile_profile.py demo --out /tmp/d --force

Use a fresh (empty) NUMBA_CACHE_DIR: with a warm cache nothing compiles. CPU time
(``time.process_time``), so another job on the machine inflates it less than wall time.
"""

from __future__ import annotations

import atexit
import sys
import time
from collections import defaultdict

from numba.core import event

_stack: list[list] = []
_own: dict[str, float] = defaultdict(float)
_count: dict[str, int] = defaultdict(int)
_t0 = time.process_time()


class _Listener(event.Listener):
    def on_start(self, ev):
        d = ev.data["dispatcher"]
        _stack.append(
            [f"{d.py_func.__module__}.{d.py_func.__qualname__}", time.process_time(), 0.0]
        )

    def on_end(self, ev):
        name, t0, children = _stack.pop()
        dt = time.process_time() - t0
        _own[name] += dt - children
        _count[name] += 1
        if _stack:
            _stack[-1][2] += dt


def _report(top: int = 40) -> None:
    total = time.process_time() - _t0
    rows = sorted(_own.items(), key=lambda kv: -kv[1])
    print(
        f"\nprocess CPU {total:.1f} s; compiling {sum(_own.values()):.1f} s over {len(rows)} "
        f"functions, {sum(_count.values())} compiles",
        file=sys.stderr,
    )
    for name, t in rows[:top]:
        print(f"{t:7.2f} s  x{_count[name]}  {name}", file=sys.stderr)


def main() -> int:
    event.register("numba:compile", _Listener())
    atexit.register(_report)
    from ccrobot.cli import main as cli

    sys.argv = ["ccrobot", *sys.argv[1:]]
    return cli()


if __name__ == "__main__":
    sys.exit(main())
