"""A minimal Chrome DevTools Protocol client over aiohttp: launch headless Chromium on a page, evaluate
JavaScript in it, send key events. Enough for the `play` page's end-to-end tests."""

from __future__ import annotations

import asyncio
import itertools
import json
import os
import shutil
from pathlib import Path
from typing import Any

import aiohttp
import pytest


def chromium() -> str:
    for name in (os.environ.get("STATEMATCH_CHROMIUM"), "chromium", "chromium-browser", "google-chrome"):
        if name and shutil.which(name):
            return shutil.which(name)
    pytest.skip("no Chromium found (install the Debian `chromium` package or set STATEMATCH_CHROMIUM)")


class Browser:
    """One headless Chromium with one page at `url`; use as `async with Browser(url, profile) as page`."""

    def __init__(self, url: str, profile: Path) -> None:
        self.url, self.profile = url, profile
        self.proc: asyncio.subprocess.Process | None = None
        self.http: aiohttp.ClientSession | None = None
        self.ws: Any = None
        self._ids = itertools.count(1)

    async def __aenter__(self) -> "Browser":
        self.proc = await asyncio.create_subprocess_exec(
            chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-sync",
            "--disable-background-networking", "--disable-component-update", "--disable-dev-shm-usage",
            "--remote-debugging-address=127.0.0.1", "--remote-debugging-port=0", f"--user-data-dir={self.profile}",
            "--window-size=1000,640", self.url,
            stdout=asyncio.subprocess.DEVNULL, stderr=asyncio.subprocess.DEVNULL)
        port_file = self.profile / "DevToolsActivePort"
        for _ in range(200):  # up to 20 s for the browser to come up
            if port_file.is_file() and port_file.read_text().strip():
                break
            await asyncio.sleep(0.1)
        port = int(port_file.read_text().split()[0])
        self.http = aiohttp.ClientSession()
        target = None
        for _ in range(100):
            async with self.http.get(f"http://127.0.0.1:{port}/json/list") as r:
                pages = [t for t in await r.json() if t.get("type") == "page"]
            if pages:
                target = pages[0]
                break
            await asyncio.sleep(0.1)
        assert target is not None, "Chromium opened no page"
        self.ws = await self.http.ws_connect(target["webSocketDebuggerUrl"], max_msg_size=1 << 24)
        return self

    async def __aexit__(self, *exc: Any) -> None:
        if self.ws is not None:
            await self.ws.close()
        if self.http is not None:
            await self.http.close()
        if self.proc is not None and self.proc.returncode is None:
            self.proc.kill()
            await self.proc.wait()

    async def call(self, method: str, **params: Any) -> dict:
        msg_id = next(self._ids)
        await self.ws.send_str(json.dumps({"id": msg_id, "method": method, "params": params}))
        while True:
            msg = await asyncio.wait_for(self.ws.receive(), timeout=20)
            data = json.loads(msg.data)
            if data.get("id") == msg_id:
                if "error" in data:
                    raise AssertionError(f"{method}: {data['error']}")
                return data.get("result", {})

    async def eval(self, expression: str) -> Any:
        result = await self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        if "exceptionDetails" in result:
            raise AssertionError(f"{expression}: {result['exceptionDetails']}")
        return result["result"].get("value")

    async def wait_for(self, expression: str, timeout: float = 20.0) -> Any:
        """Poll `expression` until it is truthy; its value (AssertionError on timeout)."""
        loop = asyncio.get_running_loop()
        end = loop.time() + timeout
        value = None
        while loop.time() < end:
            try:
                value = await self.eval(expression)
            except AssertionError:
                value = None  # the page may be (re)loading
            if value:
                return value
            await asyncio.sleep(0.1)
        raise AssertionError(f"timed out waiting for {expression} (last value {value!r})")

    async def key(self, key: str, down: bool) -> None:
        code = f"Key{key.upper()}" if len(key) == 1 and key.isalpha() else key
        await self.call("Input.dispatchKeyEvent", type="keyDown" if down else "keyUp", key=key, code=code,
                        windowsVirtualKeyCode=ord(key.upper()) if len(key) == 1 else 0)
