"""`statematch play GRAPH [--database DB] [--port P]`: run a graph's character live in the browser, hot-reloading edits."""

from __future__ import annotations

import argparse
import asyncio
import importlib.util
import math
import sys

from engine.core.errors import StatematchError


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "play", help="run a graph live in the browser (keyboard/gamepad input, hot reload on save)",
        description="Serve a page at http://HOST:PORT/ that runs the graph's character at a fixed step. "
                    "Saving the graph, its database manifest or a montage clip reloads it; errors show in the page.")
    parser.add_argument("graph", metavar="GRAPH", help="gameplay graph YAML")
    parser.add_argument("--database", default=None, help="database manifest or store (default: the graph's `database:`)")
    parser.add_argument("--port", type=int, default=8765, help="port to serve on (default 8765; 0 picks a free one)")
    parser.add_argument("--host", default="127.0.0.1", help="loopback address to bind (default 127.0.0.1)")
    parser.add_argument("--bindings", default=None, help="YAML file overriding the derived key / gamepad bindings")
    parser.add_argument("--fps", type=float, default=30.0, help="fixed simulation steps per second (default 30)")
    parser.add_argument("--duration", type=float, default=None,
                        help="stop after this many seconds (default: run until Ctrl-C)")
    parser.add_argument("--cache-dir", default=None, help="where stores built from manifests are cached")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if importlib.util.find_spec("aiohttp") is None:
        raise StatematchError("`statematch play` needs aiohttp", hint='pip install "statematch[serve]"')
    if not (math.isfinite(args.fps) and 1.0 <= args.fps <= 240.0):
        raise StatematchError(f"--fps must be between 1 and 240, got {args.fps}")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise StatematchError(f"--duration must be a positive number of seconds, got {args.duration}")
    if not 0 <= args.port <= 65535:
        raise StatematchError(f"--port must be 0..65535, got {args.port}")
    from engine.serve.server import PlayServer, check_loopback, free_port
    from engine.serve.session import PlaySession

    host = check_loopback(args.host)
    port = args.port or free_port(host)
    session = PlaySession(args.graph, database=args.database, bindings_path=args.bindings,
                          cache_dir=args.cache_dir, step=1.0 / args.fps)
    for d in session.diagnostics:
        print(f"{d['where']}: {d['severity']} {d['code']}: {d['message']}", file=sys.stderr)

    def ready(url: str) -> None:
        print(f"playing {args.graph} at {url} (graph version {session.version}; Ctrl-C stops)", flush=True)

    def log(message: str) -> None:
        print(message, flush=True)
        for d in session.diagnostics:
            print(f"  {d['where']}: {d['severity']} {d['code']}: {d['message']}", flush=True)

    server = PlayServer(session, host, port, log=log)
    try:
        asyncio.run(server.serve(duration=args.duration, ready=ready))
    except OSError as error:
        raise StatematchError(f"cannot serve on {host}:{port}: {error.strerror or error}",
                              hint="pick another --port (or 0 for a free one)") from None
    return 0
