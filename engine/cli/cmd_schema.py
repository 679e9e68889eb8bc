"""`statematch schema --out schemas/`: write the JSON Schemas of everything users author in YAML."""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
from pathlib import Path
from typing import Callable

# file name -> "module:function" returning the committed schema text (each layer owns its format);
# entries whose module or function does not exist are skipped.
SCHEMAS = {
    "graph.schema.json": "engine.graph.schema:graph_schema_text",
    "database.schema.json": "engine.database.manifest:manifest_schema_text",
    "scenario.schema.json": "engine.eval.scenario:scenario_schema_text",
}


def available_schemas() -> dict[str, Callable[[], str]]:
    """The registered schema-text functions that exist."""
    out = {}
    for filename, target in SCHEMAS.items():
        module_name, func = target.split(":")
        if importlib.util.find_spec(module_name) is None:
            continue
        fn = getattr(importlib.import_module(module_name), func, None)
        if fn is not None:
            out[filename] = fn
    return out


def render_schemas() -> dict[str, str]:
    """file name -> deterministic schema text."""
    return {name: fn() for name, fn in available_schemas().items()}


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("schema", help="write the JSON Schemas of graphs and manifests")
    parser.add_argument("--out", default="schemas", help="folder to write into (default schemas/)")
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 if a committed schema differs from the models")
    parser.add_argument("--force", action="store_true", help="replace existing files that are not JSON")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from engine.cli.outputs import output_problem, refuse, write_failed
    from engine.core.atomic import atomic_write_text

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        return refuse(f"--out {out} is a file, not a folder; give the folder to write the schemas into")
    stale = []
    for name, text in render_schemas().items():
        path = out / name
        if not args.check and out.is_dir():
            problem = output_problem(path, "json", force=args.force, option="--out")
            if problem is not None:
                return refuse(problem)
        current = path.read_text(encoding="utf-8", errors="replace") if path.is_file() else None
        if args.check:
            if current != text:
                stale.append(name)
            continue
        if current != text:
            try:
                out.mkdir(parents=True, exist_ok=True)
                atomic_write_text(path, text)
            except OSError as error:
                return write_failed(path, error)
            print(f"wrote {path}")
        else:
            print(f"{path} is up to date")
    if stale:
        print(f"out of date: {', '.join(stale)} (run `statematch schema --out {out}`)", file=sys.stderr)
        return 1
    return 0
