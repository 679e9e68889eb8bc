"""Entry point of `statematch`: one sub-command per module `engine.cli.cmd_<name>`.

Each command module defines `register(subparsers)`, which adds its parser and sets `func(args) -> int`.
Bad input raises a StatematchError; it is rendered here once, without a traceback, with exit status 1.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys

from engine import __version__
from engine.core.errors import StatematchError

# Listed in the order `statematch --help` shows them; a command appears once its module exists.
COMMANDS = ("demo", "run", "eval", "build", "inspect", "validate", "graph", "schema", "view",
            "play", "learn", "rollout", "tune", "cache")
# Commands that load gameplay graphs (and the YAML they name) and so take `--include-root`.
INCLUDE_ROOT_COMMANDS = ("demo", "run", "validate", "graph")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="statematch",
        description="Gameplay state machines in YAML driving motion matching.",
    )
    parser.add_argument("--version", action="version", version=f"statematch {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        module_name = f"engine.cli.cmd_{name}"
        if importlib.util.find_spec(module_name) is None:
            continue
        importlib.import_module(module_name).register(subparsers)
    for name in INCLUDE_ROOT_COMMANDS:
        sub = subparsers.choices.get(name)
        if sub is not None:
            sub.add_argument(
                "--include-root", metavar="DIR", default=None,
                help="folder `!include`s may read from (default: each top-level file's own folder)")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    from engine.core.yamlio import include_root_set

    try:
        scope = include_root_set(getattr(args, "include_root", None))
    except StatematchError as error:
        print(f"statematch: error: --include-root: {error.message}", file=sys.stderr)
        return 2
    try:
        with scope:
            return int(args.func(args) or 0)
    except StatematchError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    except OSError as error:  # a path the OS refuses (too long, a folder where a file was asked, ...)
        where = f" {error.filename}" if getattr(error, "filename", None) else ""
        print(f"error: cannot use{where[:300]}: {error.strerror or error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
