"""The fake contact estimators of the worker tests, in a module of their own: a child process
(``ProcessWorker``) unpickles its factory by reference and so imports this module, which
imports no more than the fakes need (numpy, ccrobot.estimation's result types)."""

from __future__ import annotations

import math
import threading
import time as _time

import numpy as np

from ccrobot.estimation import ContactEstimate
from ccrobot.frames import Frame


class FakeContactEstimator:
    """The interface of ccrobot.estimation.ContactEstimator, with made-up physics: the force
    along x is 0.1 x (T_C1 - T_C5) [N], a contact when it exceeds 0.05 N, at s = 20 +- 2 mm."""

    def __init__(self, robot=None, *, method="weighted", **options):
        self.frames: list[Frame] = []
        self.resets = 0
        self.options = options

    def reset(self):
        self.resets += 1

    def update(self, frame: Frame) -> ContactEstimate:
        self.frames.append(frame)
        t = frame.tension
        T = np.eye(4)
        if t is None or not np.all(np.isfinite(t)):
            nan3 = np.full(3, np.nan)
            return ContactEstimate(frame.time, nan3, nan3, math.nan, math.nan, math.nan,
                                       math.nan, False, False, T, 3, False,
                                       "flagged tensions")  # fmt: skip
        fx = 0.1 * (t[0] - t[4])
        contact = abs(fx) > 0.05
        s = 0.020 if contact else math.nan
        T[0, 3] = 1e-3 * fx
        return ContactEstimate(
            frame.time, np.array([fx, 0.0, 0.0]), np.full(3, 0.01), s, s - 0.002, s + 0.002, 0.5,
            contact, True, T, 0, True, "",
        )  # fmt: skip


class SlowFake(FakeContactEstimator):
    """5 ms per update (picklable by reference: the child process imports this module)."""

    def update(self, frame):
        import time as _time

        _time.sleep(0.005)
        return super().update(frame)


class BrokenFactory:
    def __init__(self, *a, **k):
        raise ValueError("no robot file")


_GAIN = np.zeros((3, 6))
_GAIN[0, 0], _GAIN[1, 1], _GAIN[2, 2] = 2.0, 3.0, 4.0  # the force-only gain of the fakes


class SlowForceFake(SlowFake):
    """SlowFake with a force-only snapshot: F = diag(2, 3, 4) @ the wrench's force (no bias,
    no cables), a contact when |F0| > 1 mN (picklable by reference)."""

    def force_only_state(self):
        from ccrobot.estimation.force_only import ForceOnlyState

        return ForceOnlyState(np.eye(6), np.zeros(6), np.zeros((6, 8)), np.full(6, 1e3), None,
                              _GAIN, np.eye(3) * 1e6, 1.0, True)  # fmt: skip


class CountingFake:
    """``observe`` keeps the frames' times; ``update`` reports (as its force, a made-up
    encoding) how many frames it averaged and the first and last of their times in ms
    (its own frame included), and sleeps ``delay`` s (or waits for ``gate``)."""

    def __init__(self, delay: float = 0.0, gate: threading.Event | None = None):
        self.delay = delay
        self.gate = gate
        self._times: list[float] = []
        self.blocks: list[list[float]] = []

    def reset(self):
        self._times = []

    def observe(self, frame: Frame) -> None:
        self._times.append(frame.time)

    def update(self, frame: Frame) -> ContactEstimate:
        if self.gate is not None:
            self.gate.wait(10.0)
        if self.delay:
            _time.sleep(self.delay)
        times = self._times + [frame.time]
        self._times = []
        self.blocks.append(times)
        f = np.array([len(times), 1e3 * times[0], 1e3 * times[-1]])
        s = 0.02
        return ContactEstimate(frame.time, f, np.full(3, 0.01), s, s - 0.002, s + 0.002, 0.5,
                               True, True, np.eye(4), 0, True, "")  # fmt: skip


class SlowCountingFake(CountingFake):
    """4 ms per update (picklable by reference: the child process imports this module)."""

    def __init__(self):
        super().__init__(delay=0.004)
