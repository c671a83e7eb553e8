"""The ``sim`` backend: the simulated bench (``ccrobot.twin``) as a live source.

The truth model (the Cosserat rod) is far too slow for a 1 kHz loop, so it is solved once
per protocol at its knots (:func:`ccrobot.twin.protocols.solve_truth_trajectory`, cached per
protocol and seed in this process) and interpolated linearly in time, as the twin's own
protocols do. The sensor models - the gauge chain (EL3164 counts and status), the capstan
encoders and the Nano17 - run in blocks of :attr:`SimBackend.BLOCK` samples through their
batch ``measure`` (the same numbers as stepping them one sample at a time, which
``tests/runtime/test_sim.py`` checks; ~0.5 ms per block instead of ~0.4 ms per sample). The
protocol repeats when a run is longer than it.

``realtime=True`` paces the samples on the host's monotonic clock (one every ``1 / rate``
s); a loop that falls more than ``max_backlog_s`` behind has the oldest samples skipped and
counted (:attr:`SimBackend.frames_dropped`). Each sample is made (the simulated sensors:
on the rig this is the PLC's and the sensors' work) while the backend waits for its due
time, and is handed to the loop at that time: the loop's latency counts the host's work
from the sample's due time, not the simulation's. ``realtime=False`` runs as fast as the loop
takes the samples, on a virtual clock (the sample time).

:class:`Faults` injects faults (loss, reordering, stalled sources, a silent PLC, a saturated
F/T axis, an EL3164 error bit, NaN wrench or encoder values, the PLC's error bit, a lost ADS
link); :meth:`Faults.from_specs` reads the ``KIND@T`` rehearsals of ``ccrobot run --fault``.
A host loop that overruns is a loop-level fault (a slow stage), injected in the tests.

The plant responds to the safe state: until it, the truth is the protocol's; from the trip
on, the capstan travel follows the command (held, or released to the pretension's zero
travel) with the drive's time constant, and the tensions and base wrench move with it
toward the rest state (:meth:`SimBackend._plant_block`). The sensors are simulated a block
ahead, so the response shows from the next block (at most :attr:`SimBackend.BLOCK` samples
after the trip). :class:`ccrobot.runtime.plant.PlantBackend` puts these sensors on a plant
that answers commanded tensions (closed-loop control).
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from ccrobot.frames import Frame
from ccrobot.runtime.backend import Backend, Reading
from ccrobot.sensing.el3164 import STATUS_ERROR
from ccrobot.twin import sensors
from ccrobot.twin.actuation import Drive
from ccrobot.twin.protocols import Protocol, get_protocol, solve_truth_trajectory
from ccrobot.twin.truth import make_truth

__all__ = ["FT_STATUS_SATURATED", "REHEARSALS", "Faults", "SimBackend", "truth_knots"]

#: Status word the simulated Net F/T reports for a saturated gauge (bit 16 here; the real
#: sensor's bit meanings are its manual's: the watchdog trips on any nonzero word).
FT_STATUS_SATURATED = 0x0001_0000


@dataclass(frozen=True)
class Faults:
    """Faults injected into the simulated bench (times on the sim clock from the start, s).

    Attributes
    ----------
    ft_loss : float
        Fraction of F/T packets lost (drawn per packet, seeded).
    ft_reorder : float
        Fraction of F/T packets that arrive after their successor (not delivered, counted).
    loss_start : float
        Loss and reordering begin at this time, s.
    stall : tuple (source, start, duration) or None
        ``source`` ("gauges", "encoder" or "ft") delivers nothing during the window.
    plc_dead_after : float or None
        The PLC stops answering (setpoint writes fail) from this time on.
    saturate_ft_axis : tuple (axis, start) or None
        F/T axis 0..5 saturated (clipped, flagged, status word nonzero) from ``start``.
    el3164_error : tuple (channel, start) or None
        EL3164 error bit on gauge channel 0..7 from ``start``.
    seed : int
    stalls : tuple of (source, start, duration)
        More stalled sources (as ``stall``).
    nan_wrench, nan_encoder : float or None
        From this time on, the F/T wrench's first axis / the first capstan's travel is NaN.
    plc_error : float or None
        From this time on, the PLC answers with its error bit set.
    ads_disconnect : float or None
        From this time on, the ADS link is gone: no gauge or encoder sample, every PLC
        request fails.

    :meth:`from_specs` builds one from the rehearsal flags ``KIND@T`` of ``ccrobot run
    --fault`` (:data:`REHEARSALS`).
    """

    ft_loss: float = 0.0
    ft_reorder: float = 0.0
    loss_start: float = 0.0
    stall: tuple | None = None
    plc_dead_after: float | None = None
    saturate_ft_axis: tuple | None = None
    el3164_error: tuple | None = None
    seed: int = 0
    stalls: tuple = ()
    nan_wrench: float | None = None
    nan_encoder: float | None = None
    plc_error: float | None = None
    ads_disconnect: float | None = None

    @classmethod
    def from_specs(cls, specs) -> Faults:
        """Faults from ``["KIND@T", ...]`` (T in s on the sim clock; KIND one of
        :data:`REHEARSALS`); a ValueError names a malformed one."""
        kw: dict = {"stalls": []}
        for spec in specs:
            kind, sep, at = str(spec).partition("@")
            try:
                t = float(at)
            except ValueError:
                t = math.nan
            if not sep or kind not in REHEARSALS or not (math.isfinite(t) and 0 <= t <= 1e6):
                raise ValueError(
                    f"--fault {spec!r}: must be KIND@T with KIND one of "
                    f"{', '.join(REHEARSALS)} and T >= 0 s (e.g. nan_wrench@2.5)"
                )
            if kind in ("ft_stall", "gauge_stall"):
                src = "ft" if kind == "ft_stall" else "gauges"
                kw["stalls"].append((src, t, math.inf))
            elif kind in kw:
                raise ValueError(f"--fault {spec!r}: {kind} given twice")
            else:
                kw[kind] = t
        kw["stalls"] = tuple(kw["stalls"])
        return cls(**kw)

    @property
    def injections(self) -> tuple:
        """Every fault set here, ``({"kind", "time_s"}, ...)``, in time order."""
        out = [{"kind": f"{src.rstrip('s')}_stall", "time_s": float(t0)}
               for src, t0, _ in ((self.stall,) if self.stall else ()) + self.stalls]  # fmt: skip
        for kind in ("nan_wrench", "nan_encoder", "plc_error", "ads_disconnect"):
            if getattr(self, kind) is not None:
                out.append({"kind": kind, "time_s": float(getattr(self, kind))})
        if self.plc_dead_after is not None:
            out.append({"kind": "plc_silent", "time_s": float(self.plc_dead_after)})
        if self.saturate_ft_axis is not None:
            out.append({"kind": "ft_saturated", "time_s": float(self.saturate_ft_axis[1])})
        if self.el3164_error is not None:
            out.append({"kind": "el3164_error", "time_s": float(self.el3164_error[1])})
        if self.ft_loss or self.ft_reorder:
            out.append({"kind": "ft_loss", "time_s": float(self.loss_start)})
        return tuple(sorted(out, key=lambda i: i["time_s"]))

    def __post_init__(self):
        for name in ("ft_loss", "ft_reorder"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v < 1.0):
                raise ValueError(f"Faults.{name} = {v!r}: must be in [0, 1)")
        for stall in ((self.stall,) if self.stall is not None else ()) + tuple(self.stalls):
            if stall[0] not in ("gauges", "encoder", "ft"):
                raise ValueError(f"Faults.stall source = {stall[0]!r}: gauges, encoder or ft")


#: The faults a user can rehearse on the simulated bench (``ccrobot run --fault KIND@T``).
REHEARSALS = ("ft_stall", "gauge_stall", "nan_wrench", "nan_encoder", "plc_error",
              "ads_disconnect")  # fmt: skip


@dataclass(frozen=True, eq=False)
class _Knots:
    time: np.ndarray  # (k,) s
    tension: np.ndarray  # (k, 8) N
    base_wrench: np.ndarray  # (k, 6) N, N m
    T_base_tip: np.ndarray  # (k, 4, 4)
    robot: str
    protocol: Protocol
    known_tension: np.ndarray = field(default=None)


@functools.lru_cache(maxsize=8)
def truth_knots(protocol: str = "A-0g", seed: int = 0, quick: bool = False) -> _Knots:
    """The truth of ``protocol`` solved at its knots (cached per process; ~1 s per protocol
    once the rod kernel is compiled)."""
    p = get_protocol(protocol)
    if quick:
        p = Protocol(p.name, p.plane, p.load_g, p.travel_max, 1.6e-3, p.cycles, 0.5, 4)
    truth = make_truth(p.robot, seed=seed, gravity=p.gravity)
    traj = solve_truth_trajectory(p, truth, Drive())
    tension = np.array([a.tensions for a in traj.results])
    stat = [a.statics for a in traj.results]
    return _Knots(
        time=np.asarray(traj.time, dtype=float),
        tension=tension,
        base_wrench=np.array([s.base_wrench for s in stat]),
        T_base_tip=np.array([s.tip_pose for s in stat]),
        robot=p.robot,
        protocol=p,
        known_tension=tension[0].copy(),
    )


class SimBackend(Backend):
    """The simulated bench, one :class:`Reading` per 1 kHz sample.

    Parameters
    ----------
    protocol : str
        A twin protocol (``"A-0g"``, ..., ``"contact"``); repeated when the run is longer.
    seed : int
        Seeds the truth robot and every sensor.
    realtime : bool
        Pace samples on the host clock (True) or run as fast as the loop reads (False).
    rate : float
        Sample rate, Hz (the twin's sensors run at 1 kHz).
    faults : Faults, optional
    quick : bool
        The protocol's quick variant (fewer knots, faster stroke): for tests.
    max_backlog_s : float
        In real time, samples older than this when the loop asks are skipped (counted).
    """

    sources = ("gauges", "encoder", "ft")
    has_plc = True
    #: Sensor samples simulated per batch (32 ms at 1 kHz, ~0.5 ms of work).
    BLOCK = 32
    #: Time constant of the capstan drives following a commanded travel, s.
    PLANT_TAU_S = 0.050

    def __init__(
        self,
        protocol: str = "A-0g",
        *,
        seed: int = 0,
        realtime: bool = True,
        rate: float = sensors.GAUGE_RATE,
        faults: Faults | None = None,
        quick: bool = False,
        max_backlog_s: float = 0.05,
    ):
        if not (math.isfinite(rate) and 1.0 <= rate <= 20_000.0):
            raise ValueError(f"rate = {rate!r}: must be in [1, 20000] Hz")
        self.knots = truth_knots(protocol, seed, quick)
        self.protocol = self.knots.protocol
        self.robot = self.knots.robot
        self.known_tension = self.knots.known_tension
        self._init_io(seed, realtime, rate, faults, max_backlog_s)
        self._plant = None  # (t_trip, travel, tension, wrench) once in the safe state

    def _init_io(self, seed, realtime, rate, faults, max_backlog_s) -> None:
        """The sensors, the fault injection and the clock (shared with
        :class:`ccrobot.runtime.plant.PlantBackend`)."""
        self.realtime = bool(realtime)
        self.period = 1.0 / rate
        self.faults = faults or Faults()
        self.max_backlog = int(max(1, round(max_backlog_s * rate)))
        unit, self.calibration = sensors.tension_calibration(seed)
        rng = np.random.default_rng([seed, 7])
        self._gauges = sensors.GaugeChain(unit=unit, rng=np.random.default_rng(rng.integers(2**63)))
        self._encoder = sensors.Encoder(rng=rng)
        self._ft = sensors.Nano17(rng=np.random.default_rng(rng.integers(2**63)))
        self._fault_rng = np.random.default_rng([self.faults.seed, 11])
        self._k = 0  # next sample number
        self._block = None  # simulated sensor samples made ahead (see _sample_row)
        self._block_k0 = 0
        self._t0_host: float | None = None
        self._dropped = 0
        self._ft_seq_lost = 0
        self._last: dict = {}
        self._stamps = dict.fromkeys(self.sources, math.nan)
        self.setpoints = np.zeros(4)
        self.safe_state = False
        self.safe_state_writes: list[tuple[float, bool, str]] = []

    # -- time --------------------------------------------------------------------------------
    def open(self) -> SimBackend:
        return self

    def clock(self) -> float:
        if self.realtime:  # 0 until the first sample (the first read starts the clock)
            return 0.0 if self._t0_host is None else time.monotonic() - self._t0_host
        return (self._k - 1) * self.period if self._k else 0.0

    @property
    def frames_dropped(self) -> int:
        return self._dropped

    # -- truth -------------------------------------------------------------------------------
    def _truth_block(self, t: np.ndarray):
        """The truth at sample times ``t`` (n,) [s]: knots interpolated linearly, the protocol
        repeated; tensions (n, 8) [N], base wrench (n, 6), capstan travel (n, 4) [m], rest flag."""
        kn = self.knots
        tp = np.fmod(t, kn.time[-1])
        i = np.clip(np.searchsorted(kn.time, tp, side="right") - 1, 0, kn.time.size - 2)
        w = np.clip((tp - kn.time[i]) / (kn.time[i + 1] - kn.time[i]), 0.0, 1.0)[:, None]
        tension = (1 - w) * kn.tension[i] + w * kn.tension[i + 1]
        wrench = (1 - w) * kn.base_wrench[i] + w * kn.base_wrench[i + 1]
        u, _ = self.protocol.travel_at(tp)
        travel = np.asarray(u, dtype=float)[:, None] * self.protocol.pattern
        return tension, wrench, travel, tp < self.protocol.rest - 0.05

    def _sample_row(self, k: int) -> int:
        """Row of sample ``k`` in the current block of simulated sensor samples, making the
        next block (``BLOCK`` samples, by the sensors' batch ``measure``: the same numbers
        as sample-by-sample steps, ~20x cheaper) when ``k`` is past it."""
        j = k - self._block_k0
        if self._block is None or not 0 <= j < self.BLOCK:
            ts = (k + np.arange(self.BLOCK)) * self.period
            tension, wrench, actual, travel, known, extra = self._block_truth(ts)
            counts, status = self._gauges.measure(tension, ts)
            enc, _ = self._encoder.measure(actual)
            ft, sat, _ = self._ft.measure(wrench, ts)
            self._block = {"counts": counts, "status": status, "enc": enc, "ft": ft,
                           "sat": sat, "travel": travel, "known": known, **extra}  # fmt: skip
            self._block_k0, j = k, 0
        return j

    def _block_truth(self, ts: np.ndarray):
        """What the sensors measure at sample times ``ts`` (n,) [s]: tensions (n, 8) [N],
        base wrench (n, 6), actual capstan travel (n, 4) [m], the protocol's setpoints (n, 4)
        [m], the rest flag (n,) and extra per-sample block entries (a dict)."""
        tension, wrench, travel, known = self._truth_block(ts)
        actual = travel
        if self._plant is not None:  # the safe state: the plant follows the command
            tension, wrench, actual = self._plant_block(ts)
            known = np.zeros_like(known)
        return tension, wrench, actual, travel, known, {}

    def _plant_block(self, t: np.ndarray):
        """The plant in the safe state at times ``t`` (n,) [s]: the capstan travel follows
        the command (the held setpoints, or the pretension's zero travel) with the drive's
        time constant :attr:`PLANT_TAU_S`; tensions and base wrench move from their values
        at the trip toward the rest state's in proportion to the travel left:
        ``T = T_rest + (T_trip - T_rest) * |u| / |u_trip|`` (a straight line between the two
        solved states, not a new truth solve)."""
        t0, u0, T0, W0 = self._plant
        cmd = np.asarray(self.setpoints, dtype=float)
        decay = np.exp(-np.clip(t - t0, 0.0, None) / self.PLANT_TAU_S)[:, None]
        u = cmd[None, :] + (u0 - cmd)[None, :] * decay
        n0 = float(np.linalg.norm(u0))
        frac = np.linalg.norm(u, axis=1) / n0 if n0 > 1e-12 else np.ones(t.size)
        frac = np.clip(frac, 0.0, 1.0)[:, None]
        kn = self.knots
        tension = kn.tension[0] + (T0 - kn.tension[0]) * frac
        wrench = kn.base_wrench[0] + (W0 - kn.base_wrench[0]) * frac
        return tension, wrench, u

    # -- samples -----------------------------------------------------------------------------
    def read(self) -> Reading | None:
        f = self.faults
        if self.realtime and self._t0_host is None:
            self._t0_host = time.monotonic()
        if self.realtime:
            behind = int((time.monotonic() - self._t0_host) / self.period) - self._k
            if behind > self.max_backlog:
                self._dropped += behind - self.max_backlog
                self._k += behind - self.max_backlog
        else:
            t_avail_host = time.perf_counter()
        k = self._k
        self._k += 1
        t = k * self.period
        new = dict.fromkeys(self.sources, 1)
        lost = dict.fromkeys(self.sources, 0)
        stalled = [src for src, t0, dur in ((f.stall,) if f.stall else ()) + f.stalls
                   if t0 <= t < t0 + dur]  # fmt: skip
        ads_gone = f.ads_disconnect is not None and t >= f.ads_disconnect
        if ads_gone:
            stalled += ["gauges", "encoder"]  # they come over ADS

        j = self._sample_row(k)
        blk = self._block
        counts, status = blk["counts"][j], blk["status"][j]
        enc, reading, sat = blk["enc"][j], blk["ft"][j], blk["sat"][j]
        travel, known = blk["travel"][j], bool(blk["known"][j])
        if f.el3164_error is not None and t >= f.el3164_error[1]:
            status = status.copy()
            status[f.el3164_error[0]] |= STATUS_ERROR
        ft_status = 0
        if f.saturate_ft_axis is not None and t >= f.saturate_ft_axis[1]:
            axis = f.saturate_ft_axis[0]
            reading = reading.copy()
            sat = sat.copy()
            reading[axis] = self._ft.spec.range[axis]
            sat[axis] = True
        if np.any(sat):
            ft_status = FT_STATUS_SATURATED
        ft_new = True
        if t < f.loss_start:
            pass
        elif f.ft_loss and self._fault_rng.random() < f.ft_loss:
            ft_new, lost["ft"] = False, 1
        elif f.ft_reorder and self._fault_rng.random() < f.ft_reorder:
            ft_new = False  # arrives after its successor: discarded, not lost
        if not ft_new:
            new["ft"] = 0
        fresh = {
            "gauges": (counts, status, known),
            "encoder": (enc,),
            "ft": (reading, sat, ft_status),
        }
        if f.nan_wrench is not None and t >= f.nan_wrench:
            reading = reading.copy()
            reading[0] = math.nan
        if f.nan_encoder is not None and t >= f.nan_encoder:
            enc = enc.copy()
            enc[0] = math.nan
        fresh["ft"] = (reading, sat, ft_status)
        fresh["encoder"] = (enc,)
        for src in stalled:
            new[src] = 0
        for src in self.sources:
            if new[src]:
                self._last[src] = fresh[src]
                self._stamps[src] = t
        g = self._last.get("gauges")
        e = self._last.get("encoder")
        w = self._last.get("ft")
        frame = Frame(
            time=t,
            stamps=dict(self._stamps),
            gauge_counts=None if g is None else g[0],
            gauge_status=None if g is None else g[1],
            known_state=None if g is None else g[2],
            capstan_travel_command=self.setpoints.copy(),
            capstan_travel=None if e is None else e[0],
            wrench=None if w is None else w[0],
            wrench_saturated=None if w is None else w[1],
            T_base_tip=blk["tracked"][j] if "tracked" in blk else None,
        )
        self._next_setpoints = travel
        if self.realtime:
            # The simulated sensors and PLC (their work is the rig's, not the host's) make
            # the sample before it is due, in the loop's slack; the host sees it at its due
            # time (or now, when the loop is late): the loop's latency starts there.
            due = k * self.period - (time.monotonic() - self._t0_host)
            if due > 0:
                time.sleep(due)
            late = (time.monotonic() - self._t0_host) - k * self.period
            t_avail_host = time.perf_counter() - max(0.0, late)
        return Reading(
            frame=frame,
            t_available=t_avail_host,
            new=new,
            lost=lost,
            ft_status=0 if w is None else int(w[2]),
            plc_ok=self._plc_alive(t),
            detail=self._plc_detail(t),
            plc_error=f.plc_error is not None and t >= f.plc_error,
        )

    def _plc_alive(self, t: float) -> bool:
        f = self.faults
        dead = f.plc_dead_after is not None and t >= f.plc_dead_after
        return not (dead or (f.ads_disconnect is not None and t >= f.ads_disconnect))

    def _plc_detail(self, t: float) -> str:
        f = self.faults
        if f.ads_disconnect is not None and t >= f.ads_disconnect:
            return "simulated ADS connection lost"
        if not self._plc_alive(t):
            return "simulated PLC stopped answering"
        if f.plc_error is not None and t >= f.plc_error:
            return "simulated PLC error bit set"
        return ""

    @property
    def injections(self) -> tuple:
        return self.faults.injections

    # -- host -> rig -------------------------------------------------------------------------
    def protocol_setpoints(self) -> np.ndarray:
        """The protocol's capstan travel at the latest sample (4,) [m]: what the host commands."""
        return np.array(getattr(self, "_next_setpoints", np.zeros(4)))

    def write_setpoints(self, travel: ArrayLike) -> bool:
        if not self._plc_alive(self.clock()):
            return False
        if not self.safe_state:  # the PLC holds its setpoints in the safe state
            self.setpoints = np.array(travel, dtype=float)
        return True

    def write_safe_state(self, active: bool, reason: str = "") -> bool:
        self.safe_state_writes.append((self.clock(), bool(active), reason))
        if active and not self.safe_state:
            # the plant follows the command from here (from the next block of samples)
            t0 = max(self._k - 1, 0) * self.period
            T0, W0, u0, _ = self._truth_block(np.array([t0]))
            self._plant = (t0, u0[0], T0[0], W0[0])
        self.safe_state = bool(active)  # the simulated PLC latches it even when silent
        return self._plc_alive(self.clock())
