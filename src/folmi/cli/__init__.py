"""The ``folmi`` command line: argument parsing and printing only."""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from ..io import InputError

# one module per subcommand, each with register(subparsers) and run(args) -> exit code
COMMANDS = ["analyze", "design", "plot", "reproduce", "simulate", "verify"]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line on stderr, exit 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = _Parser(
        prog="folmi",
        description="Design and certify robust controllers for fractional-order interval systems.",
    )
    parser.add_argument("--version", action="version", version=f"folmi {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except InputError as exc:
        print(f"folmi {args.command}: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `folmi verify ... | head`: quiet, as a SIGPIPE would be
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except KeyboardInterrupt:
        print(f"folmi {args.command}: interrupted", file=sys.stderr)
        return 130
