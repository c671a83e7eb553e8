"""Recorded or simulated calibration sessions: the in-memory form, CSV/HDF5 files, validation.

A session holds one recording at a fixed rate. CSV files (the user-facing calibration format)
have these columns, for ``n`` gauge channels (n = 2, 4, 6 or 8; see
:mod:`ccrobot.sensing.channels`):

=========================  ========  =====================================================
column                     required  content
=========================  ========  =====================================================
``time_s``                 yes       sample time, s, strictly increasing
``gauge{i}_counts``        yes       EL3164 process value of gauge i (i = 1..n), INT16
``gauge{i}_status``        no        EL3164 status word of gauge i, 0..65535
``tension_ref_C{c}_N``     to fit    reference tension of cable c, N (NaN: no reading)
``known_state``            no        1 where the rig is in its known rest state, else 0
``tension_true_C{c}_N``    no        simulator ground truth (simulated files only)
=========================  ========  =====================================================

Any other column is rejected with the closest valid name, so that a misspelt column is never
ignored silently. A CSV file may start with ``#`` comment lines; ``# session_id: NAME`` sets
the session id (default: the file name without extension).

HDF5 files use the common session format of :mod:`ccrobot.frames` (a
:class:`~ccrobot.frames.Recording` of kind ``"calibration_session"``, SI): ``/gauges`` (time,
counts (n, C), status (n, C) uint16, known_state (n,) bool), ``/reference`` (time, tension
(n, C) N), ``/truth`` (time, tension (n, C) N), one time base; ``meta`` holds ``session_id``
and the provenance. Format-1 HDF5 files (these columns as root datasets, ``session_id`` and
``format_version`` = 1 as root attributes) are still read.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ccrobot.frames import Recording, Stream, read_recording, write_recording
from ccrobot.sensing._session_files import (
    find_session_files,
    is_format1_hdf5,
    layout_from_columns,
    read_csv,
    read_hdf5_format1,
    stack_columns,
    write_csv,
)
from ccrobot.sensing.channels import ChannelLayout, layout_from_n_channels
from ccrobot.sensing.el3164 import FLAG_NAMES, flags_from_counts

#: Version of the CSV column layout (HDF5 files use the :mod:`ccrobot.frames` format).
SESSION_FORMAT_VERSION = 1
#: ``kind`` of a calibration session in the :mod:`ccrobot.frames` format.
RECORDING_KIND = "calibration_session"

#: Accepted range of reference and true tensions, N: a cable cannot push, but a reference
#: sensor's noise around zero reads a little below it (the simulated rig: ~-0.08 N).
MIN_TENSION_N = -0.5
MAX_TENSION_N = 1000.0


def _readonly(a: NDArray | None) -> NDArray | None:
    if a is None:
        return None
    a = np.array(a)  # a private copy: never alias the caller's array
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class Session:
    """One calibration or run recording, validated.

    Parameters
    ----------
    session_id : str
        Name of the session (used to split by session).
    time : ndarray, shape (n_samples,)
        Sample times, s, finite and strictly increasing.
    counts : ndarray, shape (n_samples, n_channels)
        EL3164 process values (float so that NaN can mark a missing value).
    status : ndarray of uint16, shape (n_samples, n_channels), optional
        EL3164 status words.
    tension_ref : ndarray, shape (n_samples, n_channels), optional
        Reference tension per cable in ascending cable order, N; NaN where unknown.
    known_state : ndarray of bool, shape (n_samples,), optional
        True where the rig or robot is in its known rest state (for tare and zero tracking).
    tension_true : ndarray, shape (n_samples, n_channels), optional
        Ground truth of a simulated session, N.
    metadata : dict
        Free-form provenance (simulator seed, file path, ...).
    """

    session_id: str
    time: NDArray[np.float64]
    counts: NDArray[np.float64]
    status: NDArray[np.uint16] | None = None
    tension_ref: NDArray[np.float64] | None = None
    known_state: NDArray[np.bool_] | None = None
    tension_true: NDArray[np.float64] | None = None
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        where = f"session {self.session_id!r}"
        if not isinstance(self.session_id, str) or not self.session_id:
            raise ValueError(f"session_id must be a non-empty string, got {self.session_id!r}")
        time = np.asarray(self.time, dtype=float)
        counts = np.asarray(self.counts, dtype=float)
        if time.ndim != 1 or time.size < 2:
            raise ValueError(f"{where}: time_s must be 1-D with >= 2 samples, got {time.shape}")
        if counts.ndim != 2 or counts.shape[0] != time.size:
            raise ValueError(
                f"{where}: counts must have shape ({time.size}, n_channels), got {counts.shape}"
            )
        layout_from_n_channels(counts.shape[1])
        bad = np.flatnonzero(~np.isfinite(time))
        if bad.size:
            raise ValueError(
                f"{where}: time_s is not finite at sample {bad[0]} ({float(time[bad[0]])})"
            )
        step = np.diff(time)
        bad = np.flatnonzero(step <= 0.0)
        if bad.size:
            i = bad[0] + 1
            raise ValueError(
                f"{where}: time_s must be strictly increasing; sample {i} is {float(time[i])!r} s "
                f"after {float(time[i - 1])!r} s at sample {i - 1} ({bad.size} such steps)"
            )
        finite = np.isfinite(counts)
        bad = np.argwhere(np.isinf(counts))
        if bad.size:
            i, j = bad[0]
            raise ValueError(f"{where}: gauge{j + 1}_counts is infinite at sample {i}")
        with np.errstate(invalid="ignore"):
            out_of_range = finite & ((counts < -32768) | (counts > 32767) | (counts % 1 != 0))
        bad = np.argwhere(out_of_range)
        if bad.size:
            i, j = bad[0]
            raise ValueError(
                f"{where}: gauge{j + 1}_counts must be an INT16 process value (integer in "
                f"-32768..32767), got {float(counts[i, j])!r} at sample {i} ({len(bad)} such values)"
            )
        shape = counts.shape
        if self.status is not None:
            status = np.asarray(self.status, dtype=float)
            if status.shape != shape:
                raise ValueError(f"{where}: status shape {status.shape} != counts shape {shape}")
            bad = np.argwhere(~np.isfinite(status) | (status < 0) | (status > 0xFFFF))
            bad = bad if bad.size else np.argwhere(status % 1 != 0)
            if bad.size:
                i, j = bad[0]
                raise ValueError(
                    f"{where}: gauge{j + 1}_status must be an integer in 0..65535, got "
                    f"{float(status[i, j])!r} at sample {i}"
                )
            object.__setattr__(self, "status", _readonly(status.astype(np.uint16)))
        for name in ("tension_ref", "tension_true"):
            value = getattr(self, name)
            if value is None:
                continue
            arr = np.asarray(value, dtype=float)
            if arr.shape != shape:
                raise ValueError(f"{where}: {name} shape {arr.shape} != counts shape {shape}")
            bad = np.argwhere(np.isinf(arr))
            if bad.size:
                raise ValueError(f"{where}: {name} is infinite at sample {bad[0][0]}")
            with np.errstate(invalid="ignore"):
                bad = np.argwhere((arr < MIN_TENSION_N) | (arr > MAX_TENSION_N))
            if bad.size:
                i, j = bad[0]
                raise ValueError(
                    f"{where}: {name} of cable channel {j + 1} is {float(arr[i, j])!r} N at "
                    f"sample {i}: must lie in [{MIN_TENSION_N:g}, {MAX_TENSION_N:g}] N (a cable "
                    f"cannot push; sensor noise around zero is allowed) ({len(bad)} such values)"
                )
            object.__setattr__(self, name, _readonly(arr))
        if self.known_state is not None:
            ks = np.asarray(self.known_state)
            if ks.shape != time.shape:
                raise ValueError(f"{where}: known_state shape {ks.shape} != ({time.size},)")
            if ks.dtype != bool:
                ksf = ks.astype(float)
                bad = np.flatnonzero(~np.isin(ksf, (0.0, 1.0)))
                if bad.size:
                    raise ValueError(
                        f"{where}: known_state must be 0 or 1, got {float(ksf[bad[0]])!r} at "
                        f"sample {bad[0]}"
                    )
                ks = ksf == 1.0
            object.__setattr__(self, "known_state", _readonly(ks))
        object.__setattr__(self, "time", _readonly(time))
        object.__setattr__(self, "counts", _readonly(counts))
        object.__setattr__(self, "metadata", dict(self.metadata))

    @property
    def layout(self) -> ChannelLayout:
        """Channel layout implied by the number of gauge columns."""
        return layout_from_n_channels(self.counts.shape[1])

    @property
    def n_samples(self) -> int:
        return int(self.time.size)

    @property
    def sample_rate(self) -> float:
        """Median sample rate, Hz."""
        return float(1.0 / np.median(np.diff(self.time)))

    def flags(self) -> NDArray[np.uint8]:
        """Quality flags per sample and channel, shape (n_samples, n_channels); 0 = usable."""
        return flags_from_counts(self.counts, self.status)

    def summary(self) -> dict[str, Any]:
        """Counts of samples, flagged samples by reason, and missing reference values."""
        flags = self.flags()
        out: dict[str, Any] = {
            "session_id": self.session_id,
            "n_samples": self.n_samples,
            "n_channels": self.counts.shape[1],
            "duration_s": float(self.time[-1] - self.time[0]),
            "sample_rate_Hz": self.sample_rate,
            "flagged_samples": int(np.any(flags != 0, axis=1).sum()),
        }
        for bit, name in FLAG_NAMES.items():
            n = int(np.any(flags & bit, axis=1).sum())
            if n:
                out[f"flagged_{name}"] = n
        if self.tension_ref is not None:
            out["missing_reference_samples"] = int(np.any(np.isnan(self.tension_ref), 1).sum())
        return out


def _require_flag(name: str, value: object) -> None:
    """TypeError unless ``value`` is a bool (``"False"`` or 0 as a flag is a mistake)."""
    if not isinstance(value, bool | np.bool_):
        raise TypeError(f"{name} = {value!r} ({type(value).__name__}): must be True or False")


def session_from_columns(
    columns: dict[str, NDArray],
    session_id: str,
    *,
    source: str = "<memory>",
    require_reference: bool = False,
    metadata: dict[str, Any] | None = None,
) -> Session:
    """Validate named columns and build a :class:`Session`.

    Parameters
    ----------
    columns : dict of str to ndarray, each of shape (n_samples,)
        Columns named as in the module docstring.
    session_id : str
    source : str
        Where the columns came from, for error messages.
    require_reference : bool
        Demand the ``tension_ref_C{c}_N`` columns (needed to fit or score a calibration).
    metadata : dict, optional

    Raises
    ------
    ValueError
        Naming the file, the column, the sample and the allowed values.
    """
    _require_flag("require_reference", require_reference)
    layout = layout_from_columns(columns, source)
    try:
        time = np.asarray(columns["time_s"], dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{source}: non-numeric values in 'time_s': {exc}") from exc
    known = columns.get("known_state")
    if known is not None:
        known = np.asarray(known, dtype=float)
        bad = np.flatnonzero(~np.isin(known, (0.0, 1.0)))
        if bad.size:
            raise ValueError(
                f"{source}: column 'known_state' must be 0 or 1, got {float(known[bad[0]])!r} at "
                f"sample {bad[0]}"
            )
    meta = {"source": source, **(metadata or {})}
    try:
        return Session(
            session_id=session_id,
            time=time,
            counts=stack_columns(columns, layout.gauge_columns, True, source),
            status=stack_columns(columns, layout.status_columns, False, source),
            tension_ref=stack_columns(
                columns, layout.tension_ref_columns, require_reference, source
            ),
            known_state=None if known is None else known == 1.0,
            tension_true=stack_columns(columns, layout.tension_true_columns, False, source),
            metadata=meta,
        )
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from exc


def columns_from_session(session: Session) -> dict[str, NDArray]:
    """The session as named columns (the inverse of :func:`session_from_columns`)."""
    layout = session.layout
    cols: dict[str, NDArray] = {"time_s": session.time}
    for j, name in enumerate(layout.gauge_columns):
        cols[name] = session.counts[:, j]
    if session.status is not None:
        for j, name in enumerate(layout.status_columns):
            cols[name] = session.status[:, j]
    if session.tension_ref is not None:
        for j, name in enumerate(layout.tension_ref_columns):
            cols[name] = session.tension_ref[:, j]
    if session.known_state is not None:
        cols["known_state"] = session.known_state.astype(np.int8)
    if session.tension_true is not None:
        for j, name in enumerate(layout.tension_true_columns):
            cols[name] = session.tension_true[:, j]
    return cols


def recording_from_session(session: Session) -> Recording:
    """The session as a :class:`ccrobot.frames.Recording` of kind ``calibration_session``:
    streams ``gauges`` (counts, status, known_state), ``reference`` and ``truth`` (tension),
    on one time base; ``meta`` holds ``session_id`` and the JSON-able metadata."""
    gauges = {"counts": session.counts}
    if session.status is not None:
        gauges["status"] = session.status
    if session.known_state is not None:
        gauges["known_state"] = session.known_state
    streams = {"gauges": Stream(session.time, gauges)}
    if session.tension_ref is not None:
        streams["reference"] = Stream(session.time, {"tension": session.tension_ref})
    if session.tension_true is not None:
        streams["truth"] = Stream(session.time, {"tension": session.tension_true})
    meta = json.loads(json.dumps(session.metadata, default=_jsonable))
    meta.pop("source", None)
    return Recording(RECORDING_KIND, streams, {"session_id": session.session_id, **meta})


def _jsonable(obj: Any) -> Any:
    return obj.tolist() if hasattr(obj, "tolist") else str(obj)


def session_from_recording(
    rec: Recording, *, source: str = "<memory>", require_reference: bool = False
) -> Session:
    """A :class:`Session` from a ``calibration_session`` recording (the inverse of
    :func:`recording_from_session`); ValueError naming ``source`` and what is wrong."""
    _require_flag("require_reference", require_reference)
    if rec.kind != RECORDING_KIND:
        raise ValueError(f"{source}: kind = {rec.kind!r}: must be {RECORDING_KIND!r}")
    extra = sorted(set(rec.streams) - {"gauges", "reference", "truth"})
    if "gauges" not in rec.streams or extra:
        raise ValueError(
            f"{source}: streams {sorted(rec.streams)}: must be /gauges and optionally "
            "/reference, /truth"
        )
    if require_reference and "reference" not in rec.streams:
        raise ValueError(f"{source}: missing stream /reference (tension, needed to fit or score)")
    g = rec["gauges"]
    time = g.time
    for name in ("reference", "truth"):
        if name in rec.streams:
            s = rec[name]
            if s.time.shape != time.shape or np.any(s.time != time):
                raise ValueError(f"{source}: /{name}/time must equal /gauges/time")
            if set(s.data) != {"tension"}:
                raise ValueError(f"{source}: /{name} must hold exactly one dataset, tension")
    unknown = sorted(set(g.data) - {"counts", "status", "known_state"})
    if "counts" not in g.data or unknown or "tension" in g.data:
        raise ValueError(f"{source}: /gauges must hold counts and optionally status, known_state")
    meta = {k: v for k, v in rec.meta.items() if k != "session_id"}
    try:
        return Session(
            session_id=str(rec.meta.get("session_id", Path(source).stem)),
            time=time,
            counts=g["counts"],
            status=g.data.get("status"),
            tension_ref=rec["reference"]["tension"] if "reference" in rec.streams else None,
            known_state=g.data.get("known_state"),
            tension_true=rec["truth"]["tension"] if "truth" in rec.streams else None,
            metadata={"source": source, **meta},
        )
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from exc


def write_session(session: Session, path: str | Path) -> Path:
    """Write a session as CSV (``.csv``, the columns of the module docstring) or HDF5
    (``.h5``/``.hdf5``, the :mod:`ccrobot.frames` session format); returns the path."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        write_csv(path, session.session_id, columns_from_session(session), SESSION_FORMAT_VERSION)
    elif suffix in (".h5", ".hdf5"):
        write_recording(recording_from_session(session), path)
    else:
        raise ValueError(f"{path}: session files must end in .csv, .h5 or .hdf5")
    return path


