"""The hardware backend: a rig file's ``[ads]`` and ``[netft]`` links behind the Backend interface.

:class:`RigBackend` adapts :class:`~ccrobot.runtime.ads.AdsBackend` (gauges, encoders,
setpoints, heartbeat, safe-state flag) and :class:`~ccrobot.runtime.netft.NetFTClient` (the
wrench) into :class:`~ccrobot.runtime.backend.Reading` objects: one per PLC gauge sample
(each ADS block sum read brings several; the tension stage needs every one of them, its
features are causal filters), each holding the newest F/T sample that had arrived when the
block was read. A rig file with only ``[netft]`` gives one reading per ``period_s`` with the
newest wrench. Which links exist is the rig file's choice (``load_rig``).

Clock: ``time.monotonic`` for the links, the watchdog and the stamps (share it).
"""

from __future__ import annotations

import collections
import math
import time

import numpy as np

from ccrobot.frames import Frame
from ccrobot.runtime.ads import AdsBackend, AdsCommunicationError
from ccrobot.runtime.backend import Backend, Reading
from ccrobot.runtime.netft import NetFTClient
from ccrobot.runtime.rig import RigConfig

__all__ = ["RigBackend"]


class RigBackend(Backend):
    """The rig's PLC (ADS) and F/T sensor (Net F/T) as one backend.

    Parameters
    ----------
    rig : RigConfig
        From :func:`ccrobot.runtime.rig.load_rig`; at least one of ``ads``, ``netft``.
    robot : str, optional
        Preset name of the robot on the rig (for the estimate stage).
    period_s : float
        How long :meth:`read` waits for new PLC samples (or paces F/T-only readings), s.
    subscribe : bool
        Wake on the PLC's sample-counter notification instead of polling every period.
    disconnect_at_s : float, optional
        Rehearse a dropped ADS link (``ccrobot run --rig ... --fault ads_disconnect@T``):
        ``T`` s after the first read the host closes its ADS connection (the PLC sees its
        heartbeat stop); from then on every PLC request fails (``plc_ok`` False, the
        watchdog's ``plc_not_answering``), and :attr:`injections` reports it.
    """

    realtime = True

    def __init__(
        self,
        rig: RigConfig,
        *,
        robot: str | None = None,
        period_s: float = 0.001,
        subscribe: bool = True,
        clock=time.monotonic,
        disconnect_at_s: float | None = None,
    ):
        if rig.ads is None and rig.netft is None:
            raise ValueError(f"rig {rig.name!r}: needs an [ads] or a [netft] section")
        self.rig = rig
        self.robot = robot
        self.period = float(period_s)
        self._clock = clock
        self._subscribe = subscribe
        self.ads = AdsBackend(rig.ads, clock=clock) if rig.ads is not None else None
        self.ft = NetFTClient(rig.netft, clock=clock) if rig.netft is not None else None
        self.has_plc = self.ads is not None
        self.sources = (("gauges", "encoder") if self.ads else ()) + (("ft",) if self.ft else ())
        self._queue: collections.deque = collections.deque()
        self._ft_prev = None  # RdtStats at the previous read
        self._ft_last: tuple | None = None  # (t, wrench, status)
        self._stamps = dict.fromkeys(self.sources, math.nan)
        self._hold: dict = {}
        self._origin: float | None = None
        self._setpoints: np.ndarray | None = None
        self._dt = rig.ads.sample_period_s if rig.ads is not None else self.period
        self._last_plc_ok = True
        self._plc_detail = ""
        if disconnect_at_s is not None and not (
            math.isfinite(disconnect_at_s) and disconnect_at_s >= 0 and self.ads is not None
        ):
            raise ValueError(
                f"disconnect_at_s = {disconnect_at_s!r}: must be >= 0 s, on a rig with [ads]"
            )
        self._disconnect_at = disconnect_at_s
        self._t_first_read: float | None = None
        self._dropped_at: float | None = None  # host clock of the rehearsed drop

    # -- life cycle --------------------------------------------------------------------------
    def open(self) -> RigBackend:
        if self.ads is not None:
            self.ads.open()
            if self._subscribe:
                self.ads.subscribe()
        if self.ft is not None:
            self.ft.open()
            self.ft.start()
        return self

    def close(self) -> None:
        if self.ft is not None:
            self.ft.close()
        if self.ads is not None:
            self.ads.close()

    def clock(self) -> float:
        return self._clock()

    @property
    def injections(self) -> tuple:
        if self._dropped_at is None:
            return ()
        return ({"kind": "ads_disconnect", "time_s": self._dropped_at},)

    def _maybe_drop_ads(self) -> None:
        """The rehearsed ADS drop, once its time has come: the connection closed for good."""
        now = self._clock()
        if self._t_first_read is None:
            self._t_first_read = now
        if self._dropped_at is None and now - self._t_first_read >= self._disconnect_at:
            self._dropped_at = now
            self.ads.close()

    # -- samples -----------------------------------------------------------------------------
    def _take_ft(self) -> tuple[int, int, int]:
        """Drain the F/T ring: (new samples, lost packets, status word of the block)."""
        block = self.ft.drain()
        st = self.ft.stats()
        prev = self._ft_prev
        lost = st.lost - (prev.lost if prev else 0)
        self._ft_prev = st
        status = 0
        if len(block):
            status = int(np.bitwise_or.reduce(block.status))
            self._ft_last = (float(block.t_arrival[-1]), block.wrench[-1], int(block.status[-1]))
        return len(block), max(lost, 0), status

    def read(self) -> Reading | None:
        if self._queue:
            return self._queue.popleft()
        if self._disconnect_at is not None:
            self._maybe_drop_ads()
        t_avail = time.perf_counter()
        ft_new = ft_lost = ft_status = 0
        if self.ads is None:
            time.sleep(self.period)
        else:
            if self._subscribe and self._dropped_at is None:
                self.ads.wait_for_samples(self.period)
            else:
                time.sleep(self.period)
        if self.ft is not None:
            ft_new, ft_lost, ft_status = self._take_ft()
        if self.ads is None:
            if self._ft_last is None:
                return None
            self._stamps["ft"] = self._ft_last[0]
            frame = Frame(self._ft_last[0], dict(self._stamps), wrench=self._ft_last[1])
            return Reading(frame, t_avail, {"ft": ft_new}, {"ft": ft_lost}, ft_status)
        try:
            if self._dropped_at is not None:
                raise AdsCommunicationError(
                    "ADS link dropped (rehearsal: ads_disconnect)", None, self._clock()
                )
            block = self.ads.read_block()
            plc_ok, detail = True, ""
        except AdsCommunicationError as e:
            block, plc_ok, detail = None, False, str(e)
        if block is None or len(block) == 0:
            if self.ft is None and plc_ok and block is not None:
                return None
            t = self._clock()
            frame = self._frame(t)
            new = {"gauges": 0, "encoder": 0, "ft": ft_new}
            lost = {"gauges": 0 if block is None else block.lost, "ft": ft_lost}
            return Reading(frame, t_avail, new, lost, ft_status, plc_ok, detail)
        if self._origin is None:  # the PLC's sample clock, placed once on the host clock
            self._origin = float(block.t_sample[0]) - int(block.sample_number[0]) * self._dt
        for i in range(len(block)):
            # strictly increasing sample times from the PLC's sample numbers (read-time
            # estimates jitter from block to block and could go backwards)
            t = self._origin + int(block.sample_number[i]) * self._dt
            self._stamps["gauges"] = self._stamps["encoder"] = t
            self._hold["gauges"] = (block.gauge_counts[i], block.gauge_status[i])
            self._hold["encoder"] = block.encoder_travel[i]
            first = i == 0
            new = {"gauges": 1, "encoder": 1}
            lost = {"gauges": block.lost if first else 0}
            if self.ft is not None:
                new["ft"], lost["ft"] = (ft_new, ft_lost) if first else (0, 0)
            self._queue.append(
                Reading(self._frame(t), t_avail, new, lost, ft_status if first else 0, plc_ok)
            )
        return self._queue.popleft()

    def _frame(self, t: float) -> Frame:
        kw = {}
        if "gauges" in self._hold:
            kw["gauge_counts"], kw["gauge_status"] = self._hold["gauges"]
            kw["capstan_travel"] = self._hold["encoder"]
        if self._ft_last is not None:
            self._stamps["ft"] = self._ft_last[0]
            kw["wrench"] = self._ft_last[1]
        if self._setpoints is not None:  # the setpoints last written back to the PLC
            kw["capstan_travel_command"] = self._setpoints
        return Frame(t, dict(self._stamps), **kw)

    # -- host -> PLC -------------------------------------------------------------------------
    def write_setpoints(self, travel) -> bool:
        if self.ads is None:
            return True
        if self._dropped_at is not None:
            return False
        try:
            self.ads.write_setpoints(travel)
            self._setpoints = np.array(travel, dtype=float)
            return True
        except AdsCommunicationError:
            return False

    def write_safe_state(self, active: bool, reason: str = "") -> bool:
        if self.ads is None:
            return True
        if self._dropped_at is not None:
            return False
        try:
            self.ads.write_safe_state(active)
            return True
        except AdsCommunicationError:
            return False
