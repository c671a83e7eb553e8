"""Measurements: one synchronized sample (:class:`Frame`) and a session (:class:`Recording`).

A :class:`Recording` is metadata plus named streams, each with its own time base (the gauges
run at 1 kHz, the tracker at 20 Hz, the truth at its solve knots). Arrays are SI (m, N, N m,
rad, s) and named without unit suffixes; files are the one session format below, shared by
twin sessions, calibration sessions and runtime logs. :meth:`Recording.frames` replays it as
synchronized :class:`Frame` objects in time order, sample-and-hold: what a live loop sees.

HDF5 session format (``format`` = ``"ccrobot.recording"``, ``format_version`` = 2)::

    /                 attrs: format, format_version, kind (e.g. "twin_session",
                      "calibration_session", "runtime_log"), meta (a JSON object);
                      written last: n_samples (JSON: stream -> sample count) and
                      complete = True (the completion mark: a file without it is refused)
    /<stream>/time    (n,) float64 [s], finite, strictly increasing
    /<stream>/<name>  (n, *tail) with the tail, dtype kind and unit of :data:`SCHEMA`
                      (attribute ``unit`` on every dataset)

The loader checks every declared shape and dtype before it reads a byte, and refuses external
links, soft links, external storage and virtual datasets (the HDF5 reading and writing is
in the private :mod:`ccrobot._recording_hdf5`). See docs/twin.md.

Conventions (frames, units, signs): docs/conventions.md

>>> import numpy as np
>>> rec = Recording("runtime_log", {
...     "gauges": Stream([0.0, 0.001, 0.002], {"tension": np.full((3, 8), 0.3)}),
...     "tracker": Stream([0.0015], {"T_base_tip": np.eye(4)[None]}),
... })
>>> [(f.time, f.stamps["tracker"]) for f in rec.frames()]
[(0.0, nan), (0.001, nan), (0.0015, 0.0015), (0.002, 0.0015)]
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ccrobot._recording_hdf5 import read_recording, write_recording

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "SCHEMA",
    "Frame",
    "Recording",
    "Stage",
    "StageResult",
    "Stream",
    "read_recording",
    "write_recording",
]

FORMAT = "ccrobot.recording"
FORMAT_VERSION = 2
#: Largest number of samples a stream may declare, and bytes a dataset may declare.
MAX_SAMPLES = 10**9
MAX_DATASET_BYTES = 8 * 2**30
#: Largest size of an axis declared "any" (None) in :data:`SCHEMA`.
MAX_AXIS = 4096
CHANNELS = (2, 4, 6, 8)


@dataclass(frozen=True)
class Spec:
    """One dataset: trailing shape (int, a tuple of allowed sizes, or None: 1..MAX_AXIS),
    allowed numpy dtype kinds, unit, meaning."""

    tail: tuple
    kinds: str
    unit: str
    doc: str


_F, _I, _B = "f", "iuf", "b"  # dtype kinds: float; integer or float (NaN: missing); bool
#: stream -> dataset -> :class:`Spec`. Cable and gauge axes are C1..C8 / gauge 1..8 (fewer for a
#: calibration rig with 1-3 brackets); poses are ``T_base_tip`` (4, 4); wrenches (Fx, Fy, Fz,
#: Mx, My, Mz) in the F/T sensor frame of the robot file.
SCHEMA: dict[str, dict[str, Spec]] = {
    "command": {
        "capstan_travel": Spec((4,), _F, "m", "commanded cable travel of capstans 1-4"),
        "travel": Spec((), _F, "m", "nominal travel u of the protocol"),
        "direction": Spec((), "i", "1", "+1 pulling in, -1 paying out, 0 at rest"),
    },
    "gauges": {
        "counts": Spec((CHANNELS,), _I, "count", "EL3164 process values (NaN: missing)"),
        "status": Spec((CHANNELS,), "iu", "1", "EL3164 status words"),
        "tension": Spec((CHANNELS,), _F, "N", "calibrated tension estimate (NaN: flagged)"),
        "known_state": Spec((), _B, "1", "robot or rig at its known rest state"),
    },
    "reference": {"tension": Spec((CHANNELS,), _F, "N", "reference sensor (NaN: none)")},
    "encoder": {
        "capstan_travel": Spec((4,), _F, "m", "encoder cable travel of capstans 1-4"),
        "counts": Spec((4,), "i", "count", "encoder counts"),
    },
    "ft": {
        "wrench": Spec((6,), _F, "N, N m", "F/T reading (Fx, Fy, Fz, Mx, My, Mz)"),
        "saturated": Spec((6,), _B, "1", "axis out of range (clipped)"),
    },
    "tracker": {"T_base_tip": Spec((4, 4), _F, "m", "tracked tip pose in the base frame")},
    "truth": {
        "travel": Spec((), _F, "m", "nominal travel u at the knot"),
        "unloading": Spec((), _B, "1", "friction direction of the knot"),
        "tension": Spec((CHANNELS,), _F, "N", "true cable tension"),
        "T_base_tip": Spec((4, 4), _F, "m", "true tip pose"),
        "ring_position": Spec((None, 3), _F, "m", "backbone points: base, beam tips, tip"),
        "base_wrench": Spec((6,), _F, "N, N m", "true base wrench, F/T frame"),
        "cable_length_change": Spec((8,), _F, "m", "path length change of C1..C8"),
        "status": Spec((), "iu", "1", "0 converged"),
        "contact_force": Spec((3,), _F, "N", "true contact force on the robot, base frame"),
        "contact_s": Spec((), _F, "m", "true contact arc length (NaN: no contact)"),
        "contact_theta": Spec((), _F, "rad", "true contact material angle (NaN: none)"),
        "in_contact": Spec((), _B, "1", "a contact (or the calibrated weight) loads the robot"),
    },
    # the contact estimator's output (ccrobot.estimation.ContactEstimate), one sample per
    # update; status codes: ccrobot.estimation.EstimateStatus (docs/perception.md)
    "estimate": {
        "force": Spec((3,), _F, "N", "estimated contact force, base frame (NaN: none)"),
        "force_std": Spec((3,), _F, "N", "standard deviation of each force component"),
        "s": Spec((), _F, "m", "estimated contact arc length (NaN: no contact / unknown)"),
        "s_low": Spec((), _F, "m", "lower end of the 95 % interval of s (NaN: none)"),
        "s_high": Spec((), _F, "m", "upper end of the 95 % interval of s (NaN: none)"),
        "theta": Spec((), _F, "rad", "estimated material angle (NaN: not observable)"),
        "contact": Spec((), _B, "1", "a contact force above the noise threshold"),
        "observable": Spec((), _B, "1", "the location is pinned down (narrow interval)"),
        "T_base_tip": Spec((4, 4), _F, "m", "estimated tip pose with the estimated contact"),
        "status": Spec((), "iu", "1", "EstimateStatus code (0 ok)"),
        "valid": Spec((), _B, "1", "usable estimate (status ok or no_contact)"),
        "residual_force": Spec((3,), _F, "N", "step-1 force F/T - W T, base frame (NaN: none)"),
        "force_cov": Spec((3, 3), _F, "N^2", "covariance of the force (NaN: none)"),
    },
}

# Frame field <- (stream, dataset)
_FRAME_FIELDS = {
    "tension": ("gauges", "tension"),
    "gauge_counts": ("gauges", "counts"),
    "gauge_status": ("gauges", "status"),
    "known_state": ("gauges", "known_state"),
    "tension_ref": ("reference", "tension"),
    "capstan_travel_command": ("command", "capstan_travel"),
    "capstan_travel": ("encoder", "capstan_travel"),
    "wrench": ("ft", "wrench"),
    "wrench_saturated": ("ft", "saturated"),
    "T_base_tip": ("tracker", "T_base_tip"),
}


def _readonly(a: Any) -> np.ndarray:
    a = np.array(a)  # a private copy: never alias the caller's array
    a.flags.writeable = False
    return a


def _tail_ok(spec_tail: tuple, tail: tuple) -> bool:
    if len(spec_tail) != len(tail):
        return False
    for want, got in zip(spec_tail, tail, strict=True):
        if want is None:
            if not 1 <= got <= MAX_AXIS:
                return False
        elif isinstance(want, tuple):
            if got not in want:
                return False
        elif got != want:
            return False
    return True


def _tail_text(spec_tail: tuple) -> str:
    parts = ["n"]
    for want in spec_tail:
        if want is None:
            parts.append(f"1..{MAX_AXIS}")
        elif isinstance(want, tuple):
            parts.append("|".join(map(str, want)))
        else:
            parts.append(str(want))
    return "(" + ", ".join(parts) + ")"


def _check_declared(where: str, stream: str, name: str, shape: tuple, kind: str) -> None:
    """Shape and dtype kind of /stream/name against the schema (no data needed)."""
    path = f"{where}: /{stream}/{name}"
    if name == "time":
        tail, kinds = (), "f"
    else:
        if name not in SCHEMA[stream]:
            raise ValueError(
                f"{path}: unknown dataset; allowed in /{stream}: time, "
                + ", ".join(SCHEMA[stream])
            )
        spec = SCHEMA[stream][name]
        tail, kinds = spec.tail, spec.kinds
    if len(shape) < 1 or not _tail_ok(tail, tuple(shape[1:])):
        raise ValueError(f"{path}: shape {tuple(shape)}: must be {_tail_text(tail)}")
    if not 0 <= shape[0] <= MAX_SAMPLES:
        raise ValueError(f"{path}: {shape[0]} samples: must lie in [0, {MAX_SAMPLES}]")
    if kind not in kinds:
        raise ValueError(f"{path}: dtype kind {kind!r}: must be one of {list(kinds)}")


@dataclass(frozen=True, eq=False)
class Stream:
    """One stream of a recording: its own time base and named arrays sampled on it.

    Parameters
    ----------
    time : array_like, shape (n,)
        Sample times [s], finite, strictly increasing (n >= 1).
    data : mapping of str to array_like, each of shape (n, ...)
        Arrays named as in :data:`SCHEMA` (SI units). Stored as read-only copies.
    """

    time: np.ndarray
    data: Mapping[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if np.asarray(self.time).dtype.kind not in "iuf":
            raise ValueError(
                f"Stream.time: dtype {np.asarray(self.time).dtype}: must be numbers of seconds "
                "(not bool or text)"
            )
        t = np.asarray(self.time, dtype=float)
        if t.ndim != 1 or t.size < 1:
            raise ValueError(f"Stream.time: shape {t.shape}: must be (n,) with n >= 1")
        if not np.all(np.isfinite(t)):
            i = int(np.argmax(~np.isfinite(t)))
            raise ValueError(f"Stream.time: sample {i} is {t[i]!r}: must be finite")
        d = np.diff(t)
        if np.any(d <= 0):
            i = int(np.argmax(d <= 0)) + 1
            raise ValueError(
                f"Stream.time must be strictly increasing; sample {i} is {t[i]!r} s after "
                f"{t[i - 1]!r} s"
            )
        data = {}
        for name, a in self.data.items():
            a = _readonly(a)
            if a.ndim == 0 or a.shape[0] != t.size:
                raise ValueError(
                    f"Stream.data[{name!r}]: shape {a.shape}: first axis must be {t.size} "
                    "(one row per time sample)"
                )
            data[name] = a
        object.__setattr__(self, "time", _readonly(t))
        object.__setattr__(self, "data", data)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.time if name == "time" else self.data[name]

    def __contains__(self, name: str) -> bool:
        return name == "time" or name in self.data


@dataclass(frozen=True, eq=False)
class Frame:
    """One synchronized sample: the latest reading of every source at ``time`` (SI).

    A field is None when its source is absent or has not produced a sample yet.

    Attributes
    ----------
    time : float
        Frame time [s].
    stamps : dict of str to float
        Per stream: time of the sample held in this frame [s] (NaN: none yet).
    tension : ndarray, shape (C,), optional
        Calibrated cable tensions C1..C8 [N] (NaN: flagged).
    gauge_counts, gauge_status : ndarray, shape (C,), optional
        EL3164 process values and status words of gauges 1..C.
    known_state : bool, optional
        Robot or rig at its known rest state.
    tension_ref : ndarray, shape (C,), optional
        Reference tension sensor [N].
    capstan_travel_command, capstan_travel : ndarray, shape (4,), optional
        Commanded and encoder cable travel of capstans 1-4 [m].
    wrench : ndarray, shape (6,), optional
        F/T reading (Fx, Fy, Fz [N], Mx, My, Mz [N m]) in the sensor frame.
    wrench_saturated : ndarray of bool, shape (6,), optional
    T_base_tip : ndarray, shape (4, 4), optional
        Tracked tip pose in the base frame [m].
    truth : dict of str to ndarray, optional
        The held truth sample (simulated recordings only), names as in ``SCHEMA["truth"]``.
    """

    time: float
    stamps: dict = field(default_factory=dict)
    tension: np.ndarray | None = None
    gauge_counts: np.ndarray | None = None
    gauge_status: np.ndarray | None = None
    known_state: bool | None = None
    tension_ref: np.ndarray | None = None
    capstan_travel_command: np.ndarray | None = None
    capstan_travel: np.ndarray | None = None
    wrench: np.ndarray | None = None
    wrench_saturated: np.ndarray | None = None
    T_base_tip: np.ndarray | None = None
    truth: dict | None = None

    def __post_init__(self) -> None:
        if isinstance(self.time, bool | np.bool_) or not isinstance(self.time, int | float | np.number):
            raise ValueError(f"Frame.time = {self.time!r}: must be a number of seconds")
        if not math.isfinite(self.time):
            raise ValueError(f"Frame.time = {self.time!r}: must be finite")
        for name, (stream, key) in _FRAME_FIELDS.items():
            v = getattr(self, name)
            if v is None or name == "known_state":
                continue
            tail = SCHEMA[stream][key].tail
            if not _tail_ok(tail, np.shape(v)):
                raise ValueError(f"Frame.{name}: shape {np.shape(v)}: must be {tail}")


@dataclass(frozen=True, eq=False)
class Recording:
    """A session: metadata and named :class:`Stream` objects, validated against :data:`SCHEMA`.

    Parameters
    ----------
    kind : str
        What the recording is (``"twin_session"``, ``"calibration_session"``,
        ``"runtime_log"``); consumers check it.
    streams : mapping of str to Stream
        Stream names and dataset names from :data:`SCHEMA`.
    meta : dict
        JSON-serialisable metadata (provenance, protocol, seed; designer-unit keys such as
        ``load_g`` are allowed here: it is written to files as is).
    """

    kind: str
    streams: Mapping[str, Stream]
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.kind, str) or not self.kind:
            raise ValueError(f"Recording.kind = {self.kind!r}: must be a non-empty string")
        for name, s in self.streams.items():
            if name not in SCHEMA:
                raise ValueError(
                    f"Recording: unknown stream {name!r}; allowed: {', '.join(SCHEMA)}"
                )
            if not isinstance(s, Stream):
                raise ValueError(f"Recording: stream {name!r} must be a Stream, got {type(s)}")
            for key, a in s.data.items():
                _check_declared("Recording", name, key, a.shape, a.dtype.kind)
        try:
            meta = json.loads(json.dumps(self.meta))
        except (TypeError, ValueError) as e:
            raise ValueError(f"Recording.meta must be JSON-serialisable: {e}") from None
        object.__setattr__(self, "streams", dict(self.streams))
        object.__setattr__(self, "meta", meta)

    def __getitem__(self, name: str) -> Stream:
        return self.streams[name]

    def frames(self, clock: str | None = None) -> Iterator[Frame]:
        """Synchronized frames in time order, sample-and-hold.

        Parameters
        ----------
        clock : str, optional
            Emit one frame per sample of this stream; default: one per distinct sample time
            of any stream (ties give one frame holding every sample at that time).

        Yields
        ------
        Frame
            Each field holds its stream's latest sample at or before the frame time.
        """
        names = list(self.streams)
        if clock is not None and clock not in self.streams:
            raise ValueError(f"clock = {clock!r}: not a stream of this recording ({names})")
        all_t = np.concatenate([s.time for s in self.streams.values()])
        times = self.streams[clock].time if clock is not None else np.unique(all_t)
        idx = {n: np.searchsorted(self.streams[n].time, times, side="right") - 1 for n in names}
        for k, t in enumerate(times):
            stamps, kw = {}, {}
            for n in names:
                i = int(idx[n][k])
                s = self.streams[n]
                stamps[n] = float(s.time[i]) if i >= 0 else math.nan
                if i >= 0 and n == "truth":
                    kw["truth"] = {key: a[i] for key, a in s.data.items()}
            for fname, (stream, key) in _FRAME_FIELDS.items():
                s = self.streams.get(stream)
                i = int(idx[stream][k]) if s is not None else -1
                if i >= 0 and key in s.data:
                    v = s.data[key][i]
                    kw[fname] = bool(v) if fname == "known_state" else v
            yield Frame(float(t), stamps, **kw)


@runtime_checkable
class StageResult(Protocol):
    """What a :class:`Stage` returns for one frame.

    ``status`` is the stage's own code (one code set per stage and stream, listed in
    docs/conventions.md), ``valid`` whether the result may be used, ``reason`` why not
    (empty when valid), and ``as_row()`` the fields of the stage's stream in
    :data:`SCHEMA` (what a log or ``ccrobot estimate`` writes).
    """

    status: int
    valid: bool
    reason: str

    def as_row(self) -> dict: ...


@runtime_checkable
class Stage(Protocol):
    """Anything that turns a :class:`Frame` into a result: tension from gauges, shape,
    contact, a controller's command. It knows nothing of threads or clocks (the runtime
    schedules it inline, on a thread or in a process), never raises for a bad frame (its
    result says why), and keeps only the state it needs from frame to frame (a warm start,
    a tare), which ``reset()`` forgets.

    Implemented by ``ccrobot.estimation.ContactEstimator`` (``ContactEstimate``) and
    ``ccrobot.estimation.ShapeStage`` (the shape from ``frame.tension``).
    """

    def reset(self) -> None: ...

    def update(self, frame: Frame) -> StageResult: ...

