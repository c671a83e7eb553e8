"""The run's phases: taring -> running, and the safe state that latches.

A run starts in :attr:`Phase.TARING` at its first reading: the tension stage collects the
first rest window and solves its offsets; the estimate stage marks its estimates untared
(in its own code set). The first reading with tared tensions starts :attr:`Phase.RUNNING`.
The first watchdog trip enters :attr:`Phase.SAFE_STATE`, which holds to the end of the run
(a restart is the operator's decision). A run that trips while taring goes from taring to
the safe state and never runs.

:class:`Phases` keeps the transitions, ``{"phase", "time_s"}`` on the backend's sample clock,
for ``stats.json`` (``phases``, ``tare_s``) and the log (``meta["phases"]``).
"""

from __future__ import annotations

import math
from enum import StrEnum

__all__ = ["Phase", "Phases"]


class Phase(StrEnum):
    """A phase of the run (the values are what ``stats.json`` and the log write)."""

    TARING = "taring"
    RUNNING = "running"
    SAFE_STATE = "safe_state"


#: The phases each phase may go to.
_NEXT = {
    None: (Phase.TARING,),
    Phase.TARING: (Phase.RUNNING, Phase.SAFE_STATE),
    Phase.RUNNING: (Phase.SAFE_STATE,),
    Phase.SAFE_STATE: (),
}


class Phases:
    """The current phase and every change, reported to ``log`` (``SessionLog.phase``).

    >>> p = Phases()
    >>> p.enter(Phase.TARING, 0.0), p.enter(Phase.RUNNING, 1.5), p.enter(Phase.TARING, 2.0)
    (True, True, False)
    >>> p.phase.value, p.tare_s
    ('running', 1.5)
    """

    def __init__(self, log=None):
        self.phase: Phase | None = None
        self.changes: list[dict] = []
        self._log = log

    def enter(self, phase: Phase, time: float) -> bool:
        """Go to ``phase`` at ``time`` [s]; False (nothing changes) when the current phase
        cannot go there (already in it, or the safe state, which latches)."""
        if phase not in _NEXT[self.phase]:
            return False
        self.phase = phase
        rec = {"phase": phase.value, "time_s": float(time)}
        self.changes.append(rec)
        if self._log is not None:
            self._log.phase(rec)
        return True

    @property
    def tare_s(self) -> float:
        """How long the taring phase lasted [s] (NaN: the run never left it for running)."""
        t = {c["phase"]: c["time_s"] for c in self.changes}
        if Phase.TARING.value in t and Phase.RUNNING.value in t:
            return t[Phase.RUNNING.value] - t[Phase.TARING.value]
        return math.nan
