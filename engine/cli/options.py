"""Command-line options that several commands share, with the same meaning, help text and defaults."""

from __future__ import annotations

import argparse


def add_workers_flags(parser: argparse.ArgumentParser, does: str) -> None:
    """`--workers N` (`does` says what the workers run) and `--address` (a Ray cluster instead of this machine)."""
    parser.add_argument("--workers", type=int, default=None,
                        help=f'{does} (needs pip install ".[distributed]")')
    parser.add_argument("--address", default=None, help="with --workers: a Ray cluster address instead of this machine")


def add_reference_speeds_flag(parser: argparse.ArgumentParser) -> None:
    """`--reference-speeds`: the reference gait speeds instead of those measured from the database."""
    parser.add_argument("--reference-speeds", action="store_true",
                        help="use the reference gait speeds instead of speeds measured from the database")
