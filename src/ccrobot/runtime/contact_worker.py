"""The contact estimator in its own process, for the real-time loop.

One contact-estimator update costs milliseconds (4-8 ms on the development machine) against
the loop's 1 ms period; on a thread of the loop's process it holds the GIL for most of that,
and the loop waits for it (measured: latency p50 1.1 ms, p99 5.0 ms under SCHED_FIFO, and a
loop overrun with normal scheduling). :class:`ProcessWorker` runs it in a child Python
process (``python -m ccrobot.runtime.contact_worker FD``) connected by a socket pair:

* the parent sends a frame only when the child is idle (the newest one: older frames are
  dropped, or, with ``ContactFromTensions(average=True)``, sent with it for the child's
  estimator to ``observe`` before its update), and polls for results without blocking
  (``Connection.poll(0)``);
* the child builds the estimator from a picklable factory and arguments, answers each frame
  with ``(time, tension, ContactEstimate, force-only snapshot)`` (or the exception's text;
  the snapshot, ``ccrobot.estimation.force_only.ForceOnlyState``, is None for an estimator
  without ``force_only_state()``), and never runs
  SCHED_FIFO, even when the loop has it (it must not take a core from everyone). By
  default (``scheduling="nice"``) it runs with normal scheduling at niceness
  :data:`NICE`: a SCHED_FIFO loop preempts it at once, a normally scheduled one has the
  larger share but may wait up to the scheduler's slice when it wakes. ``"idle"``: Linux's
  ``SCHED_IDLE``, which any waking task preempts at once, but which runs only on CPU time
  nothing else wants: measured beside a CPU-bound process on a busy 2-core machine it made
  0.7 estimates a second (0 valid), so it is for a machine with a core to spare.

The child ends when the parent closes the connection (or dies: end of file).
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from multiprocessing.connection import Connection

__all__ = ["NICE", "SCHEDULING", "ProcessWorker", "force_state_of", "observe_all"]

#: The child's niceness: under normal scheduling the loop's process wins the CPU over it.
NICE = 10
#: The child's scheduling choices (``ProcessWorker(scheduling=...)``); the first is the default.
SCHEDULING = ("nice", "idle")


class ProcessWorker:
    """A child process that runs ``factory(*args, **kwargs).update(frame)`` on request.

    Parameters
    ----------
    factory : picklable callable
        Builds the estimator in the child (e.g. ``ccrobot.estimation.ContactEstimator``).
    args, kwargs : picklable
        Its arguments (e.g. the robot and the options).
    scheduling : {"idle", "nice"} or None
        The child's CPU policy (see the module notes; None: ``SCHEDULING[0]``, ``"nice"``).
        ``self.scheduling`` is what the child got (``"idle"`` may fall back to ``"nice"``
        where SCHED_IDLE is refused), once ready.
    """

    def __init__(self, factory, args=(), kwargs=None, *, scheduling: str | None = None):
        scheduling = SCHEDULING[0] if scheduling is None else scheduling
        if scheduling not in SCHEDULING:
            raise ValueError(
                f"ProcessWorker: scheduling = {scheduling!r}: one of {', '.join(SCHEDULING)}"
            )
        parent, child = socket.socketpair()
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "ccrobot.runtime.contact_worker", str(child.fileno())],
            pass_fds=(child.fileno(),),
            env=env,
        )
        child.close()
        self._conn = Connection(parent.detach())
        self._conn.send((factory, tuple(args), dict(kwargs or {}), scheduling))
        self.scheduling = ""
        self.ready = False
        self.busy = False
        self.error: str | None = None
        self.sent = 0
        self.received = 0

    def _drain(self):
        """Every message waiting (never blocks); returns the newest result or None."""
        newest = None
        try:
            while self._conn.poll(0):
                kind, payload = self._conn.recv()
                if kind == "ready":
                    self.ready = True
                    self.scheduling = payload or ""
                elif kind == "result":
                    self.busy = False
                    self.received += 1
                    newest = payload
                elif kind == "error":
                    self.error = payload
        except (EOFError, OSError) as e:
            self.error = self.error or f"contact estimator process ended ({type(e).__name__})"
        return newest

    def wait_ready(self, timeout: float = 120.0) -> bool:
        """Block until the child has built its estimator (or failed, or ``timeout`` s)."""
        t0 = time.monotonic()
        while not self.ready and self.error is None and time.monotonic() - t0 < timeout:
            self._drain()
            if not self.ready:
                time.sleep(0.01)
        return self.ready

    def poll(self):
        """The newest result that arrived since the last call, or None (never blocks)."""
        return self._drain()

    def submit(self, item) -> bool:
        """Send ``item`` if the child is ready and idle; False otherwise (dropped)."""
        if not self.ready or self.busy or self.error is not None:
            return False
        try:
            self._conn.send(("frame", item))
        except OSError as e:
            self.error = f"contact estimator process: {e}"
            return False
        self.busy = True
        self.sent += 1
        return True

    def reset(self) -> None:
        if self.error is None:
            try:
                self._conn.send(("reset", None))
            except OSError:
                pass

    def close(self) -> None:
        """End the child (idempotent): asked first, killed when it has not ended within 5 s.
        A child at ``SCHED_IDLE`` on a busy machine gets no CPU time to end in, not even
        to die of SIGKILL (measured beside four CPU-bound processes on the 2-core machine:
        not gone 5 s after the kill); it is put back to normal scheduling before the kill."""
        if self._proc is None:
            return
        try:
            self._conn.send(None)
        except OSError:
            pass
        try:
            self._proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            try:
                os.sched_setscheduler(self._proc.pid, os.SCHED_OTHER, os.sched_param(0))
            except (AttributeError, OSError):
                pass
            self._proc.kill()
            self._proc.wait()
        self._conn.close()
        self._proc = None


def _set_scheduling(policy: str) -> str:
    """This process beside the loop: ``SCHED_IDLE`` (``"idle"``) or normal scheduling at
    niceness :data:`NICE`; never SCHED_FIFO. Returns what it got."""
    got = "nice"
    try:  # best effort: normal scheduling first (never the loop's SCHED_FIFO)
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (AttributeError, OSError):
        pass
    try:
        os.nice(NICE)
    except (AttributeError, OSError):
        pass
    if policy == "idle":
        try:
            os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
            got = "idle"
        except (AttributeError, OSError):
            pass
    return got


def force_state_of(est):
    """The estimator's force-only snapshot after an update (``force_only_state()``: the
    parent runs the force-only path on the frames in between), None when it has none."""
    snap = getattr(est, "force_only_state", None)
    if not callable(snap):
        return None
    try:
        return snap()
    except Exception:  # noqa: BLE001 - no snapshot: the parent publishes full updates only
        return None


def observe_all(est, frames) -> None:
    """Each of ``frames`` into the estimator's ``observe`` (when it has one), in order; a
    frame it refuses is left out (its next update decides)."""
    observe = getattr(est, "observe", None)
    if not callable(observe):
        return
    for fr in frames:
        try:
            observe(fr)
        except Exception:  # noqa: BLE001 - the worker must go on
            pass


def _serve(fd: int) -> None:
    conn = Connection(fd)
    try:
        factory, args, kwargs, policy = conn.recv()
        est = factory(*args, **kwargs)
    except Exception as e:  # noqa: BLE001 - reported to the parent
        conn.send(("error", f"building the contact estimator: {type(e).__name__}: {e}"))
        return
    # after the build (a compile at normal priority), then beside the loop
    conn.send(("ready", _set_scheduling(policy)))
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        kind, payload = msg
        if kind == "reset":
            est.reset()
            continue
        t, tension, frame, *between = payload
        # the readings the parent could not send while this process was busy, averaged
        # beside the frame (``ContactFromTensions(average=True)``)
        observe_all(est, between[0] if between else ())
        try:
            ce = est.update(frame)
        except Exception as e:  # noqa: BLE001 - the interface rules it out; the loop goes on
            ce = RuntimeError(f"{type(e).__name__}: {e}")
        conn.send(("result", (t, tension, ce, force_state_of(est))))


if __name__ == "__main__":  # pragma: no cover - the child process
    _serve(int(sys.argv[1]))
