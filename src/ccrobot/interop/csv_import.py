"""A lab's own CSV recording to a session, by a column map (TOML): column, unit, stream.

The column map names, for every column of the CSV, the dataset it fills and its unit::

    kind = "imported_session"          # optional
    needs = ["estimate", "identify"]   # optional: the streams those commands read must be mapped
    ignore = ["comment"]               # optional: columns deliberately left out

    [meta]                             # the session's metadata (robot, tip_force_N, ...)
    robot = "dual"
    tip_force_N = [0.0, 0.0, 0.0]

    [columns]
    t_ms  = { stream = "time", unit = "ms" }                  # the time of every stream
    T1_N  = { stream = "gauges.tension", index = 1, unit = "N" }
    Fx_mN = { stream = "ft.wrench", index = 1, unit = "mN" }
    x_mm  = { stream = "tracker.position", index = 1, unit = "mm" }
    qw    = { stream = "tracker.quaternion", index = 4, unit = "1" }   # x, y, z, w

``stream`` is ``"time"`` (one time column for every stream) or ``"<stream>.time"`` (a
stream's own), or ``"<stream>.<dataset>"`` of :data:`ccrobot.frames.SCHEMA`, with ``index``
(1-based) for each component of a vector dataset (all components must be mapped), and
``tracker.position`` (x, y, z) + ``tracker.quaternion`` (x, y, z, w) for the tip pose.
A stream's samples are the rows where all its columns hold a value; an empty cell means "no
sample of that stream in this row" (a 20 Hz tracker beside 1 kHz gauges). Units convert to SI
here (the factors of :mod:`ccrobot.units`). Unknown columns, unknown units and missing
columns or streams are each named in one line.
"""

from __future__ import annotations

import csv
import math
import tomllib
from pathlib import Path

import numpy as np

from ccrobot.files import check_regular_file
from ccrobot.frames import CHANNELS, SCHEMA, Recording, Stream
from ccrobot.interop.messages import rotation_from_quaternion
from ccrobot.units import DEG, MM, G

__all__ = ["NEEDS", "UNITS", "check_needs", "load_column_map", "recording_from_csv"]

#: SI unit of a dataset -> {accepted unit: factor to SI}.
UNITS = {
    "s": {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9},
    "m": {"m": 1.0, "cm": 1e-2, "mm": MM, "um": 1e-6},
    "N": {"N": 1.0, "mN": 1e-3, "kN": 1e3, "gf": G * 1e-3},
    "N m": {"N m": 1.0, "Nm": 1.0, "N mm": 1e-3, "Nmm": 1e-3, "mN m": 1e-3, "mNm": 1e-3},
    "rad": {"rad": 1.0, "deg": DEG},
    "1": {"1": 1.0},
    "count": {"count": 1.0, "1": 1.0},
}
#: What each command reads: (stream, dataset) pairs and metadata keys.
NEEDS = {
    "estimate": ([("ft", "wrench"), ("gauges", "tension")], []),
    "identify": (
        [("tracker", "T_base_tip"), ("gauges", "tension"), ("command", "direction")],
        ["robot", "tip_force_N"],
    ),
}
_POSE_PARTS = {"tracker.position": 3, "tracker.quaternion": 4}
_MAX_MAP_BYTES = 1 << 20
_MAX_CSV_BYTES = 4 << 30


def _si_unit(stream: str, dataset: str, index: int | None) -> str:
    if dataset == "time":
        return "s"
    if f"{stream}.{dataset}" == "tracker.position":
        return "m"
    if f"{stream}.{dataset}" == "tracker.quaternion":
        return "1"
    unit = SCHEMA[stream][dataset].unit
    if unit == "N, N m":
        return "N" if (index or 1) <= 3 else "N m"
    return unit


def _size(stream: str, dataset: str) -> tuple[int, ...] | None:
    """Allowed component counts of a vector dataset (None: a scalar)."""
    key = f"{stream}.{dataset}"
    if key in _POSE_PARTS:
        return (_POSE_PARTS[key],)
    if dataset == "time":
        return None
    tail = SCHEMA[stream][dataset].tail
    if tail == ():
        return None
    if len(tail) != 1:
        raise ValueError(f"{key}: a ({', '.join(map(str, tail))}) dataset is not read from columns")
    return tail[0] if isinstance(tail[0], tuple) else (tail[0],)


