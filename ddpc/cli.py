"""``ddpc``: the one command line of exo-ddpc.

Each subcommand lives in its own module ``ddpc.cmd_<name>`` exposing
``HELP: str``, ``add_arguments(parser)`` and ``run(args) -> int``. Modules are imported
lazily so that ``ddpc bench`` does not pay for MuJoCo or Viser imports.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

# One BLAS thread: two made pinv slower and spiky on this 2-core machine, and the 100 Hz
# planner must not compete with the 1 kHz loop. Set before numpy is imported anywhere.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

COMMANDS: dict[str, str] = {
    "console": "ddpc.cmd_console",
    "sim": "ddpc.cmd_sim",
    "planner": "ddpc.cmd_planner",
    "walk": "ddpc.cmd_walk",
    "collect": "ddpc.cmd_collect",
    "fit": "ddpc.cmd_fit",
    "tune": "ddpc.cmd_tune",
    "eval": "ddpc.cmd_eval",
    "replay": "ddpc.cmd_replay",
    "summary": "ddpc.cmd_summary",
    "bench": "ddpc.cmd_bench",
    "keys": "ddpc.cmd_keys",
}


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every subcommand (a module that fails to import raises)."""
    parser = argparse.ArgumentParser(prog="ddpc", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, path in COMMANDS.items():
        module = importlib.import_module(path)
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_module=module)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``ddpc`` console script."""
    from ddpc.realtime import tune_allocator

    tune_allocator()
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "_module", None) is None:
        parser.print_help()
        return 2
    from core.errors import DdpcError

    try:
        return int(args._module.run(args) or 0)
    except DdpcError as exc:
        print(f"ddpc {args.command}: error: {exc.message}", file=sys.stderr)
        for key, value in exc.diagnostics.items():
            print(f"  {key}: {value}", file=sys.stderr)
        return 2
    except OSError as exc:  # a file the command was told to read or write
        print(f"ddpc {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
