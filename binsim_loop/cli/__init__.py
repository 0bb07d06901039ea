"""The ``binsim-loop`` command line: one module per subcommand, errors as exit status 2.

Each subcommand module has ``add_parser(subparsers)``, which registers its parser and sets
``func`` to a ``run(args) -> int``. A `binsim_loop.errors.UserError` raised anywhere becomes one
line on standard error and exit status 2; so does a usage error of argparse.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from binsim_loop._version import __version__
from binsim_loop.errors import Interrupted, UserError
from binsim_loop.notices import LOGGER

__all__ = ["main"]

#: Subcommand modules, in the order ``--help`` lists them.
COMMANDS = ["render", "run", "cues", "plan", "figures", "montecarlo", "compare", "sweep"]


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every subcommand that is installed."""
    parser = argparse.ArgumentParser(
        prog="binsim-loop",
        description="Active binaural localization in simulation (Bustamante & Danès, IROS 2017).",
    )
    parser.add_argument("--version", action="version", version=f"binsim-loop {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"binsim_loop.cli.{name}")
        except ModuleNotFoundError as error:
            if error.name != f"binsim_loop.cli.{name}":
                raise
            continue
        module.add_parser(subparsers)
    return parser


class _OnceEach(logging.Filter):
    """Lets each distinct message through once."""

    def __init__(self):
        super().__init__()
        self.said: set[str] = set()

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        if message in self.said:
            return False
        self.said.add(message)
        return True


def _show_notes(command: str) -> logging.Handler:
    """Print the package's notes as ``binsim-loop COMMAND: note: …``, each once."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter(f"binsim-loop {command}: note: %(message)s"))
    handler.addFilter(_OnceEach())
    LOGGER.addHandler(handler)
    LOGGER.propagate = False
    return handler


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status."""
    try:
        return _main(argv)
    except KeyboardInterrupt:  # before a command started (while its modules were imported)
        print("binsim-loop: interrupted", file=sys.stderr)
        return 130


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    handler = _show_notes(args.command)
    try:
        return int(args.func(args) or 0)
    except UserError as error:
        print(f"binsim-loop {args.command}: error: {error}", file=sys.stderr)
        return 2
    except Interrupted as stop:
        print(f"binsim-loop {args.command}: {stop}", file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print(f"binsim-loop {args.command}: interrupted", file=sys.stderr)
        return 130
    finally:
        LOGGER.removeHandler(handler)
        LOGGER.propagate = True


if __name__ == "__main__":
    sys.exit(main())
