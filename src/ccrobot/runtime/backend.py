"""One interface for every source of live data: a backend yields :class:`Reading` objects.

A :class:`Reading` is one synchronized :class:`ccrobot.frames.Frame` (SI; ``frame.stamps``
holds, per source, the time of the sample it carries) plus what the watchdogs need and a
Frame does not carry: how many new samples each source delivered and lost since the previous
reading, the Net F/T status word, whether the PLC answered, and when the reading became
available to the host (the start of the loop's latency).

Backends (each in its own module): :class:`ccrobot.runtime.sim.SimBackend` (the simulated
bench), :class:`ccrobot.runtime.replay.ReplayBackend` (a recorded session) and
:class:`ccrobot.runtime.rig_backend.RigBackend` (the ``ads`` + ``netft`` hardware links of a
rig file). All share one clock per backend (``backend.clock()``, s), which stamps the
samples and drives the watchdog: the host's monotonic clock on hardware and in real-time
simulation, the sample time in as-fast-as-possible simulation and replay.
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from ccrobot.frames import Frame

__all__ = ["Backend", "Reading"]


@dataclass(frozen=True, eq=False)
class Reading:
    """One synchronized sample from a backend, with its bookkeeping.

    Attributes
    ----------
    frame : Frame
        The sample (SI). ``frame.stamps[source]`` is the time of the sample each source
        contributed (equal to the previous reading's when the source delivered nothing new).
    t_available : float
        Host clock (``time.perf_counter``) when the reading was available to the loop, s:
        the start of the loop's latency.
    new : dict of str to int
        Samples each source delivered since the previous reading.
    lost : dict of str to int
        Samples (packets) each source lost since the previous reading.
    ft_status : int
        Net F/T status word of the newest F/T sample (0 healthy; nonzero: error or
        saturation).
    plc_ok : bool or None
        Whether every PLC request of this reading succeeded; None without a PLC.
    detail : str
        Why ``plc_ok`` is False (the ADS error), else empty.
    plc_error : bool
        The PLC answered with its error bit set (a fault in the PLC program or a drive).
    """

    frame: Frame
    t_available: float
    new: Mapping[str, int] = field(default_factory=dict)
    lost: Mapping[str, int] = field(default_factory=dict)
    ft_status: int = 0
    plc_ok: bool | None = None
    detail: str = ""
    plc_error: bool = False


class Backend(abc.ABC):
    """A source of :class:`Reading` objects and a sink for setpoints and the safe state.

    Subclasses set :attr:`sources` (watched for stale data), :attr:`has_plc`,
    :attr:`realtime` and :attr:`robot` (a preset name or None) and implement :meth:`read`.
    Use as a context manager.
    """

    sources: tuple[str, ...] = ()
    has_plc: bool = False
    realtime: bool = False
    robot: str | None = None
    #: Cable tensions at the known rest state (the tare target), N, shape (8,); None: the
    #: calibration's own.
    known_tension: np.ndarray | None = None

    def open(self) -> Backend:
        """Connect / prepare; returns self."""
        return self

    def close(self) -> None:
        """Release every resource (idempotent)."""
        return None  # optional: nothing to do by default

    def __enter__(self) -> Backend:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    @abc.abstractmethod
    def clock(self) -> float:
        """The backend's time, s (stamps the samples; drives the watchdog)."""

    @abc.abstractmethod
    def read(self) -> Reading | None:
        """The next reading; blocks at most about one sample period in real time.

        Returns None when the backend has nothing new this time (the loop still runs its
        watchdog checks), and raises :class:`StopIteration` when a finite source is done.
        """

    @property
    def live(self) -> bool:
        """A live source (the rig, the real-time simulation): the watchdogs judge the host
        (stale data on the host clock, loop overrun, deadline misses) and the estimate stage
        runs beside the loop. False (replay at any speed, ``--fast``): offline, every check
        on the sample clock, deterministic, as fast as the stages allow."""
        return bool(self.realtime)

    @property
    def injections(self) -> tuple:
        """Faults injected on purpose (rehearsals): ``({"kind": str, "time_s": float}, ...)``
        on the backend clock; the loop pairs each safe state with the injection before it."""
        return ()

    @property
    def frames_dropped(self) -> int:
        """Samples the backend skipped because the loop was too slow to take them."""
        return 0

    def write_setpoints(self, travel: ArrayLike) -> bool:
        """Send capstan travel setpoints (4,) [m]; False when the link failed."""
        return True

    def write_tensions(self, tensions: ArrayLike) -> bool:
        """Send cable tension setpoints (8,) [N] to tension-controlled drives; False when
        the link failed or the backend has none (the default)."""
        return False

    def write_safe_state(self, active: bool, reason: str = "") -> bool:
        """Enter (or leave) the safe state at the rig: hold the setpoints, raise the PLC
        flag. False when the link failed (the loop logs it and keeps the estimate invalid)."""
        return True


Clock = Callable[[], float]