def load_column_map(path: str | Path) -> dict:
    """Read and check a column map (see the module notes); returns the parsed document with
    ``columns`` as {column: (stream, dataset, index or None, factor to SI)}."""
    path = check_regular_file(path, max_bytes=_MAX_MAP_BYTES, what="column map")
    where = f"column map {str(path)!r}"
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{where}: not TOML ({e})") from None
    unknown = sorted(set(doc) - {"kind", "needs", "ignore", "meta", "columns"})
    if unknown:
        raise ValueError(f"{where}: unknown keys {', '.join(unknown)}; allowed: kind, needs, "
                         "ignore, meta, columns")  # fmt: skip
    if not isinstance(doc.get("columns"), dict) or not doc["columns"]:
        raise ValueError(f"{where}: no [columns] table")
    needs = doc.get("needs", [])
    bad = [n for n in needs if n not in NEEDS]
    if not isinstance(needs, list) or bad:
        raise ValueError(f"{where}: needs = {needs!r}: allowed {', '.join(NEEDS)}")
    cols, bad_target, bad_unit = {}, [], []
    for col, spec in doc["columns"].items():
        if (
            not isinstance(spec, dict)
            or set(spec) - {"stream", "unit", "index"}
            or "stream" not in spec
        ):
            raise ValueError(f"{where}: column {col!r}: must be {{ stream = ..., unit = ..., "
                             "index = ... }}")  # fmt: skip
        target = spec["stream"]
        stream, _, dataset = ("time" if target == "time" else target).partition(".")
        dataset = dataset or "time"
        ok = target == "time" or (stream in SCHEMA and (dataset == "time" or dataset in SCHEMA[stream]
                                                       or target in _POSE_PARTS))  # fmt: skip
        if not ok or target in ("tracker.T_base_tip", "truth.T_base_tip", "estimate.T_base_tip"):
            bad_target.append(f"{col} -> {target!r}")
            continue
        index = spec.get("index")
        sizes = _size(stream, dataset) if stream != "time" else None
        if (sizes is None) != (index is None) or (
            index is not None and not (isinstance(index, int) and 1 <= index <= max(sizes))
        ):
            want = "no index (a scalar)" if sizes is None else f"index in 1..{max(sizes)}"
            raise ValueError(
                f"{where}: column {col!r} -> {target}: index = {index!r}: needs {want}"
            )
        si = _si_unit(stream, dataset, index)
        unit = spec.get("unit")
        if unit not in UNITS[si]:
            bad_unit.append(f"{col}: {unit!r} (allowed for {target}: {', '.join(UNITS[si])})")
            continue
        cols[col] = (stream, dataset, index, UNITS[si][unit])
    if bad_target:
        raise ValueError(f"{where}: unknown streams {'; '.join(bad_target)}; allowed: time, "
                         "<stream>.time, <stream>.<dataset> of the session schema, "
                         "tracker.position, tracker.quaternion")  # fmt: skip
    if bad_unit:
        raise ValueError(f"{where}: unknown units {'; '.join(bad_unit)}")
    doc["columns"] = cols
    doc["where"] = where
    return doc


def _parse(cell: str, where: str) -> float:
    c = cell.strip()
    if c.lower() in ("true", "false"):
        return 1.0 if c.lower() == "true" else 0.0
    try:
        return float(c)
    except ValueError:
        raise ValueError(f"{where}: {cell!r} is not a number") from None


def recording_from_csv(csv_path: str | Path, column_map: str | Path | dict) -> Recording:
    """Read ``csv_path`` (a header row, then one row per time) by ``column_map`` (a path or
    the dict of :func:`load_column_map`) into a validated session.

    Raises
    ------
    FileNotFoundError, ValueError
        A missing file; columns of the CSV the map does not name (and does not ``ignore``),
        columns the map names that the CSV lacks, unknown units or streams, a component of a
        vector left unmapped, a stream that a ``needs`` entry requires and the map lacks (all
        named in one line); a cell that is not a number (its line and column).
    """
    cmap = column_map if isinstance(column_map, dict) else load_column_map(column_map)
    cols, where_map = cmap["columns"], cmap["where"]
    path = check_regular_file(csv_path, max_bytes=_MAX_CSV_BYTES, what="CSV file")
    where = f"CSV file {str(path)!r}"
    _check_needs(cmap, where_map)
    with open(path, newline="", encoding="utf-8") as f:
        rows = csv.reader(f)
        header = next(rows, None)
        if not header:
            raise ValueError(f"{where}: empty (needs a header row)")
        header = [h.strip() for h in header]
        unknown = [h for h in header if h not in cols and h not in cmap.get("ignore", [])]
        if unknown:
            raise ValueError(f"{where}: unknown columns {', '.join(unknown)} (map them in "
                             f"{where_map} or list them in ignore = [...])")  # fmt: skip
        missing = [c for c in cols if c not in header]
        if missing:
            raise ValueError(
                f"{where}: missing columns {', '.join(missing)} (named in {where_map})"
            )
        pos = [(header.index(c), c) for c in cols]
        values = {c: [] for c in cols}
        for line, row in enumerate(rows, start=2):
            if not row or all(not x.strip() for x in row):
                continue
            if len(row) != len(header):
                raise ValueError(
                    f"{where}: line {line}: {len(row)} cells, the header has {len(header)}"
                )
            for i, c in pos:
                cell = row[i]
                values[c].append(math.nan if not cell.strip() else _parse(cell, f"{where}: line {line}, column {c!r}"))  # fmt: skip
    arrays = {c: np.asarray(v, dtype=float) * cols[c][3] for c, v in values.items()}
    if not arrays or len(next(iter(arrays.values()))) == 0:
        raise ValueError(f"{where}: no data rows")
    streams = _streams(cols, arrays, where)
    try:
        return Recording(cmap.get("kind", "imported_session"), streams,
                         {**cmap.get("meta", {}), "source": str(path)})  # fmt: skip
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None


