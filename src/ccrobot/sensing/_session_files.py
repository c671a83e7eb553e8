"""Session file edges of :mod:`ccrobot.sensing.sessions` (private): the CSV columns and the
format-1 HDF5 layout (one dataset per column at the root) that came before the common
:mod:`ccrobot.frames` session format, and the checks of named columns (names, channel count,
shapes) before they become a :class:`~ccrobot.sensing.sessions.Session`."""

from __future__ import annotations

import difflib
import re
import warnings
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ccrobot.files import atomic_write
from ccrobot.hdf5 import open_hdf5
from ccrobot.sensing.channels import ChannelLayout

#: Largest number of samples a format-1 dataset may declare.
MAX_SAMPLES = 10**9


#: The last line of a session CSV file: its completion mark (``# end: <rows> rows``).
TRAILER_PREFIX = "# end:"


def write_csv(path: Path, session_id: str, cols: dict[str, NDArray], version: int) -> None:
    """Write the columns as CSV through :func:`ccrobot.files.atomic_write`; the last line is
    the completion mark ``# end: <rows> rows``."""
    fmts = []
    for name in cols:
        if name == "time_s":
            fmts.append("%.6f")
        elif name.endswith(("_counts", "_status", "known_state")):
            fmts.append("%.0f")
        else:
            fmts.append("%.5f")
    data = np.column_stack([np.asarray(v, dtype=float) for v in cols.values()])
    with atomic_write(path) as f:
        f.write(f"# ccrobot sensing session, format_version {version}\n")
        f.write(f"# session_id: {session_id}\n")
        f.write(",".join(cols) + "\n")
        np.savetxt(f, data, delimiter=",", fmt=fmts)
        f.write(f"{TRAILER_PREFIX} {data.shape[0]} rows\n")


def _trailer_rows(path: Path) -> int:
    """Row count of the completion mark on the last non-empty line (ValueError without)."""
    with path.open("rb") as f:
        f.seek(0, 2)
        size = f.tell()
        f.seek(max(0, size - 4096))
        tail = f.read().decode("utf-8", "replace")
    lines = [ln.strip() for ln in tail.splitlines() if ln.strip()]
    last = lines[-1] if lines else ""
    m = re.fullmatch(r"#\s*end:\s*(\d+)\s+rows?", last)
    if m is None:
        shown = last if len(last) <= 60 else last[:60] + "..."
        raise ValueError(
            f"{path}: no completion mark: the last line must be '# end: <rows> rows' "
            f"(found {shown!r}); the file was not written to the end (interrupted?) and is "
            "refused"
        )
    return int(m.group(1))


def read_csv(path: Path) -> tuple[dict[str, NDArray], dict[str, str]]:
    """Columns and ``# key: value`` comment metadata of a session CSV file; the completion
    mark (last line ``# end: <rows> rows``) must be there and match the data rows."""
    meta: dict[str, str] = {}
    header: list[str] | None = None
    n_skip = 0
    with path.open() as f:
        for line in f:
            n_skip += 1
            stripped = line.strip()
            if not stripped:
                continue
            if stripped.startswith("#"):
                body = stripped.lstrip("#").strip()
                if ":" in body and "," not in body:
                    key, _, value = body.partition(":")
                    if key.strip() != "end":
                        meta[key.strip()] = value.strip()
                continue
            header = [h.strip() for h in stripped.split(",")]
            break
    if header is None:
        raise ValueError(f"{path}: no header line with column names")
    dupes = sorted({h for h in header if header.count(h) > 1})
    if dupes:
        raise ValueError(f"{path}: duplicate column(s) {dupes}")
    try:
        n_declared = _trailer_rows(path)
    except ValueError:
        with path.open() as f:
            rows = sum(
                1
                for i, ln in enumerate(f)
                if i >= n_skip and ln.strip() and not ln.lstrip().startswith("#")
            )
        if rows == 0:
            raise ValueError(f"{path}: no data rows") from None
        raise
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "no data": reported below
            data = np.loadtxt(path, delimiter=",", skiprows=n_skip, ndmin=2, comments="#")
    except ValueError:
        # Empty fields or text: read them as NaN and let validation say which column.
        data = np.genfromtxt(
            path, delimiter=",", skip_header=n_skip, filling_values=np.nan, comments="#"
        )
        data = np.atleast_2d(data)
    if data.size == 0:
        raise ValueError(f"{path}: no data rows")
    if data.shape[1] != len(header):
        raise ValueError(
            f"{path}: header has {len(header)} columns but data rows have {data.shape[1]}"
        )
    if data.shape[0] != n_declared:
        raise ValueError(
            f"{path}: {data.shape[0]} data rows but the completion mark says {n_declared}: "
            "the file is incomplete or was edited, and is refused"
        )
    return {name: data[:, j] for j, name in enumerate(header)}, meta


def is_format1_hdf5(path: Path) -> bool:
    """True for an HDF5 file without a ``format`` attribute (the format-1 column layout);
    a file that is not HDF5 (or not a regular file) is left to the common loader, which
    says why."""
    try:
        with open_hdf5(path, what="session file") as h:
            return h.attr("format") is None
    except ValueError:
        return False


