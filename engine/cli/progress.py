"""The CLI's progress bars (tqdm): one line on standard error redrawn in place, silent when that is not a
terminal (logs, pipes, CI) or with `--quiet`; `--progress` forces it on.

`ProgressBar` is a `progress(done, total, label)` callable, the signature `build_database` and the other
long-running functions call back with; `progress_bar(args)` makes one from a command's `--quiet` /
`--progress` flags (see `add_progress_flags`), `counting(bar, total)` adapts it to callbacks that only
pass a label per item (e.g. `evaluate`'s per-scenario callback), and `bar.write(line)` prints a line
above a drawn bar (or plainly when there is none) without tearing it.
"""

from __future__ import annotations

import argparse
import io
import os
import re
import sys
from typing import Any, Callable, TextIO

from tqdm import tqdm

LABEL_WIDTH = 40
"""Longest label shown beside the bar (longer ones keep their end: file names differ there)."""


class ProgressBar:
    """A tqdm bar fed `(done, total, label)` calls, drawn only when the stream is a terminal or forced."""

    def __init__(self, stream: TextIO, *, width: int = 30, enabled: bool | None = None, unit: str = "it") -> None:
        self.stream = stream
        self.width = width
        self.unit = unit
        self.enabled = _isatty(stream) if enabled is None else enabled
        self._bar: Any = None

    def __call__(self, done: int, total: int, label: str) -> None:
        if not self.enabled:
            return
        if self._bar is None or self._bar.total != total:
            self.close()
            columns, rows = _screen(self.stream)
            # ascii bars and no colour: readable in any terminal and in captured output
            self._bar = tqdm(total=total, file=self.stream, ascii=True, ncols=columns, nrows=rows, unit=self.unit,
                             bar_format="{percentage:3.0f}%|{bar:" + str(self.width) + "}| {n_fmt}/{total_fmt} "
                                        "[{elapsed}<{remaining}] {desc}",
                             leave=True, mininterval=0.1, disable=False)
        shown = label if len(label) <= LABEL_WIDTH else "..." + label[-(LABEL_WIDTH - 3):]
        self._bar.n = done
        self._bar.set_description_str(shown, refresh=False)
        self._bar.refresh()

    def write(self, line: str, file: TextIO | None = None) -> None:
        """Print `line` (default to stdout) above the bar, which is redrawn below it."""
        target = file or sys.stdout
        if self._bar is not None:
            self._bar.write(line, file=target)
        else:
            print(line, file=target, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> "ProgressBar":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _screen(stream: TextIO) -> tuple[int, int]:
    """(columns, rows) of the terminal, (100, 24) where it reports none: a fresh pty says 0 x 0, and tqdm
    hides a bar that does not fit the screen's rows."""
    try:
        size = os.get_terminal_size(stream.fileno())
        columns, rows = size.columns, size.lines
    except (AttributeError, ValueError, OSError, io.UnsupportedOperation):
        columns, rows = 0, 0
    return (columns if columns >= 40 else 100), (rows if rows >= 2 else 24)


def _isatty(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # a closed or foreign stream: no bar
        return False


def add_progress_flags(parser: argparse.ArgumentParser) -> None:
    """`--quiet` (no progress bar) and `--progress` (a bar even when stderr is not a terminal)."""
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--progress", action="store_true", help="show the progress bar even when not a terminal")


def progress_bar(args: argparse.Namespace, stream: TextIO | None = None, *, unit: str = "it") -> ProgressBar:
    """The bar a command's `--quiet` / `--progress` flags ask for, on stderr by default."""
    quiet, forced = getattr(args, "quiet", False), getattr(args, "progress", False)
    return ProgressBar(stream or sys.stderr, enabled=False if quiet else (True if forced else None), unit=unit)


def counting(bar: ProgressBar, total: int) -> Callable[[str], None]:
    """A `progress(label)` callback called as each of `total` items starts: the bar shows the items done."""
    state = {"started": 0}

    def step(label: str) -> None:
        bar(state["started"], total, label)
        state["started"] += 1

    return step


_STAGE_LINE = re.compile(r"^\[(?P<stage>[\w-]+)\] (?:iteration (?P<it>\d+)\s+loss (?P<loss>\S+)\s+(?P<s>[\d.]+) s|"
                         r"(?P<done>done:))")


def training_log(bar: ProgressBar, stages: list[str], budget_s: float, *, quiet: bool = False,
                 caps: dict[str, int] | None = None) -> Callable[[str], None]:
    """A `log(line)` callback for `engine.learned.train.train_model` (its lines: "[stage] iteration N  loss L
    T s" and "[stage] done: ..."): the bar shows the iterations done out of the stages' `caps` when given
    (a stage the budget stops early counts as its whole cap), else the seconds out of every stage's budget;
    the "done" lines print above it. Without a bar every line prints (only the "done" ones with `quiet`)."""
    finished: list[str] = []
    size = {s: float(caps[s] if caps is not None else budget_s) for s in stages}  # each stage's share of the bar
    total = int(round(sum(size.values())))

    def log(line: str) -> None:
        m = _STAGE_LINE.match(line)
        if m is None:
            bar.write(line)
            return
        stage = m.group("stage")
        if m.group("done"):
            finished.append(stage)
            if bar.enabled:
                bar(int(round(sum(size.get(s, 0.0) for s in finished))), total, f"{stage} done")
            bar.write(line)
        elif bar.enabled:
            into = float(m.group("it")) if caps is not None else float(m.group("s"))
            done = sum(size.get(s, 0.0) for s in finished) + min(into, size.get(stage, 0.0))
            bar(int(round(done)), total, f"{stage} it {m.group('it')} loss {m.group('loss')}")
        elif not quiet:
            bar.write(line)

    return log


__all__ = ["ProgressBar", "add_progress_flags", "counting", "progress_bar", "training_log"]
