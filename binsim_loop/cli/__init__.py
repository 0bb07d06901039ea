"""The ``binsim-loop`` command line: one module per subcommand, errors as exit status 2.

Each subcommand module has ``add_parser(subparsers)``, which registers its parser and sets
``func`` to a ``run(args) -> int``. `main` is the one place where failures become messages:

- a `binsim_loop.errors.UserError` raised anywhere, an `OSError` (a file that cannot be written,
  a full disk), a `MemoryError` and a usage error of argparse become **one line** on standard
  error, ``binsim-loop COMMAND: error: …`` (control characters escaped), and exit status 2;
- Ctrl-C (`KeyboardInterrupt`, `binsim_loop.errors.Interrupted`) becomes one line and exit
  status 130, as a shell expects;
- anything else is a bug: its traceback, then one line asking for a report, and exit status 1.

Each command writes its ``--out`` folder through `binsim_loop.outputs.results_folder`: held
while it writes, its outputs replaced as a set, and a folder it created removed again if it
fails before saving anything, so a refused command leaves nothing behind. Notes (`binsim_loop.notices`) are the other
lines a command may print: ``binsim-loop COMMAND: note: …``.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import importlib
import logging
import platform
import signal
import sys
import threading
import traceback
import warnings
from pathlib import Path

from binsim_loop._version import __version__
from binsim_loop.errors import Interrupted, UserError, one_line
from binsim_loop.notices import LOGGER

__all__ = ["main"]

#: Subcommand modules, in the order ``--help`` lists them.
COMMANDS = ["render", "run", "cues", "plan", "figures", "montecarlo", "compare", "sweep"]


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every subcommand that is installed."""
    parser = _OneLineParser(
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


class _OneLineParser(argparse.ArgumentParser):
    """argparse whose usage errors are one line (the usage itself is in ``--help``)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status (2: the user's mistake; 1: a bug)."""
    with _ctrl_c_seen() as seen:
        try:
            return _main(argv, seen)
        except KeyboardInterrupt:  # before a command started (while its modules were imported)
            print("binsim-loop: interrupted", file=sys.stderr)
            return 130
        except Exception:
            if not seen:
                raise
            # Ctrl-C while a module was imported, which an extension turned into another error
            # (numpy's import says "PyCapsule_Import could not import module ...")
            print("binsim-loop: interrupted", file=sys.stderr)
            return 130


@contextlib.contextmanager
def _ctrl_c_seen():
    """A list that holds SIGINT once Ctrl-C was pressed (Python's KeyboardInterrupt kept)."""
    seen: list[int] = []
    if (
        threading.current_thread() is not threading.main_thread()
        or signal.getsignal(signal.SIGINT) is not signal.default_int_handler
    ):
        yield seen
        return

    def interrupted(signum, frame):
        seen.append(signum)
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, interrupted)
    try:
        yield seen
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def _main(argv: list[str] | None, seen: list[int] = ()) -> int:
    parser = build_parser()
    args = _parse(parser, argv)
    handler = _show_notes(args.command)
    try:
        with warnings.catch_warnings():
            # a Python warning (numpy's, matplotlib's) that reaches a user is shown as a note,
            # one line, once; the test suite turns every warning into an error instead
            warnings.showwarning = _warning_as_note
            status = int(args.func(args) or 0)
    except BaseException as failure:  # noqa: BLE001 - the one funnel; SystemExit re-raised
        if isinstance(failure, SystemExit):
            raise
        if seen and not isinstance(failure, UserError | Interrupted):
            failure = KeyboardInterrupt()  # what Ctrl-C broke is no bug to report
        status = _report(args.command, failure)
    finally:
        LOGGER.removeHandler(handler)
        LOGGER.propagate = True
    return status


def _parse(parser: argparse.ArgumentParser, argv: list[str] | None) -> argparse.Namespace:
    """Parse the command line; an option the subcommand does not know points to its help.

    (argparse's own ``parse_args`` reports unknown options from the top-level parser, which
    sends the user to ``binsim-loop --help`` rather than to ``binsim-loop run --help``.)
    """
    args, extras = parser.parse_known_args(argv)
    if extras:
        import difflib

        subparser = _subparser(parser, args.command)
        known = [s for action in subparser._actions for s in action.option_strings]
        unknown = extras[0].split("=", 1)[0]
        close = difflib.get_close_matches(unknown, known, n=1) if unknown.startswith("-") else []
        hint = f" (did you mean {close[0]}?)" if close else ""
        subparser.error(f"unrecognized arguments: {' '.join(extras)}{hint}")
    return args


def _subparser(parser: argparse.ArgumentParser, command: str) -> argparse.ArgumentParser:
    """The parser of subcommand ``command``."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action.choices[command]
    raise KeyError(command)  # pragma: no cover - every command has a subparser


def _warning_as_note(message, category, filename, lineno, file=None, line=None) -> None:
    """`warnings.showwarning` for the command line: ``note: Category: message (file.py:12)``."""
    from binsim_loop.notices import note

    note(f"{category.__name__}: {message} ({Path(filename).name}:{lineno})")


def _report(command: str, failure: BaseException) -> int:
    """Print ``failure`` for the user; its exit status."""
    say = f"binsim-loop {command}"
    if isinstance(failure, UserError):
        print(f"{say}: error: {one_line(failure)}", file=sys.stderr)
        return 2
    if isinstance(failure, Interrupted):
        print(f"{say}: {one_line(failure)}", file=sys.stderr)
        return 130
    if isinstance(failure, KeyboardInterrupt):
        print(f"{say}: interrupted", file=sys.stderr)
        return 130
    if isinstance(failure, OSError):
        print(f"{say}: error: {one_line(_os_error(failure))}", file=sys.stderr)
        return 2
    if isinstance(failure, MemoryError):
        print(
            f"{say}: error: out of memory; ask for less (shorter durations, fewer steps or runs)",
            file=sys.stderr,
        )
        return 2
    traceback.print_exception(failure, file=sys.stderr)
    print(
        f"{say}: internal error ({type(failure).__name__}): this is a bug in binsim-loop "
        f"{__version__} (Python {platform.python_version()}); please report it with the "
        "command line and the scenario file",
        file=sys.stderr,
    )
    return 1


def _os_error(error: OSError) -> str:
    """One sentence for an operating-system error: what, on which file, and why."""
    name = error.filename
    where = f" {name}" if name else ""
    if error.errno == errno.ENOSPC:
        return f"the disk is full (writing{where or ' the outputs'}); free some space and rerun"
    if error.errno == errno.EDQUOT:
        return f"disk quota exceeded (writing{where or ' the outputs'})"
    reason = error.strerror or type(error).__name__
    return f"{name}: {reason}" if name else f"{reason} ({error})"


if __name__ == "__main__":
    sys.exit(main())
