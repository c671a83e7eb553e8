"""Sessions of the simulated bench: :class:`ccrobot.frames.Recording` objects of kind
``"twin_session"``, in the one session format of :mod:`ccrobot.frames` (SI, format 2).

Streams and datasets (SI; names and units in :data:`ccrobot.frames.SCHEMA`)::

    command   time (n,)  capstan_travel (n, 4) m  travel (n,) m  direction (n,) int8
    gauges    time (n,)  tension (n, 8) N, calibrated estimate (NaN: flagged)
              known_state (n,) bool  [counts (n, 8)  status (n, 8): absent when noise-free]
    encoder   time (n,)  capstan_travel (n, 4) m  counts (n, 4)
    ft        time (n,)  wrench (n, 6) N, N m (sensor frame)  saturated (n, 6) bool
    tracker   time (m,)  T_base_tip (m, 4, 4) m
    truth     time (k,) knots  travel (k,) m  unloading (k,) bool  tension (k, 8) N
              T_base_tip (k, 4, 4)  ring_position (k, R, 3) m (base, beam tips, tip)
              base_wrench (k, 6) N, N m  cable_length_change (k, 8) m  status (k,) (0 converged)
              [contact_force (k, 3) N  contact_s (k,) m (NaN: none)  contact_theta (k,) rad
              in_contact (k,) bool: the contact truth, absent from older sessions]

``meta`` holds ``protocol``, ``case``, ``robot``, ``load_g``, ``plane_deg``, ``seed``,
``sensor_noise``, ``pretension_N``, ``tip_force_N`` (3,), ``gravity`` (3,), ``truth`` (the
truth model's parameters) and ``description``. Every stream is in the robot base frame; F/T
in the sensor frame of the robot file.

Format-1 files (``format`` = ``"ccrobot.twin.session"``, millimetres, the layout before the
common format) are still read: :func:`load_session` converts them to SI.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ccrobot.frames import Recording, Stream, read_recording, write_recording
from ccrobot.units import MM

__all__ = ["KIND", "load_session", "make_session", "validate_session", "write_session"]

KIND = "twin_session"
REQUIRED: dict[str, tuple[str, ...]] = {
    "command": ("capstan_travel", "travel", "direction"),
    "gauges": ("tension", "known_state"),
    "encoder": ("capstan_travel", "counts"),
    "ft": ("wrench", "saturated"),
    "tracker": ("T_base_tip",),
    "truth": (
        "travel",
        "unloading",
        "tension",
        "T_base_tip",
        "ring_position",
        "base_wrench",
        "cable_length_change",
        "status",
    ),
}
OPTIONAL = {
    "gauges": ("counts", "status"),
    # the contact truth (older sessions lack it)
    "truth": ("contact_force", "contact_s", "contact_theta", "in_contact"),
}
META_KEYS = (
    "protocol",
    "case",
    "robot",
    "load_g",
    "plane_deg",
    "seed",
    "sensor_noise",
    "pretension_N",
    "tip_force_N",
    "gravity",
    "truth",
    "description",
)


def validate_session(rec: Recording, where: str = "session") -> Recording:
    """Raise ValueError naming what is wrong (kind, metadata, stream, dataset, samples)."""
    if rec.kind != KIND:
        raise ValueError(f"{where}: kind = {rec.kind!r}: must be {KIND!r}")
    missing = [k for k in META_KEYS if k not in rec.meta]
    if missing:
        raise ValueError(f"{where}: missing metadata {', '.join(missing)}")
    for group, names in REQUIRED.items():
        if group not in rec.streams:
            raise ValueError(f"{where}: missing stream /{group}")
        s = rec[group]
        for name in names:
            if name not in s.data:
                raise ValueError(f"{where}: missing dataset /{group}/{name}")
        allowed = set(names) | set(OPTIONAL.get(group, ()))
        for name in s.data:
            if name not in allowed:
                raise ValueError(f"{where}: unknown dataset /{group}/{name}")
            a = s.data[name]
            cables = group in ("gauges", "truth") and name in ("tension", "counts", "status")
            if cables and a.ndim == 2 and a.shape[1:] != (8,):
                raise ValueError(f"{where}: /{group}/{name} has shape {a.shape}: must be (n, 8)")
        if s.time.size < 2:
            raise ValueError(f"{where}: /{group}/time has {s.time.size} samples: must be >= 2")
    _check_plausible(rec, where)
    return rec


#: Gauge tensions a session may hold [N]: a little below zero is noise, far below is a
#: fault (a cable cannot push), above is beyond any cable of these robots.
TENSION_RANGE = (-0.5, 1000.0)


def _check_plausible(rec: Recording, where: str) -> None:
    """Refuse measurements no sensor can give: a measured stream without one finite sample,
    gauge tensions outside :data:`TENSION_RANGE` (the first one named, and the count)."""
    for group, name in (("gauges", "tension"), ("ft", "wrench")):
        a = rec[group][name]
        if not np.isfinite(a).any():
            raise ValueError(
                f"{where}: /{group}/{name}: all {a.shape[0]} samples are NaN or infinite: "
                "nothing to estimate from"
            )
    a = rec["gauges"]["tension"]
    lo, hi = TENSION_RANGE
    bad = np.isfinite(a) & ((a < lo) | (a > hi))
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise ValueError(
            f"{where}: /gauges/tension[{i}, {j}] = {a[i, j]:.6g} N (cable C{j + 1} at "
            f"{rec['gauges'].time[i]:.6g} s): must lie in [{lo:g}, {hi:g}] N "
            f"({int(bad.sum())} samples outside; a gauge fault or a bad calibration?)"
        )


def make_session(meta: dict[str, Any], streams: dict[str, dict[str, Any]]) -> Recording:
    """A validated twin session from metadata and one dict of SI arrays per stream
    (each with its ``time`` [s])."""
    built = {}
    for name, d in streams.items():
        if "time" not in d:
            raise ValueError(f"session: missing dataset /{name}/time")
        built[name] = Stream(d["time"], {k: v for k, v in d.items() if k != "time"})
    return validate_session(Recording(KIND, built, meta))


def write_session(session: Recording, path: str | Path) -> Path:
    """Write a twin session (format 2, SI); returns the path."""
    return write_recording(validate_session(session), path)


# format 1 (mm, N mm): group -> dataset -> (trailing shape, new name, factor to SI or None)
_V1 = {
    "command": {
        "time_s": ((), "time", 1.0),
        "capstan_travel_mm": ((4,), "capstan_travel", MM),
        "travel_mm": ((), "travel", MM),
        "direction": ((), "direction", None),
    },
    "gauges": {
        "time_s": ((), "time", 1.0),
        "tension_N": ((8,), "tension", 1.0),
        "known_state": ((), "known_state", None),
        "counts": ((8,), "counts", None),
        "status": ((8,), "status", None),
    },
    "encoder": {
        "time_s": ((), "time", 1.0),
        "capstan_travel_mm": ((4,), "capstan_travel", MM),
        "counts": ((4,), "counts", None),
    },
    "ft": {
        "time_s": ((), "time", 1.0),
        "force_N": ((3,), "force", 1.0),
        "moment_Nmm": ((3,), "moment", MM),
        "saturated": ((6,), "saturated", None),
    },
    "tracker": {
        "time_s": ((), "time", 1.0),
        "tip_position_mm": ((3,), "position", MM),
        "tip_rotation": ((3, 3), "rotation", None),
    },
    "truth": {
        "time_s": ((), "time", 1.0),
        "travel_mm": ((), "travel", MM),
        "unloading": ((), "unloading", None),
        "tension_N": ((8,), "tension", 1.0),
        "tip_position_mm": ((3,), "position", MM),
        "tip_rotation": ((3, 3), "rotation", None),
        "ring_position_mm": (None, "ring_position", MM),
        "base_force_N": ((3,), "force", 1.0),
        "base_moment_Nmm": ((3,), "moment", MM),
        "cable_length_change_mm": ((8,), "cable_length_change", MM),
        "status": ((), "status", None),
    },
}


def _pose(position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    T = np.zeros((len(position), 4, 4))
    T[:, :3, :3] = rotation
    T[:, :3, 3] = position
    T[:, 3, 3] = 1.0
    return T


def _load_v1(h: Any, where: str) -> Recording:
    """Format 1 (mm, ``/group/name_unit``) -> SI; shapes checked before reading (``h``: a
    :class:`ccrobot.hdf5.HDF5Reader`)."""
    ver = h.attr("format_version")
    if ver != 1:
        raise ValueError(f"{where}: format_version = {ver!r}: format 1 files must say 1")
    streams = {}
    for group, spec in _V1.items():
        if not h.has(group) or not h.is_group(group):
            raise ValueError(f"{where}: /{group}: missing, or not a group (links refused)")
        raw = {}
        for name in h.names(group):
            if name not in spec:
                raise ValueError(f"{where}: unknown dataset /{group}/{name}")
            d = h.dataset(f"{group}/{name}")
            tail = spec[name][0]
            if tail is None:  # ring positions (n, R, 3)
                shape_ok = len(d.shape) == 3 and 1 <= d.shape[1] <= 4096 and d.shape[2] == 3
            else:
                shape_ok = len(d.shape) >= 1 and tuple(d.shape[1:]) == tail
            if not shape_ok or d.shape[0] > 10**9:
                raise ValueError(
                    f"{where}: /{group}/{name} has shape {d.shape}: must be (n, *{tail or '(R, 3)'})"
                )
            h.check_read(f"{group}/{name}")
        for name in h.names(group):
            new, scale = spec[name][1], spec[name][2]
            a = h.read(f"{group}/{name}")
            raw[new] = a if scale in (None, 1.0) else a * scale
        if "force" in raw:
            raw["wrench" if group == "ft" else "base_wrench"] = np.concatenate(
                [raw.pop("force"), raw.pop("moment")], axis=1
            )
        if "position" in raw:
            raw["T_base_tip"] = _pose(raw.pop("position"), raw.pop("rotation"))
        streams[group] = raw
    meta = {}
    for k in META_KEYS:
        v = h.attr(k)
        if v is not None:
            meta[k] = v
    if isinstance(meta.get("truth"), str):
        meta["truth"] = json.loads(meta["truth"])
    meta["converted_from"] = "ccrobot.twin.session format 1 (mm)"
    try:
        return make_session(meta, streams)
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None


def load_session(path: str | Path) -> Recording:
    """Read and validate a twin session file (format 2, or format 1 converted to SI)."""
    from ccrobot.hdf5 import open_hdf5

    path = Path(path)
    where = f"session file {str(path)!r}"
    if path.is_file():
        with open_hdf5(path, what="session file") as h:
            if h.attr("format") == "ccrobot.twin.session":
                return _load_v1(h, where)
    return validate_session(read_recording(path, kind=KIND), where)
