"""`statematch cache list|clear`: the built stores kept in the user cache folder."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("cache", help="list or clear the built databases in the user cache folder")
    parser.add_argument("action", choices=("list", "clear"), metavar="ACTION",
                        help="list: every cached store and whether it is fresh; clear: delete them")
    parser.add_argument("--cache-dir", type=Path, default=None,
                        help="the cache folder (default $STATEMATCH_CACHE, else $XDG_CACHE_HOME/statematch, "
                        "else ~/.cache/statematch)")
    parser.add_argument("--json", action="store_true", help="list: print the entries as JSON")
    parser.set_defaults(func=run)


def _size(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n} B"


def run(args: argparse.Namespace) -> int:
    from engine.cli.outputs import refuse
    from engine.core.cache import DigestMemo, clear_cache, list_entries, user_cache_dir
    from engine.database.cache import entry_status

    folder = args.cache_dir if args.cache_dir is not None else user_cache_dir()
    if folder.exists() and not folder.is_dir():
        return refuse(f"the cache folder {folder} is a file, not a folder")
    if args.action == "clear":
        removed, freed = clear_cache(folder)
        print(f"removed {removed} file{'s' if removed != 1 else ''} ({_size(freed)}) from {folder}")
        return 0
    memo = DigestMemo(folder)
    rows = []
    for entry in list_entries(folder):
        rows.append({"name": entry.name, "key": entry.key, "path": str(entry.path), "bytes": entry.bytes,
                     "built": time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(entry.modified)),
                     "manifest": entry.info.get("manifest"), "status": entry_status(entry.info, memo)})
    memo.save()
    if args.json:
        print(json.dumps({"cache_dir": str(folder), "entries": rows}, indent=2))
        return 0
    print(f"cache folder {folder}: {len(rows)} store{'s' if len(rows) != 1 else ''}, "
          f"{_size(sum(r['bytes'] for r in rows))}")
    for r in rows:
        print(f"  {r['name']}-{r['key']}.npz  {_size(r['bytes']):>10}  {r['built']}  {r['status']:<6}  "
              f"{r['manifest'] or '(manifest unknown)'}")
    return 0
