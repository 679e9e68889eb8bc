"""The `statematch play` web server (aiohttp, the `serve` extra): the live page, `/status` and a websocket.

Routes: `GET /` the viewer page in live mode (engine.viz.viewer.render_live_page) with the play client;
`GET /status` JSON (`graph_version`, `state`, `diagnostics`, ...); `GET /ws` a websocket: the server
sends `hello` (skeleton, bindings, version, diagnostics), then a `frame` per step and a `reload` after
each reload attempt; the page sends `{"type": "input", "values": {...}}`.

Three bounded loops run on one event loop: the stepper (one `PlaySession.step` per fixed step; after a
stall it skips ahead rather than running a burst), the watcher (polls the watched files' mtimes every
`watch_interval` s and prepares a reload in a worker thread, so the old graph keeps running meanwhile)
and, with `duration`, a timer that stops the server. Only loopback addresses are served.
"""

from __future__ import annotations

import asyncio
import ipaddress
import json
import socket
from pathlib import Path
from typing import Any, Callable

from engine.core.errors import StatematchError
from engine.serve.session import PlaySession

CLIENT = Path(__file__).with_name("play_client.js")
LOOPBACK_NAMES = ("localhost",)


def check_loopback(host: str) -> str:
    """`host` when it is a loopback address (127.0.0.0/8, ::1, localhost); a StatematchError otherwise."""
    if host in LOOPBACK_NAMES:
        return host
    try:
        if ipaddress.ip_address(host).is_loopback:
            return host
    except ValueError:
        pass
    raise StatematchError(f"play serves loopback addresses only, not {host!r}",
                          hint="use --host 127.0.0.1 (the default) or ::1")


def free_port(host: str = "127.0.0.1") -> int:
    """A port that is free on `host` right now (for tests and `--port 0`)."""
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def page_html(session: PlaySession) -> str:
    from engine.viz.viewer import render_live_page

    if session.engine is None:
        names, parents = [], []
    else:
        sk = session.engine.db.skeleton
        names, parents = list(sk.names), [int(p) for p in sk.parents]
    return render_live_page(names, parents, title=f"play · {session.graph_path.name}",
                            script=CLIENT.read_text(encoding="utf-8"))


class PlayServer:
    """Serves one PlaySession (see the module docstring)."""

    def __init__(self, session: PlaySession, host: str = "127.0.0.1", port: int = 8765, *,
                 watch_interval: float = 0.25, log: Callable[[str], None] | None = None) -> None:
        self.session = session
        self.host = check_loopback(host)
        self.port = int(port)
        self.watch_interval = float(watch_interval)
        self.log = log or (lambda _msg: None)
        self._sockets: set[Any] = set()
        self._stop: asyncio.Event | None = None
        self._samples = None

    # -- routes ------------------------------------------------------------------------------------
    def app(self) -> Any:
        from aiohttp import web

        app = web.Application()
        app.router.add_get("/", self._index)
        app.router.add_get("/status", self._status)
        app.router.add_get("/ws", self._ws)
        return app

    async def _index(self, request: Any) -> Any:
        from aiohttp import web

        return web.Response(text=page_html(self.session), content_type="text/html")

    async def _status(self, request: Any) -> Any:
        from aiohttp import web

        return web.json_response(self.session.status())

    async def _ws(self, request: Any) -> Any:
        from aiohttp import WSMsgType, web

        ws = web.WebSocketResponse(heartbeat=10.0, max_msg_size=1 << 16)
        await ws.prepare(request)
        self._sockets.add(ws)
        try:
            await ws.send_str(json.dumps(self.session.hello()))
            async for msg in ws:
                if msg.type != WSMsgType.TEXT:
                    continue
                try:
                    data = json.loads(msg.data)
                except json.JSONDecodeError:
                    continue
                if isinstance(data, dict) and data.get("type") == "input" and isinstance(data.get("values"), dict):
                    self.session.set_inputs(data["values"])
        finally:
            self._sockets.discard(ws)
        return ws

    async def _broadcast(self, message: dict[str, Any]) -> None:
        text = json.dumps(message, allow_nan=False)
        for ws in list(self._sockets):
            if ws.closed:
                self._sockets.discard(ws)
                continue
            try:
                await ws.send_str(text)
            except (ConnectionError, RuntimeError):
                self._sockets.discard(ws)

    # -- loops -------------------------------------------------------------------------------------
    async def _stepper(self) -> None:
        loop = asyncio.get_running_loop()
        step = self.session.step_s
        due = loop.time()
        assert self._stop is not None
        while not self._stop.is_set():
            message = self.session.step()
            if message is not None and self._sockets:
                await self._broadcast(message)
            due += step
            now = loop.time()
            if due < now - 0.25:  # stalled (a reload, a slow machine): skip ahead, no burst
                due = now
            await asyncio.sleep(max(due - now, 0.0))

    async def _watcher(self) -> None:
        loop = asyncio.get_running_loop()
        assert self._stop is not None
        while not self._stop.is_set():
            await asyncio.sleep(self.watch_interval)
            if not self.session.files_changed():
                continue
            await asyncio.sleep(0.05)  # let an editor finish writing
            candidate = await loop.run_in_executor(None, self.session.prepare)
            ok = self.session.commit(candidate)
            self.log(f"reload {'ok, version ' + str(self.session.version) if ok else 'failed'}"
                     f" ({len(self.session.diagnostics)} diagnostic(s))")
            await self._broadcast({"type": "reload", "ok": ok, **self.session.hello()})

    async def serve(self, duration: float | None = None, ready: Callable[[str], None] | None = None) -> None:
        """Serve until `stop()` (or `duration` seconds); `ready(url)` is called once listening."""
        from aiohttp import web

        self._stop = asyncio.Event()
        runner = web.AppRunner(self.app(), access_log=None)
        await runner.setup()
        site = web.TCPSite(runner, self.host, self.port)
        await site.start()
        url = f"http://{self.host if ':' not in self.host else '[' + self.host + ']'}:{self.port}/"
        if ready is not None:
            ready(url)
        tasks = [asyncio.create_task(self._stepper()), asyncio.create_task(self._watcher())]
        try:
            if duration is not None:
                try:
                    await asyncio.wait_for(self._stop.wait(), timeout=duration)
                except asyncio.TimeoutError:
                    pass
            else:
                await self._stop.wait()
        finally:
            self._stop.set()
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
            for ws in list(self._sockets):
                await ws.close()
            await runner.cleanup()

    def stop(self) -> None:
        if self._stop is not None:
            self._stop.set()


__all__ = ["PlayServer", "check_loopback", "free_port", "page_html"]
