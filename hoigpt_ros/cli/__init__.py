"""The ``hoigpt`` command line.

Each module in this package that defines ``register(subparsers)`` adds its own
subcommands; one that defines ``register_bench(bench_subparsers)`` adds
``hoigpt bench <name>`` benchmarks. A registered parser sets ``func`` (called with the
parsed namespace, returning the exit status) through ``set_defaults``.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from typing import List, Optional

from .. import __version__
from ..core.errors import HOIError

EXIT_OK, EXIT_FAIL, EXIT_BAD_INPUT = 0, 1, 2


def _command_modules():
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if not info.name.startswith("_"):
            yield importlib.import_module(f"{__name__}.{info.name}")


def build_parser() -> argparse.ArgumentParser:
    """Build the ``hoigpt`` parser with every registered subcommand."""
    parser = argparse.ArgumentParser(
        prog="hoigpt", description="HOIGPT-ROS: hand-object interaction generation, "
        "captioning, retargeting and MuJoCo verification.")
    parser.add_argument("--version", action="version", version=f"hoigpt {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    bench = sub.add_parser("bench", help="benchmarks that print figures beside a baseline")
    bench_sub = bench.add_subparsers(dest="bench", metavar="BENCH")
    bench.set_defaults(func=lambda args: (bench.print_help(), EXIT_BAD_INPUT)[1])
    for module in _command_modules():
        if hasattr(module, "register"):
            module.register(sub)
        if hasattr(module, "register_bench"):
            module.register_bench(bench_sub)
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    """Entry point of the ``hoigpt`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        return int(args.func(args) or 0)
    except HOIError as exc:
        print(f"error [{exc.code}]: {exc.message}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
