"""Session files of the simulated bench (HDF5), and their validating loader.

Layout (``format`` = "ccrobot.twin.session", ``format_version`` = 1; root attributes hold the
metadata: ``protocol``, ``case``, ``robot``, ``load_g``, ``plane_deg``, ``seed``,
``sensor_noise``, ``pretension_N``, ``tip_force_N`` (3,), ``gravity`` (3,), ``truth`` (JSON of
the truth model's parameters), ``description``)::

    /command   time_s (n,)  capstan_travel_mm (n, 4)  travel_mm (n,)  direction (n,) int8
               (+1 pulling in, -1 paying out, 0 at rest)
    /gauges    time_s (n,)  tension_N (n, 8) calibrated estimate, C1..C8 (NaN: flagged)
               [counts (n, 8)  status (n, 8): EL3164, absent in a noise-free session]
               known_state (n,) bool: robot at home with the pretension
    /encoder   time_s (n,)  capstan_travel_mm (n, 4)  counts (n, 4)
    /ft        time_s (n,)  force_N (n, 3)  moment_Nmm (n, 3)  saturated (n, 6) bool
    /tracker   time_s (m,)  tip_position_mm (m, 3)  tip_rotation (m, 3, 3)
    /truth     time_s (k,) knots of the truth trajectory  travel_mm (k,)  unloading (k,) bool
               tension_N (k, 8)  tip_position_mm (k, 3)  tip_rotation (k, 3, 3)
               ring_position_mm (k, R, 3) backbone points (base, beam tips, tip)
               base_force_N (k, 3)  base_moment_Nmm (k, 3)  cable_length_change_mm (k, 8)
               status (k,) int (0 converged)

Every stream is in the robot base frame; F/T in the sensor frame of the robot file.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

FORMAT = "ccrobot.twin.session"
FORMAT_VERSION = 1

# group -> dataset -> trailing shape (None: any), dtype kind
SCHEMA: dict[str, dict[str, tuple]] = {
    "command": {"time_s": (), "capstan_travel_mm": (4,), "travel_mm": (), "direction": ()},
    "gauges": {"time_s": (), "tension_N": (8,), "known_state": ()},
    "encoder": {"time_s": (), "capstan_travel_mm": (4,), "counts": (4,)},
    "ft": {"time_s": (), "force_N": (3,), "moment_Nmm": (3,), "saturated": (6,)},
    "tracker": {"time_s": (), "tip_position_mm": (3,), "tip_rotation": (3, 3)},
    "truth": {
        "time_s": (),
        "travel_mm": (),
        "unloading": (),
        "tension_N": (8,),
        "tip_position_mm": (3,),
        "tip_rotation": (3, 3),
        "ring_position_mm": None,
        "base_force_N": (3,),
        "base_moment_Nmm": (3,),
        "cable_length_change_mm": (8,),
        "status": (),
    },
}
OPTIONAL = {"gauges": {"counts": (8,), "status": (8,)}}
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


@dataclass(frozen=True, eq=False)
class TwinSession:
    """One simulated experiment: metadata and one dict of arrays per stream (see module)."""

    meta: dict[str, Any]
    streams: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        validate(self.meta, self.streams, "session")

    def __getitem__(self, group: str) -> dict[str, np.ndarray]:
        return self.streams[group]


def validate(meta: dict, streams: dict, where: str) -> None:
    """Raise ValueError naming what is wrong (missing group/dataset, shape, time order)."""
    missing = [k for k in META_KEYS if k not in meta]
    if missing:
        raise ValueError(f"{where}: missing metadata {', '.join(missing)}")
    for group, spec in SCHEMA.items():
        if group not in streams:
            raise ValueError(f"{where}: missing group /{group}")
        g = streams[group]
        allowed = dict(spec, **OPTIONAL.get(group, {}))
        for name in g:
            if name not in allowed:
                raise ValueError(f"{where}: unknown dataset /{group}/{name}")
        t = np.asarray(g.get("time_s", []))
        for name in spec:
            if name not in g:
                raise ValueError(f"{where}: missing dataset /{group}/{name}")
        for name, tail in allowed.items():
            if name not in g:
                continue
            a = np.asarray(g[name])
            if a.ndim == 0 or a.shape[0] != t.shape[0]:
                raise ValueError(
                    f"{where}: /{group}/{name} has shape {a.shape}: its first axis "
                    f"must match /{group}/time_s ({t.shape[0]} samples)"
                )
            if tail is not None and a.shape[1:] != tail:
                raise ValueError(
                    f"{where}: /{group}/{name} has shape {a.shape}: must be "
                    f"(n, {', '.join(map(str, tail))})"
                    if tail
                    else f"{where}: /{group}/{name} has shape {a.shape}: must be (n,)"
                )
        if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)):
            raise ValueError(f"{where}: /{group}/time_s must be 1-D, finite, >= 2 samples")
        d = np.diff(t)
        if np.any(d <= 0):
            i = int(np.argmax(d <= 0)) + 1
            raise ValueError(
                f"{where}: /{group}/time_s must be strictly increasing; sample {i} "
                f"is {t[i]!r} s after {t[i - 1]!r} s"
            )


def write_session(session: TwinSession, path: str | Path) -> Path:
    """Write ``session`` to an HDF5 file (gzip-compressed datasets); returns the path."""
    import h5py

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(path, "w") as f:
        f.attrs["format"] = FORMAT
        f.attrs["format_version"] = FORMAT_VERSION
        for k in META_KEYS:
            v = session.meta[k]
            f.attrs[k] = json.dumps(v) if isinstance(v, dict) else v
        for group, data in session.streams.items():
            g = f.create_group(group)
            for name, arr in data.items():
                g.create_dataset(name, data=np.asarray(arr), compression="gzip")
    return path


def load_session(path: str | Path) -> TwinSession:
    """Read and validate a session file; a ValueError names the file and what is wrong."""
    import h5py

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"session file {str(path)!r} does not exist")
    where = f"session file {str(path)!r}"
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise ValueError(f"{where}: not an HDF5 file ({e})") from None
    with f:
        fmt = f.attrs.get("format")
        if fmt != FORMAT:
            raise ValueError(f"{where}: attribute format = {fmt!r}: must be {FORMAT!r}")
        ver = f.attrs.get("format_version")
        if ver != FORMAT_VERSION:
            raise ValueError(
                f"{where}: format_version = {ver!r}: only {FORMAT_VERSION} is supported"
            )
        meta = {}
        for k in META_KEYS:
            if k in f.attrs:
                v = f.attrs[k]
                v = v.item() if hasattr(v, "item") and np.ndim(v) == 0 else v
                meta[k] = np.asarray(v).tolist() if isinstance(v, np.ndarray) else v
        if isinstance(meta.get("truth"), str):
            meta["truth"] = json.loads(meta["truth"])
        streams = {g: {n: f[g][n][()] for n in f[g]} for g in f if isinstance(f[g], h5py.Group)}
    validate(meta, streams, where)
    return TwinSession(meta, streams)