def read_hdf5_format1(path: Path, version: int) -> tuple[dict[str, NDArray], str]:
    """Columns and session id of a format-1 HDF5 file, through the guarded reader
    (:func:`ccrobot.hdf5.open_hdf5`): every declared shape is checked (1-D, at most
    ``MAX_SAMPLES``) and links, external storage and virtual datasets refused before reading."""
    with open_hdf5(path, what="session file") as h:
        found = h.attr("format_version", version)
        if found != version:
            raise ValueError(
                f"{path}: session format_version {found!r} is not supported "
                f"(this ccrobot reads version {version})"
            )
        names = h.names()
        for k in names:
            if h.is_group(k):
                raise ValueError(f"{path}: groups ['{k}'] found; datasets must sit at the root")
            d = h.dataset(k)
            if len(d.shape) != 1 or d.shape[0] > MAX_SAMPLES:
                raise ValueError(
                    f"{path}: /{k} has shape {d.shape}, dtype {d.dtype}: must be (n,) numbers, "
                    f"n <= {MAX_SAMPLES}"
                )
            h.check_read(k)
        cols = {k: h.read(k) for k in names}
        sid = h.attr("session_id", path.stem)
        return cols, str(sid)


def find_session_files(paths: list[str | Path]) -> list[Path]:
    """Session files named directly or found (``*.csv``, ``*.h5``, ``*.hdf5``) in folders."""
    found: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found.extend(
                sorted(q for q in p.iterdir() if q.suffix.lower() in (".csv", ".h5", ".hdf5"))
            )
        elif p.is_file():
            found.append(p)
        else:
            raise FileNotFoundError(f"no such session file or folder: {p}")
    if not found:
        raise FileNotFoundError(
            f"no session files (*.csv, *.h5, *.hdf5) in {list(map(str, paths))}"
        )
    return found


_GAUGE_RE = re.compile(r"^gauge(\d+)_counts$")


def _allowed_columns(layout: ChannelLayout) -> list[str]:
    return [
        "time_s",
        *layout.gauge_columns,
        *layout.status_columns,
        *layout.tension_ref_columns,
        "known_state",
        *layout.tension_true_columns,
    ]


def layout_from_columns(columns: dict[str, NDArray], source: str) -> ChannelLayout:
    """The channel layout of named session columns, after checking the names and shapes:
    ``time_s`` and ``gauge1_counts`` .. ``gauge{n}_counts`` present, no unknown column (the
    closest valid name in the message), every column of the shape of ``time_s``."""
    names = list(columns)
    if "time_s" not in columns:
        hint = difflib.get_close_matches("time_s", names, n=1)
        extra = f" (did you mean to name {hint[0]!r} 'time_s'?)" if hint else ""
        raise ValueError(f"{source}: missing required column 'time_s'{extra}; found {names}")
    gauges = sorted(int(m.group(1)) for n in names if (m := _GAUGE_RE.match(n)))
    if not gauges:
        raise ValueError(
            f"{source}: no gauge columns; expected gauge1_counts .. gauge8_counts, found {names}"
        )
    n_ch = max(gauges)
    if n_ch not in (2, 4, 6, 8):
        raise ValueError(
            f"{source}: gauge columns must be gauge1_counts .. gauge{{2, 4, 6 or 8}}_counts "
            f"(two per bracket), highest found is gauge{n_ch}_counts"
        )
    layout = ChannelLayout(n_ch // 2)
    missing = [c for c in layout.gauge_columns if c not in columns]
    if missing:
        raise ValueError(f"{source}: missing required column(s) {missing}")
    allowed = _allowed_columns(layout)
    unknown = [n for n in names if n not in allowed]
    if unknown:
        parts = []
        for n in unknown:
            hint = difflib.get_close_matches(n, allowed, n=1)
            parts.append(f"{n!r}" + (f" (did you mean {hint[0]!r}?)" if hint else ""))
        raise ValueError(
            f"{source}: unknown column(s) {', '.join(parts)}; allowed columns for "
            f"{n_ch} gauge channels are {allowed}"
        )
    n = np.asarray(columns["time_s"]).shape
    for name, values in columns.items():
        if np.asarray(values).shape != n:
            raise ValueError(
                f"{source}: column {name!r} has shape {np.asarray(values).shape}, time_s has {n}"
            )
    return layout


def stack_columns(
    columns: dict[str, NDArray], cols: tuple[str, ...], required: bool, source: str
) -> NDArray | None:
    """The columns ``cols`` stacked as float, shape (n_samples, len(cols)); None when the
    group is absent and not ``required`` (ValueError when only part of it is present)."""
    present = [c for c in cols if c in columns]
    if not present:
        if required:
            raise ValueError(f"{source}: missing required column(s) {list(cols)}")
        return None
    if len(present) != len(cols):
        absent = [c for c in cols if c not in columns]
        raise ValueError(f"{source}: missing column(s) {absent} (others of the group exist)")
    try:
        return np.column_stack([np.asarray(columns[c], dtype=float) for c in cols])
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{source}: non-numeric values in {list(cols)}: {exc}") from exc
