"""``ddpc summary``: a session's summary from its recording, several side by side, or a user's
history and trends."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HELP = "summarize session recordings (side by side) or a user's history and trends"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("files", nargs="*", type=Path, help="session recordings (.rrd)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument("--user", default=None, help="print this user's session history instead")
    p.add_argument("--png", nargs="?", const="", default=None, metavar="PATH",
                   help="with --user: save the trend plots (default <data>/users/NAME/"
                   "trends.png)")  # fmt: skip
    p.add_argument("--data", type=Path, default=None,
                   help="data folder (default: $EXO_DDPC_DATA or ./data)")  # fmt: skip


def _history(args: argparse.Namespace) -> int:
    from console.trends import plot_png, trends
    from store.folder import default_root
    from store.history import SessionHistory

    root = args.data if args.data is not None else default_root()
    hist = SessionHistory(root)
    entries = hist.entries(args.user)
    if not entries:
        have = ", ".join(hist.users()) or "none yet"
        print(f"ddpc summary: error: no sessions of user {args.user!r} in {hist.dir} "
              f"(users: {have})", file=sys.stderr)  # fmt: skip
        return 2
    if args.json:
        print(json.dumps(entries))
    else:
        t = trends(entries)
        head = "session" + " " * 18 + "started                   " + "  ".join(t.series)
        print(head)
        for i, s in enumerate(t.sessions):
            vals = "  ".join(f"{t.series[k][i]:>{len(k)}.3g}" for k in t.series)
            print(f"{s:<25}{t.started[i]:<26}{vals}")
    if args.png is not None:
        path = Path(args.png) if args.png else hist.path(args.user).parent / "trends.png"
        print(f"trends: {plot_png(trends(entries), args.user, path)}")
    return 0


def run(args: argparse.Namespace) -> int:
    from console.replay import summarize
    from console.summary import format_table

    if args.user is not None:
        if args.files:
            print("ddpc summary: error: give recordings or --user, not both", file=sys.stderr)
            return 2
        return _history(args)
    if args.png is not None:
        print("ddpc summary: error: --png needs --user NAME", file=sys.stderr)
        return 2
    if not args.files:
        print("ddpc summary: error: give one or more session .rrd files, or --user NAME",
              file=sys.stderr)  # fmt: skip
        return 2
    summaries = [summarize(f) for f in args.files]
    if args.json:
        out = [s.as_dict() for s in summaries]
        print(json.dumps(out[0] if len(out) == 1 else out))
    else:
        print(format_table(summaries))
    return 0