def _check_needs(cmap: dict, where: str) -> None:
    have = {(s, d) for s, d, _, _ in cmap["columns"].values()}
    if ("tracker", "position") in have and ("tracker", "quaternion") in have:
        have.add(("tracker", "T_base_tip"))
    missing, missing_meta = [], []
    for need in cmap.get("needs", []):
        pairs, meta = NEEDS[need]
        missing += [f"{s}.{d} ({need})" for s, d in pairs if (s, d) not in have]
        missing_meta += [f"{k} ({need})" for k in meta if k not in cmap.get("meta", {})]
    if missing or missing_meta:
        parts = ([f"missing streams {', '.join(dict.fromkeys(missing))}"] if missing else []) + (
            [f"missing [meta] keys {', '.join(missing_meta)}"] if missing_meta else [])  # fmt: skip
        raise ValueError(f"{where}: " + "; ".join(parts))


def check_needs(recording: Recording, needs, where: str) -> None:
    """ValueError naming, in one line, every stream and metadata key that the commands in
    ``needs`` (keys of :data:`NEEDS`) read and ``recording`` lacks."""
    missing, missing_meta = [], []
    for need in needs:
        pairs, meta = NEEDS[need]
        missing += [f"{s}.{d} ({need})" for s, d in pairs
                    if s not in recording.streams or d not in recording[s].data]  # fmt: skip
        missing_meta += [f"{k} ({need})" for k in meta if k not in recording.meta]
    if missing or missing_meta:
        parts = ([f"missing streams {', '.join(missing)}"] if missing else []) + (
            [f"missing metadata {', '.join(missing_meta)}"] if missing_meta else [])  # fmt: skip
        raise ValueError(f"{where}: " + "; ".join(parts))


def _streams(cols: dict, arrays: dict, where: str) -> dict:
    shared = [c for c, (s, _, _, _) in cols.items() if s == "time"]
    per: dict[str, dict] = {}
    for c, (s, d, i, _) in cols.items():
        if s != "time":
            per.setdefault(s, {}).setdefault(d, {})[i] = c
    streams = {}
    for s, datasets in per.items():
        tcol = datasets.pop("time", {}).get(None) or (shared[0] if shared else None)
        if tcol is None:
            raise ValueError(f"{where}: stream {s!r} has no time column (stream = \"time\" or "
                             f"\"{s}.time\")")  # fmt: skip
        used = [tcol]
        for d, comps in datasets.items():
            sizes = _size(s, d)
            if sizes is not None:
                n = len(comps)
                if n not in sizes or sorted(comps) != list(range(1, n + 1)):
                    raise ValueError(f"{where}: {s}.{d}: components {sorted(comps)} mapped: "
                                     f"needs 1..n with n in {list(sizes)}")  # fmt: skip
                used += [comps[k] for k in sorted(comps)]
            else:
                used.append(comps[None])
        have = np.isfinite(np.column_stack([arrays[c] for c in used]))
        rows = have[:, 1:].any(axis=1)  # a sample: any value of the stream (time aside)
        partial = rows & ~have.all(axis=1)
        if partial.any():
            r = int(np.argmax(partial))
            empty = [used[k] for k in range(len(used)) if not have[r, k]]
            raise ValueError(f"{where}: line {r + 2}: stream {s!r} has values but "
                             f"{', '.join(empty)} empty")  # fmt: skip
        data = {}
        for d, comps in datasets.items():
            if _size(s, d) is None:
                data[d] = arrays[comps[None]][rows]
            else:
                data[d] = np.column_stack([arrays[comps[k]][rows] for k in sorted(comps)])
        if "position" in data or "quaternion" in data:
            if not ("position" in data and "quaternion" in data):
                raise ValueError(
                    f"{where}: tracker needs both tracker.position and tracker.quaternion"
                )
            T = np.tile(np.eye(4), (int(rows.sum()), 1, 1))
            T[:, :3, :3] = rotation_from_quaternion(data.pop("quaternion"))
            T[:, :3, 3] = data.pop("position")
            data["T_base_tip"] = T
        for d, a in list(data.items()):
            if SCHEMA[s][d].kinds == "b":
                data[d] = a != 0
            elif SCHEMA[s][d].kinds in ("i", "iu"):
                data[d] = a.astype(np.int64)
        try:
            streams[s] = Stream(arrays[tcol][rows], data)
        except ValueError as e:
            raise ValueError(f"{where}: stream {s!r}: {e}") from None
    if "gauges" in streams and "tension" in streams["gauges"].data:
        n = streams["gauges"]["tension"].shape[1]
        if n not in CHANNELS:
            raise ValueError(f"{where}: gauges.tension has {n} channels: must be one of {CHANNELS}")
    return streams