def load_session(path: str | Path, *, require_reference: bool = False) -> Session:
    """Load and validate one session file (CSV or HDF5).

    Parameters
    ----------
    path : str or Path
        ``.csv``, ``.h5`` or ``.hdf5`` file in the layout of the module docstring.
    require_reference : bool
        Demand the reference-tension columns.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ValueError
        If the file is not a valid session; the message names the column and sample.
    """
    _require_flag("require_reference", require_reference)
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"session file not found: {path}")
    suffix = path.suffix.lower()
    if suffix == ".csv":
        cols, meta = read_csv(path)
        session_id = meta.get("session_id", path.stem)
    elif suffix in (".h5", ".hdf5"):
        if is_format1_hdf5(path):
            cols, session_id = read_hdf5_format1(path, SESSION_FORMAT_VERSION)
            meta = {}
        else:
            rec = read_recording(path, kind=RECORDING_KIND)
            return session_from_recording(
                rec, source=str(path), require_reference=require_reference
            )
    else:
        raise ValueError(f"{path}: session files must end in .csv, .h5 or .hdf5")
    return session_from_columns(
        cols,
        session_id,
        source=str(path),
        require_reference=require_reference,
        metadata=meta,
    )


def load_sessions(paths: list[str | Path], *, require_reference: bool = False) -> list[Session]:
    """Load every session file named or found in the folders; session ids must be unique."""
    sessions = [
        load_session(p, require_reference=require_reference) for p in find_session_files(paths)
    ]
    ids = [s.session_id for s in sessions]
    dupes = sorted({i for i in ids if ids.count(i) > 1})
    if dupes:
        raise ValueError(f"duplicate session id(s) {dupes}: each session must have its own id")
    return sessions
