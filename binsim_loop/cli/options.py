"""Options shared by the subcommands, defined once."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from binsim_loop.errors import UserError
from binsim_loop.simulation.batch import dask_executor, local_executor

__all__ = ["add_batch_arguments", "add_scenario_arguments", "batch_executor", "out_folder"]

#: Most runs a batch command is asked for (per configuration), and most local processes.
MAX_RUNS, MAX_JOBS = 100_000, 256


def add_scenario_arguments(parser: argparse.ArgumentParser, scenario: bool = True) -> None:
    """``SCENARIO``, ``--out DIR`` and ``--set KEY=VALUE`` (repeatable)."""
    if scenario:
        parser.add_argument("scenario", help="scenario TOML file")
    parser.add_argument("--out", required=True, type=out_folder, help="output folder (created)")
    if scenario:
        parser.add_argument(
            "--set",
            action="append",
            default=[],
            metavar="KEY=VALUE",
            help="override a scenario key (TOML value; a bare word is a string)",
        )


def out_folder(text: str) -> str:
    """``--out``: a folder name the system can create (no NUL, no control character, not too long).

    Raises
    ------
    argparse.ArgumentTypeError
        One line, before any work.
    """
    if not text:
        raise argparse.ArgumentTypeError("must name a folder")
    if "\0" in text or any(ord(c) < 32 or ord(c) == 127 for c in text):
        raise argparse.ArgumentTypeError(
            f"{text!r}: must not hold a NUL, newline or other control character"
        )
    if len(os.fsencode(text)) > 4096 or any(len(os.fsencode(p)) > 255 for p in Path(text).parts):
        raise argparse.ArgumentTypeError(
            f"{text[:60]!r}...: too long (at most 4096 bytes, 255 per name)"
        )
    return text


def add_batch_arguments(parser: argparse.ArgumentParser, runs: int, runs_help: str) -> None:
    """``--runs``, ``--jobs``, ``--scheduler`` and ``--quiet`` of the batch commands."""
    parser.add_argument("--runs", type=int, default=runs, help=f"{runs_help} (default {runs})")
    parser.add_argument("--jobs", type=int, default=2, help="local worker processes (default 2)")
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="a Dask scheduler (e.g. tcp://host:8786) instead of local processes",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    parser.add_argument(
        "--recompute",
        action="store_true",
        help="replace saved runs computed from other inputs (default: stop and say which key "
        "differs)",
    )


def batch_executor(args: argparse.Namespace):
    """Check ``--runs``/``--jobs`` and return the executor's context manager."""
    if not 1 <= args.runs <= MAX_RUNS:
        raise UserError(f"--runs: must be from 1 to {MAX_RUNS}, got {args.runs}")
    if not 1 <= args.jobs <= MAX_JOBS:
        raise UserError(f"--jobs: must be from 1 to {MAX_JOBS} local processes, got {args.jobs}")
    return dask_executor(args.scheduler) if args.scheduler else local_executor(args.jobs)
