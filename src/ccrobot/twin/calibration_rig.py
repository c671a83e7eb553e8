"""The paper's tension-calibration protocol, simulated (Sec. III-A, "Tension Calibration").

The rig of the paper: a cable tip with a rubber band is tied to a reference tension sensor
(DYZ-100); the capstan pulls the cable back and forth over 0-10 mm; gauge and reference
signals are sampled by the EL3164 at up to 1 kHz; nine sessions were recorded.

Simulated here for every bracket of a drive unit at once, each on its own rig: both cables of
the capstan's antagonistic pair end in a rubber band on a reference sensor, pre-stretched by
``rest_stretch`` when the capstan is at home. Turning the capstan by a cable travel ``u``
stretches one band by ``u`` and relaxes the other by ``u`` (down to slack). A session is

* a tare window at home (``known_state`` = 1), then
* cycles: pull one cable of the pair (the other relaxes) through 1-3 random waypoints in
  0..``stroke_max`` (minor hysteresis loops), return home and dwell there (``known_state`` = 1
  while dwelling). Cycles alternate between the two cables. With probability
  ``raised_anchor_probability`` a cycle runs with both band anchors moved out by up to
  ``raised_anchor_max`` (a higher pretension, so that both cables carry load at once); such a
  cycle's home dwell is not a known state.
* with probability ``bench_stroke_probability`` (0 in the paper's protocol), a cycle runs a
  stroke of the robot bench instead: every rig at once, its band anchors moved in to a bench
  pretension (``bench_rest_stretch_min``..``max``), each capstan's travel a share
  ``cos(phi - k pi / 4)`` of one stroke amplitude (``bench_travel_min``..``max``; phi drawn
  per cycle: the cables a bend pulls are pulled together, their antagonists slacken
  together), at a bench rate (``bench_speed_min``..``max``): up, a hold, a partial reversal
  and a hold, up again, home. The bench's hysteresis and creep then meet the calibration.

Band law: ``T = k s (1 + g s)`` for stretch ``s > 0``, else 0 (slack). The reference sensor adds
white noise of ``reference_noise_rms``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import NDArray

from ccrobot.sensing.channels import ChannelLayout
from ccrobot.sensing.el3164 import counts_from_voltage
from ccrobot.sensing.sessions import Session
from ccrobot.twin.bracket import (
    DriveUnit,
    draw_session_conditions,
    make_drive_unit,
    strain_from_tension,
    voltage_from_strain,
)

__all__ = ["ProtocolParams", "band_tension", "simulate_protocol", "simulate_session"]

#: Bounds of a simulated protocol, checked before anything is allocated: sessions, sample
#: rate [Hz] and samples per session (10^8 samples of 8 gauges: ~6 GB of float64).
MAX_SESSIONS = 10_000
MAX_SAMPLE_RATE = 100_000.0
MAX_SESSION_SAMPLES = 10**8


@dataclass(frozen=True)
class ProtocolParams:
    """Calibration protocol settings (SI units).

    Parameters
    ----------
    n_sessions : int
        Number of sessions (the paper recorded nine).
    sample_rate : float
        Sampling rate, Hz (the paper: up to 1000 Hz).
    duration : float
        Length of one session, s.
    tare_duration : float
        Rest window at the start of a session, s.
    stroke_max : float
        Largest cable travel from home, m (the paper: 10 mm).
    speed_min, speed_max : float
        Range of the cable speed of one stroke, m/s.
    dwell_min, dwell_max : float
        Range of the rest time at home between cycles, s.
    band_stiffness : float
        Rubber-band stiffness at zero stretch, N/m.
    band_stiffening : float
        Quadratic stiffening of the band, 1/m.
    rest_stretch : float
        Band pre-stretch with the capstan at home, m.
    raised_anchor_probability : float
        Probability that a cycle runs with raised pretension.
    raised_anchor_max : float
        Largest extra pre-stretch of such a cycle, m.
    reference_noise_rms : float
        White noise of the reference tension sensor, N.
    bench_stroke_probability : float
        Probability that a cycle is a bench stroke (all rigs together; module docstring).
    bench_rest_stretch_min, bench_rest_stretch_max : float
        Range of the band pre-stretch of a bench stroke, m (the bench's pretension).
    bench_travel_min, bench_travel_max : float
        Range of a bench stroke's amplitude, m (the most-pulled capstan's travel).
    bench_speed_min, bench_speed_max : float
        Range of a bench stroke's cable speed, m/s.
    bench_hold_max : float
        Longest hold at the top and after the reversal of a bench stroke, s.
    """

    n_sessions: int = 9
    sample_rate: float = 1000.0
    duration: float = 60.0
    tare_duration: float = 2.0
    stroke_max: float = 10.0e-3
    speed_min: float = 4.0e-3
    speed_max: float = 15.0e-3
    dwell_min: float = 0.3
    dwell_max: float = 1.0
    band_stiffness: float = 800.0
    band_stiffening: float = 5.0
    rest_stretch: float = 1.2e-3
    raised_anchor_probability: float = 0.3
    raised_anchor_max: float = 2.0e-3
    reference_noise_rms: float = 0.02
    bench_stroke_probability: float = 0.0
    bench_rest_stretch_min: float = 0.3e-3
    bench_rest_stretch_max: float = 0.6e-3
    bench_travel_min: float = 1.5e-3
    bench_travel_max: float = 5.0e-3
    bench_speed_min: float = 0.3e-3
    bench_speed_max: float = 2.0e-3
    bench_hold_max: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"ProtocolParams.{f.name} must be finite and >= 0, got {value!r}")
        if not isinstance(self.n_sessions, int) or self.n_sessions < 1:
            raise ValueError(
                f"ProtocolParams.n_sessions must be an integer >= 1, got {self.n_sessions!r}"
            )
        for name in ("sample_rate", "duration", "stroke_max", "speed_min", "band_stiffness"):
            if getattr(self, name) <= 0:
                raise ValueError(f"ProtocolParams.{name} must be > 0, got {getattr(self, name)!r}")
        if self.speed_max < self.speed_min or self.dwell_max < self.dwell_min:
            raise ValueError("ProtocolParams: speed_max >= speed_min and dwell_max >= dwell_min")
        if self.tare_duration >= self.duration:
            raise ValueError(
                f"ProtocolParams.tare_duration ({self.tare_duration} s) must be shorter than "
                f"duration ({self.duration} s)"
            )
        if self.raised_anchor_probability > 1 or self.bench_stroke_probability > 1:
            raise ValueError(
                "ProtocolParams.raised_anchor_probability and bench_stroke_probability must "
                "be in [0, 1]"
            )
        if self.bench_speed_min <= 0:
            raise ValueError(
                f"ProtocolParams.bench_speed_min must be > 0, got {self.bench_speed_min!r}"
            )
        for name in ("bench_rest_stretch", "bench_travel", "bench_speed"):
            lo, hi = getattr(self, name + "_min"), getattr(self, name + "_max")
            if hi < lo:
                raise ValueError(
                    f"ProtocolParams: {name}_max ({hi!r}) must be >= {name}_min ({lo!r})"
                )
        if self.bench_stroke_probability > 0 and (
            self.bench_rest_stretch_max > self.rest_stretch
            or self.bench_rest_stretch_max + self.bench_travel_max > self.stroke_max
        ):
            raise ValueError(
                "ProtocolParams: bench strokes need bench_rest_stretch_max <= rest_stretch and "
                "bench_rest_stretch_max + bench_travel_max <= stroke_max"
            )
        if self.raised_anchor_max >= self.stroke_max:
            raise ValueError("ProtocolParams.raised_anchor_max must be < stroke_max")
        # counted before anything is allocated: a session is (samples, 8) float arrays
        if self.n_sessions > MAX_SESSIONS:
            raise ValueError(
                f"ProtocolParams.n_sessions = {self.n_sessions!r}: must be at most {MAX_SESSIONS}"
            )
        if self.sample_rate > MAX_SAMPLE_RATE:
            raise ValueError(
                f"ProtocolParams.sample_rate = {self.sample_rate!r} Hz: must be at most "
                f"{MAX_SAMPLE_RATE:g} Hz"
            )
        n = self.duration * self.sample_rate
        if n > MAX_SESSION_SAMPLES:
            raise ValueError(
                f"ProtocolParams: duration x sample_rate = {self.duration:g} s x "
                f"{self.sample_rate:g} Hz = {n:.3g} samples per session: must be at most "
                f"{MAX_SESSION_SAMPLES:.0e}"
            )

    def rest_tension(self) -> float:
        """Band tension with the capstan at home, N (the known-state tension)."""
        return float(band_tension(self, np.array(self.rest_stretch)))


def band_tension(protocol: ProtocolParams, stretch: NDArray) -> NDArray[np.float64]:
    """Rubber-band tension for a stretch, N (0 when slack), same shape as ``stretch`` (m)."""
    s = np.clip(np.asarray(stretch, dtype=float), 0.0, None)
    return protocol.band_stiffness * s * (1.0 + protocol.band_stiffening * s)


def _rig_motion(
    protocol: ProtocolParams, time: NDArray, n_rigs: int, rng: np.random.Generator
) -> tuple[NDArray, NDArray, NDArray]:
    """Cable travel u (m), anchor raise a (m), each (n, n_rigs), and the known-state mask (n,).

    All rigs share the cycle timing (so that their home dwells coincide); amplitudes,
    waypoints and pull directions are drawn per rig.
    """
    p = protocol
    # Knots of piecewise raised-cosine motion; known[i] holds for the segment from knot i.
    knots_t = [0.0, p.tare_duration]
    knots_u = [np.zeros(n_rigs), np.zeros(n_rigs)]
    knots_a = [np.zeros(n_rigs), np.zeros(n_rigs)]
    known = [True, False]
    sign = rng.choice([-1.0, 1.0], n_rigs)

    def add(dt: float, u: NDArray, a: NDArray) -> None:
        knots_t.append(knots_t[-1] + dt)
        knots_u.append(u)
        knots_a.append(a)
        known.append(False)

    def travel_time(u: NDArray) -> float:
        return float(np.max(np.abs(u - knots_u[-1]))) / rng.uniform(p.speed_min, p.speed_max)

    zero = np.zeros(n_rigs)
    while knots_t[-1] < p.duration:
        if p.bench_stroke_probability > 0 and rng.random() < p.bench_stroke_probability:
            _bench_stroke(p, n_rigs, rng, add, knots_u)
            known[-1] = True  # anchors back: the dwell that follows is at the rest state
            add(rng.uniform(p.dwell_min, p.dwell_max), zero, zero)
            continue
        raised = rng.random() < p.raised_anchor_probability
        a = rng.uniform(0.3e-3, p.raised_anchor_max, n_rigs) if raised else zero
        if raised:
            add(0.3 + 500.0 * float(a.max()), zero, a)  # move the anchors out, at home
        u_max = p.stroke_max - a
        for k in range(rng.integers(1, 4)):
            frac = rng.uniform(0.4, 1.0, n_rigs) if k == 0 else rng.uniform(0.0, 1.0, n_rigs)
            target = sign * u_max * frac
            add(max(travel_time(target), 0.05), target, a)
        add(travel_time(zero) + 0.05, zero, a)
        if raised:
            add(0.3 + 500.0 * float(a.max()), zero, zero)  # anchors back
        known[-1] = True  # the dwell that follows is at the rest state
        add(rng.uniform(p.dwell_min, p.dwell_max), zero, zero)
        sign = -sign
    kt = np.asarray(knots_t)
    seg = np.clip(np.searchsorted(kt, time, side="right") - 1, 0, kt.size - 2)
    frac = (time - kt[seg]) / (kt[seg + 1] - kt[seg])
    shape = (0.5 * (1.0 - np.cos(np.pi * np.clip(frac, 0.0, 1.0))))[:, None]
    ku, ka = np.asarray(knots_u), np.asarray(knots_a)
    u = ku[seg] + (ku[seg + 1] - ku[seg]) * shape
    a = ka[seg] + (ka[seg + 1] - ka[seg]) * shape
    return u, a, np.asarray(known)[seg]


def _bench_stroke(p: ProtocolParams, n_rigs: int, rng: np.random.Generator, add, knots_u) -> None:
    """Append the knots of one bench stroke (module docstring) through ``add(dt, u, a)``."""
    zero = np.zeros(n_rigs)
    a = np.full(n_rigs, rng.uniform(p.bench_rest_stretch_min, p.bench_rest_stretch_max))
    a = a - p.rest_stretch  # anchors moved in: the bench's pretension
    share = np.cos(rng.uniform(0.0, 2.0 * np.pi) - np.arange(n_rigs) * np.pi / 4.0)
    amplitude = rng.uniform(p.bench_travel_min, p.bench_travel_max)
    speed = rng.uniform(p.bench_speed_min, p.bench_speed_max)

    def move(fraction: float) -> None:
        target = amplitude * fraction * share
        add(max(float(np.max(np.abs(target - knots_u[-1]))) / speed, 0.05), target, a)

    add(0.3 + 500.0 * float(np.max(np.abs(a))), zero, a)  # anchors in, at home
    move(1.0)
    add(rng.uniform(0.05, p.bench_hold_max), knots_u[-1], a)  # hold at the top
    move(rng.uniform(0.2, 0.8))  # a partial reversal
    add(rng.uniform(0.05, p.bench_hold_max), knots_u[-1], a)
    move(rng.uniform(0.5, 1.0))
    move(0.0)  # home
    add(0.3 + 500.0 * float(np.max(np.abs(a))), zero, zero)  # anchors back


def simulate_session(
    unit: DriveUnit,
    protocol: ProtocolParams,
    session_id: str,
    rng: np.random.Generator,
) -> Session:
    """One simulated calibration session of every bracket of ``unit``.

    Parameters
    ----------
    unit : DriveUnit
        The brackets and their drift statistics.
    protocol : ProtocolParams
    session_id : str
    rng : numpy.random.Generator
        Source of the motion, the session conditions and all noise.

    Returns
    -------
    Session
        With counts, status, reference and true tensions (ascending cable order), and the
        known-state mask (true only where every rig is at rest).
    """
    layout = ChannelLayout(len(unit.brackets))
    n = int(round(protocol.duration * protocol.sample_rate))
    time = np.arange(n) / protocol.sample_rate
    voltage = np.empty((n, layout.n_channels))
    tension = np.empty((n, layout.n_channels))
    conditions = []
    u_all, a_all, known = _rig_motion(protocol, time, layout.n_brackets, rng)
    for k, params in enumerate(unit.brackets):
        u, stretch = u_all[:, k], protocol.rest_stretch + a_all[:, k]
        pair = np.column_stack(
            [band_tension(protocol, stretch + u), band_tension(protocol, stretch - u)]
        )
        cond = draw_session_conditions(unit.drift, rng)
        conditions.append(cond)
        strain = strain_from_tension(params, pair, time, cond)
        g = layout.bracket_gauges[k]
        voltage[:, g[0] : g[1] + 1] = voltage_from_strain(params, strain, rng)
        ia, ib = layout.bracket_tension_index[k]
        tension[:, ia], tension[:, ib] = pair[:, 0], pair[:, 1]
    counts, status = counts_from_voltage(voltage)
    reference = tension + rng.normal(0.0, protocol.reference_noise_rms, tension.shape)
    return Session(
        session_id=session_id,
        time=time,
        counts=counts,
        status=status,
        tension_ref=reference,
        known_state=known,
        tension_true=tension,
        metadata={
            "simulated": True,
            "rest_tension_N": protocol.rest_tension(),
            "offset_strain": [list(c.offset_strain) for c in conditions],
        },
    )


def simulate_protocol(
    unit: DriveUnit | None = None,
    protocol: ProtocolParams | None = None,
    *,
    seed: int = 0,
    first_session: int = 1,
    progress=None,
) -> list[Session]:
    """All sessions of the calibration protocol, seeded; ``progress(done, total)`` after each
    session.

    Parameters
    ----------
    unit : DriveUnit, optional
        Defaults to ``make_drive_unit(seed=seed)``.
    protocol : ProtocolParams, optional
        Defaults to ``ProtocolParams()`` (nine 60 s sessions at 1 kHz).
    seed : int
        Seed of the session draws; the same seed gives the same sessions.
    first_session : int
        Number of the first session id (``session01`` by default).

    Returns
    -------
    list of Session
        Ids ``session{NN}``.
    """
    unit = make_drive_unit(seed=seed) if unit is None else unit
    protocol = ProtocolParams() if protocol is None else protocol
    seqs = np.random.SeedSequence([seed, first_session]).spawn(protocol.n_sessions)
    sessions = []
    for i in range(protocol.n_sessions):
        rng = np.random.default_rng(seqs[i])
        sessions.append(simulate_session(unit, protocol, f"session{first_session + i:02d}", rng))
        if progress is not None:
            progress(i + 1, protocol.n_sessions)
    return sessions
