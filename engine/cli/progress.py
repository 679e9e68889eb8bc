"""The CLI's progress bars: one line on standard error redrawn in place, silent when that is not a
terminal (logs, pipes, CI) or with `--quiet`; `--progress` forces it on.

`ProgressBar` is a `progress(done, total, label)` callable, the signature `build_database` and the other
long-running functions call back with; `progress_bar(args)` makes one from a command's `--quiet` /
`--progress` flags (see `add_progress_flags`), and `counting(bar, total)` adapts it to callbacks that
only pass a label per item (e.g. `evaluate`'s per-scenario callback).
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Callable, TextIO


class ProgressBar:
    """A one-line text progress bar redrawn in place (only when the stream is a terminal or forced)."""

    def __init__(self, stream: TextIO, *, width: int = 30, enabled: bool | None = None) -> None:
        self.stream = stream
        self.width = width
        self.enabled = stream.isatty() if enabled is None else enabled
        self.start = time.perf_counter()
        self.drawn = False

    def __call__(self, done: int, total: int, label: str) -> None:
        if not self.enabled:
            return
        share = done / total if total else 1.0
        filled = int(round(share * self.width))
        bar = "#" * filled + "-" * (self.width - filled)
        shown = label if len(label) <= 40 else "..." + label[-37:]
        elapsed = time.perf_counter() - self.start
        self.stream.write(f"\r[{bar}] {done}/{total} {elapsed:5.1f}s {shown:<40}")
        self.stream.flush()
        self.drawn = True

    def close(self) -> None:
        if self.drawn:
            self.stream.write("\n")
            self.stream.flush()
            self.drawn = False

    def __enter__(self) -> "ProgressBar":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def add_progress_flags(parser: argparse.ArgumentParser) -> None:
    """`--quiet` (no progress bar) and `--progress` (a bar even when stderr is not a terminal)."""
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--progress", action="store_true", help="show the progress bar even when not a terminal")


def progress_bar(args: argparse.Namespace, stream: TextIO | None = None) -> ProgressBar:
    """The bar a command's `--quiet` / `--progress` flags ask for, on stderr by default."""
    quiet, forced = getattr(args, "quiet", False), getattr(args, "progress", False)
    return ProgressBar(stream or sys.stderr, enabled=False if quiet else (True if forced else None))


def counting(bar: ProgressBar, total: int) -> Callable[[str], None]:
    """A `progress(label)` callback called as each of `total` items starts: the bar shows the items done."""
    state = {"started": 0}

    def step(label: str) -> None:
        bar(state["started"], total, label)
        state["started"] += 1

    return step


__all__ = ["ProgressBar", "add_progress_flags", "counting", "progress_bar"]
