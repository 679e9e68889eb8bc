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
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except StatematchError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
