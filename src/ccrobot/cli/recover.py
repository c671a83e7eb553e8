"""``ccrobot recover LOG.partial -o FIXED.h5``: a complete runtime log from a killed run's."""

from __future__ import annotations

import argparse

from ccrobot.cli._parse import add_force
from ccrobot.files import check_outputs


def add_recover_parser(sub) -> None:
    p = sub.add_parser(
        "recover",
        help="a complete runtime log from the incomplete one a killed run left (LOG.partial)",
    )
    p.add_argument("log", help="the incomplete runtime log (ccrobot run --log X leaves X.partial)")
    p.add_argument("-o", "--out", required=True, help="the complete log to write (.h5)")
    add_force(p)
    p.set_defaults(func=cmd_recover)


def cmd_recover(args: argparse.Namespace) -> int:
    from ccrobot.runtime.log import read_log, recover_log

    check_outputs([args.out], force=args.force, inputs=[args.log])
    path = recover_log(args.log, args.out)
    rec = read_log(path)
    rows = ", ".join(f"{n} {s.time.size}" for n, s in rec.streams.items())
    print(f"wrote {path}: {rows} rows (up to the killed run's last flush)")
    return 0
