"""``ccrobot export`` (a session to MCAP) and ``ccrobot import`` (MCAP, rosbag2 or CSV to a
session): thin wrappers of :mod:`ccrobot.interop` (docs/interop.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ccrobot.cli._parse import add_force
from ccrobot.files import check_outputs, check_regular_file

MAX_SESSION_BYTES = 8 * 2**30


def read_any_session(path: Path):
    """A twin session, a runtime log (complete or cut short) or any session of the common
    format, through the readers of those formats."""
    from ccrobot.frames import read_recording

    check_regular_file(path, max_bytes=MAX_SESSION_BYTES, what="session file")
    try:
        return read_recording(path)
    except ValueError as e:
        text = str(e)
        if "ccrobot.twin.session" in text:  # format 1 (mm), converted by the twin's loader
            from ccrobot.twin.sessions import load_session

            return load_session(path)
        if any(k in text for k in ("already open for write", "consistency", "completion")):
            from ccrobot.runtime.log import read_log  # a runtime log whose writer was killed

            return read_log(path)
        raise


def cmd_export(args: argparse.Namespace) -> int:
    from ccrobot.interop import export_mcap, require
    from ccrobot.units import MM

    require("mcap", "rosbags", what="ccrobot export")
    if args.output.suffix.lower() != ".mcap":
        raise ValueError(f"-o {str(args.output)!r}: an MCAP file must end in .mcap")
    if args.capstan_radius_mm is not None and not args.capstan_radius_mm > 0:
        raise ValueError(f"--capstan-radius-mm = {args.capstan_radius_mm!r}: must be > 0")
    check_outputs([args.output], force=args.force, inputs=[args.session])
    rec = read_any_session(args.session)
    radius = None if args.capstan_radius_mm is None else args.capstan_radius_mm * MM
    summary = export_mcap(rec, args.output, capstan_radius=radius)
    print(f"wrote {summary.path}: {summary.messages} messages on {len(summary.counts)} topics")
    return 0


def cmd_import(args: argparse.Namespace) -> int:
    from ccrobot.frames import write_recording
    from ccrobot.interop import recording_from_bag, recording_from_csv
    from ccrobot.interop.csv_import import NEEDS, check_needs, load_column_map
    from ccrobot.interop.mcap_import import load_topic_map

    needs = [n for n in (args.needs or "").split(",") if n]
    bad = [n for n in needs if n not in NEEDS]
    if bad:
        raise ValueError(f"--for {args.needs!r}: allowed {', '.join(NEEDS)} (comma-separated)")
    if args.output.suffix.lower() not in (".h5", ".hdf5"):
        raise ValueError(f"-o {str(args.output)!r}: a session file must end in .h5 or .hdf5")
    src = args.source
    is_csv = src.suffix.lower() == ".csv"
    if not is_csv:  # a CSV needs nothing beyond ccrobot
        from ccrobot.interop import require

        require("mcap", "mcap_ros2", "rosbags", what="ccrobot import of an MCAP or rosbag2 source")
    if is_csv and args.columns is None:
        raise ValueError(f"{str(src)!r}: a CSV needs --columns MAP.toml (column, unit, stream)")
    if not is_csv and args.columns is not None:
        raise ValueError(
            "--columns is for a CSV source; an MCAP or rosbag2 source takes --topic-map"
        )
    inputs = [p for p in (src, args.columns, args.topic_map) if p is not None]
    check_outputs([args.output], force=args.force, inputs=inputs)
    if is_csv:
        cmap = load_column_map(args.columns)
        cmap["needs"] = list(dict.fromkeys([*cmap.get("needs", []), *needs]))
        rec = recording_from_csv(src, cmap)
    else:
        tmap = load_topic_map(args.topic_map) if args.topic_map is not None else None
        rec = recording_from_bag(src, tmap)
        check_needs(rec, needs, f"recording {str(src)!r}")
    write_recording(rec, args.output)
    counts = ", ".join(f"{n} {s.time.size}" for n, s in rec.streams.items())
    print(f"wrote {args.output}: kind {rec.kind}, samples: {counts}")
    return 0


def add_interop_parsers(sub) -> None:
    """Register ``ccrobot export`` and ``ccrobot import``."""
    p = sub.add_parser("export", help="a session or runtime log to MCAP (ROS 2 messages) for "
                                      "Foxglove and ROS 2 tools")  # fmt: skip
    p.add_argument("session", type=Path, help="session file (.h5): twin session or runtime log")
    p.add_argument("-o", "--output", type=Path, required=True, help="MCAP file to write (.mcap)")
    p.add_argument("--capstan-radius-mm", type=float, default=None,
                   help="capstan radius of the capstan angles (default: the session's, else 4)")  # fmt: skip
    add_force(p)
    p.set_defaults(func=cmd_export)
    q = sub.add_parser("import", help="an MCAP file, a rosbag2 folder or a CSV to a session (.h5)")
    q.add_argument("source", type=Path, help=".mcap file, rosbag2 folder, or .csv")
    q.add_argument("-o", "--output", type=Path, required=True, help="session file to write (.h5)")
    q.add_argument("--topic-map", type=Path, default=None,
                   help="MCAP / rosbag2: TOML [topics] \"topic\" = \"stream.dataset\" "
                        "(default: ccrobot's own topics)")  # fmt: skip
    q.add_argument("--columns", type=Path, default=None,
                   help="CSV: the column map TOML (column, unit, stream)")  # fmt: skip
    q.add_argument("--for", dest="needs", default=None,
                   help="check the streams these commands read: estimate, identify")  # fmt: skip
    add_force(q)
    q.set_defaults(func=cmd_import)
