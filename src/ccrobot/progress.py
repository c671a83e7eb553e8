"""Progress and notices of long commands, on stderr: a line with the estimated time left,
nothing (``quiet``), or one JSON object per line (``json``); docs/cli.md.

Library functions that take long accept ``progress``, a callable ``progress(done, total)``
(``total`` may be None: unknown); a :class:`Progress` is one. The CLI picks the mode once
(:func:`configure`, from ``--quiet`` / ``--json``); the library never prints on its own.

>>> import io, json
>>> out = io.StringIO()
>>> configure("json", stream=out)
>>> with Progress("demo", total=2, unit="cases", clock=iter([0.0, 1.0, 3.0, 4.0]).__next__) as p:
...     p(1, 2)
...     p(2, 2)
>>> [json.loads(line)["event"] for line in out.getvalue().splitlines()]
['progress', 'progress', 'done']
>>> json.loads(out.getvalue().splitlines()[0])["eta_s"]
1.0
>>> configure("text")
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Callable
from typing import IO, Any

__all__ = ["MODES", "Progress", "configure", "eta_s", "format_seconds", "mode", "notice", "phase"]

MODES = ("text", "quiet", "json")
#: Shortest time between two progress lines [s]: on a terminal (redrawn in place), elsewhere.
TTY_INTERVAL_S = 0.2
LOG_INTERVAL_S = 10.0
JSON_INTERVAL_S = 1.0

_state: dict[str, Any] = {"mode": "text", "stream": None, "compiling": False}


def configure(mode_: str = "text", stream: IO[str] | None = None) -> None:
    """Set the mode (``"text"``, ``"quiet"``, ``"json"``) and the stream (default stderr)."""
    if mode_ not in MODES:
        raise ValueError(f"progress mode {mode_!r}: must be one of {', '.join(MODES)}")
    _state["mode"], _state["stream"], _state["compiling"] = mode_, stream, False


def mode() -> str:
    """The current mode (:func:`configure`)."""
    return _state["mode"]


def _stream() -> IO[str]:
    return _state["stream"] if _state["stream"] is not None else sys.stderr


def _emit_json(obj: dict) -> None:
    print(json.dumps(obj), file=_stream(), flush=True)


def notice(message: str, kind: str = "info") -> None:
    """A one-off note for the user (``ccrobot: <message>``), not an error or a warning. A
    ``kind="compile"`` notice also tells every :class:`Progress` not to estimate the time
    left from its first item alone (that item pays for the compile)."""
    if kind == "compile":
        _state["compiling"] = True
    if _state["mode"] == "quiet":
        return
    if _state["mode"] == "json":
        _emit_json({"event": "notice", "message": message, "kind": kind})
    else:
        print(f"ccrobot: {message}", file=_stream(), flush=True)


def phase(progress, label: str, total: int | None = None, unit: str | None = None) -> None:
    """Start a phase on ``progress`` if it is a :class:`Progress` (any other callable, or
    None, is left alone): for library functions whose work has stages."""
    if isinstance(progress, Progress):
        progress.phase(label, total, unit)


def eta_s(done: float, total: float | None, elapsed: float) -> float | None:
    """Seconds left at the rate so far; None before the first item or without a total.

    >>> eta_s(3, 12, 30.0)
    90.0
    >>> eta_s(0, 12, 5.0) is None, eta_s(3, None, 5.0) is None
    (True, True)
    """
    if total is None or done <= 0 or elapsed < 0:
        return None
    return max(0.0, elapsed * (total - done) / done)


def format_seconds(s: float) -> str:
    """``"42 s"``, ``"3 min 05 s"``, ``"1 h 02 min"``.

    >>> format_seconds(41.6), format_seconds(185), format_seconds(3725)
    ('42 s', '3 min 05 s', '1 h 02 min')
    """
    s = int(round(s))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {(s % 3600) // 60:02d} min"


class Progress:
    """Progress of one task: call it as ``progress(done, total)`` (or :meth:`update`);
    :meth:`close` (or leaving a ``with`` block) prints the final line.

    Parameters
    ----------
    task : str
        What is being done (``"compare"``, ``"table2 A-0g"``).
    total : int, optional
        Number of items, if known (a later call may give it).
    unit : str
        What an item is, plural (``"cases"``, ``"frames"``).
    clock : callable, optional
        Seconds, monotonic (default ``time.monotonic``; tests pass their own).
    """

    def __init__(
        self,
        task: str,
        total: int | None = None,
        unit: str = "items",
        *,
        clock: Callable[[], float] | None = None,
    ) -> None:
        self.task, self.total, self.unit = task, total, unit
        self.done = 0
        self._clock = clock or time.monotonic
        self._t0 = self._clock()
        self._last = -math.inf
        self._closed = False
        self._drawn = False
        self._phase: str | None = None
        self._t_phase = self._t0
        self._first: tuple[int, float] | None = None  # (done, time) of the first report

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(ok=exc_type is None)

    def __call__(self, done: int, total: int | None = None) -> None:
        if total is not None:
            self.total = int(total)
        self.done = int(done)
        now = self._clock()
        if self._first is None and self.done > 0:
            self._first = (self.done, now)
        m = _state["mode"]
        if m == "quiet":
            return
        tty = m == "text" and getattr(_stream(), "isatty", lambda: False)()
        interval = JSON_INTERVAL_S if m == "json" else TTY_INTERVAL_S if tty else LOG_INTERVAL_S
        finished = self.total is not None and self.done >= self.total
        if now - self._last < interval and not finished:
            return
        self._last = now
        self._print(now, tty, final=False)

    def update(self, n: int = 1) -> None:
        """``n`` more items done."""
        self(self.done + n)

    def phase(self, label: str, total: int | None = None, unit: str | None = None) -> None:
        """Start a new phase of the task (shown as ``task (label)``): the count, the total and
        the clock of the estimate restart; the elapsed time is the whole task's."""
        self._phase, self.done, self.total = label, 0, total
        self.unit = unit or self.unit
        self._t_phase = self._clock()
        self._first = None
        self._last = -math.inf

    def _fields(self, now: float) -> dict:
        elapsed = now - self._t0
        # once past the first item, the rate since it: the first often carries a one-off
        # cost (compiling the kernels) that the others do not
        if self._first is not None and self.done > self._first[0]:
            d0, t_first = self._first
            rest = None if self.total is None else self.total - d0
            eta = eta_s(self.done - d0, rest, now - t_first)
        elif _state["compiling"]:
            eta = None  # the first item compiled the kernels: its time says nothing of the rest
        else:
            eta = eta_s(self.done, self.total, now - self._t_phase)
        return {
            "task": self.task,
            "phase": self._phase,
            "done": self.done,
            "total": self.total,
            "unit": self.unit,
            "elapsed_s": round(elapsed, 3),
            "eta_s": None if eta is None else round(eta, 3),
        }

    def _print(self, now: float, tty: bool, final: bool) -> None:
        f = self._fields(now)
        if _state["mode"] == "json":
            if final:
                f.pop("eta_s")
            _emit_json({"event": "done" if final else "progress", **f})
            return
        of = f"/{f['total']}" if f["total"] is not None else ""
        name = self.task if self._phase is None or final else f"{self.task} ({self._phase})"
        line = f"{name}: {f['done']}{of} {self.unit}, {format_seconds(f['elapsed_s'])}"
        if final:
            line = f"{self.task}: done in {format_seconds(f['elapsed_s'])}"
        if not final and f["eta_s"] is not None and f["done"] < (f["total"] or 0):
            line += f", about {format_seconds(f['eta_s'])} left"
        if tty:
            print(f"\r{line:<79}", end="\n" if final else "", file=_stream(), flush=True)
            self._drawn = not final
        else:
            print(line, file=_stream(), flush=True)

    def close(self, ok: bool = True) -> None:
        """The final line (once); nothing when quiet, and only a newline after a failure."""
        if self._closed:
            return
        self._closed = True
        m = _state["mode"]
        if m == "quiet":
            return
        tty = m == "text" and getattr(_stream(), "isatty", lambda: False)()
        if ok:
            self._print(self._clock(), tty, final=True)
        elif self._drawn:
            print(file=_stream(), flush=True)
