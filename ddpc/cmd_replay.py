"""``ddpc replay``: open a session recording with its layout, or compare several on one time
axis; recompute their metrics."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import tempfile
import threading
from pathlib import Path

from ddpc import argtypes as at

HELP = ("open a session .rrd in the Rerun web viewer (127.0.0.1) with the replay layout; "
        "several: overlaid, aligned on walk start")  # fmt: skip


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("files", nargs="+", type=Path, help="session recording(s) (.rrd)")
    p.add_argument("--layout", default=None,
                   help="layout name (live, replay, compare) or .rbl path")  # fmt: skip
    p.add_argument("--port", type=at.port, default=9876, help="viewer data (gRPC) port")
    p.add_argument("--web-port", type=at.port, default=9090, help="web viewer port")
    p.add_argument("--metrics", action="store_true", help="print the recomputed metrics (JSON)")
    p.add_argument("--no-viewer", action="store_true", help="do not start the viewer")
    p.add_argument("--out", type=Path, default=None,
                   help="with several files: keep the comparison recording here")  # fmt: skip
    p.add_argument("--duration", type=at.positive(), default=None,
                   help="exit after this many seconds")


def _layout(name: str) -> Path:
    from layouts.blueprints import LAYOUTS, layout_path, save_layouts

    if name in LAYOUTS:
        path = layout_path(name)
        if not path.is_file():
            save_layouts()
        return path
    return Path(name)


def _serve(files: list[Path], args: argparse.Namespace) -> int:
    from console.viewer import ViewerConfig, WebViewer

    viewer = WebViewer(files, ViewerConfig(args.port, args.web_port))
    print(f"replay: {viewer.url}", flush=True)
    done = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    try:
        done.wait(args.duration)
    except KeyboardInterrupt:
        pass
    finally:
        viewer.stop()
    return 0


def run(args: argparse.Namespace) -> int:
    from console.replay import recompute_metrics

    if len(args.files) == 1:
        if args.out is not None:
            print("ddpc replay: error: --out needs two or more recordings", file=sys.stderr)
            return 2
        if args.metrics or args.no_viewer:
            print(json.dumps(recompute_metrics(args.files[0]).as_dict()), flush=True)
        if args.no_viewer:
            return 0
        return _serve_one(args)
    return _compare(args)


def _serve_one(args: argparse.Namespace) -> int:
    from console.convert import to_lean
    from console.replay import format_of

    path = args.files[0]
    with tempfile.TemporaryDirectory(prefix="ddpc-replay-") as tmp:
        if format_of(path) == 1:  # a million tiny chunks an hour: the viewer cannot cope
            print(f"replay: {path} is a format 1 recording (every 1 kHz state); converting it "
                  "to the lean format for the viewer...", flush=True)  # fmt: skip
            path = to_lean(path, Path(tmp) / f"{path.stem}-lean.rrd")
        return _serve([path, _layout(args.layout or "replay")], args)


def _compare(args: argparse.Namespace) -> int:
    from console.compare import write_comparison
    from console.summary import format_table

    with tempfile.TemporaryDirectory(prefix="ddpc-compare-") as tmp:
        out = args.out or Path(tmp) / "compare.rrd"
        path, summaries = write_comparison(list(args.files), out)
        if args.metrics or args.no_viewer:
            print(json.dumps([s.metrics.as_dict() for s in summaries]), flush=True)
        else:
            print(format_table(summaries), flush=True)
        print(f"comparison: {path} (runs {', '.join(chr(65 + i) for i in range(len(summaries)))}"
              " aligned on walk start)", flush=True)  # fmt: skip
        if args.no_viewer:
            return 0
        return _serve([path, _layout(args.layout or "compare")], args)
