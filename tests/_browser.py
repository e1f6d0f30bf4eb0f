"""Headless-Chromium harness for the HTML report tests (shared by ``test_report_browser.py`` and
``test_demo.py``; the ``browser`` fixture is in ``conftest.py``).

:class:`Browser` starts Debian's ``chromium`` itself (``--remote-debugging-port=0``; the port is read from
the "DevTools listening on ws://..." line on stderr) and drives its first page over the DevTools
protocol; :func:`inspect_page` opens a file and returns the console errors, uncaught exceptions,
requests outside the file, the decoded images and the videos' metadata. Chromium missing is a failure,
not a skip: the project's bootstrap installs it.
"""

from __future__ import annotations

import json
import queue
import re
import shutil
import subprocess
import threading
import time
import urllib.request
from pathlib import Path
from typing import Any

import pytest
import websocket  # dev dependency: websocket-client

__all__ = ["Browser", "find_chromium", "inspect_page"]

_BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def find_chromium() -> str:
    for name in _BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    pytest.fail(
        "headless Chromium is required for the report test but none was found on PATH "
        f"(looked for {', '.join(_BROWSERS)}); install it with `apt-get install -y chromium` "
        "(scripts/bootstrap.sh does this in CI)",
        pytrace=False,
    )


class Browser:
    """A headless Chromium process and a DevTools websocket to its first page."""

    def __init__(self, exe: str, profile: str) -> None:
        self.proc = subprocess.Popen(
            [
                exe,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--no-first-run",
                "--no-default-browser-check",
                "--disable-extensions",
                "--disable-background-networking",
                "--disable-component-update",
                "--mute-audio",
                "--remote-debugging-port=0",
                f"--user-data-dir={profile}",
                "about:blank",
            ],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        lines: queue.Queue[str] = queue.Queue()
        self.ws: Any = None

        def pump() -> None:
            assert self.proc.stderr is not None
            for line in self.proc.stderr:
                lines.put(line)

        self._pump = threading.Thread(target=pump, daemon=True)
        self._pump.start()
        deadline = time.monotonic() + 20.0
        port = None
        seen: list[str] = []
        while time.monotonic() < deadline and port is None:
            try:
                line = lines.get(timeout=0.2)
            except queue.Empty:
                if self.proc.poll() is not None:
                    break
                continue
            seen.append(line)
            m = re.search(r"DevTools listening on ws://[^:]+:(\d+)/", line)
            if m:
                port = int(m.group(1))
        if port is None:
            self.close()
            raise RuntimeError("chromium did not report a DevTools port; stderr:\n" + "".join(seen[-20:]))
        self.port = port
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as resp:
            targets = json.loads(resp.read())
        page = next(t for t in targets if t.get("type") == "page")
        self.ws = websocket.create_connection(page["webSocketDebuggerUrl"], timeout=10, suppress_origin=True)
        self._id = 0
        self.events: list[dict[str, Any]] = []

    def send(
        self, method: str, params: dict[str, Any] | None = None, *, timeout: float = 15.0
    ) -> dict[str, Any]:
        """Send one command and wait for its reply; events that arrive meanwhile are kept."""
        self._id += 1
        my_id = self._id
        self.ws.send(json.dumps({"id": my_id, "method": method, "params": params or {}}))
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            msg = json.loads(self.ws.recv())
            if msg.get("id") == my_id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            if "method" in msg:
                self.events.append(msg)
        raise TimeoutError(method)

    def wait_event(self, method: str, *, timeout: float = 15.0) -> dict[str, Any]:
        for ev in self.events:
            if ev["method"] == method:
                return ev
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            msg = json.loads(self.ws.recv())
            if "method" in msg:
                self.events.append(msg)
                if msg["method"] == method:
                    return msg
        raise TimeoutError(method)

    def evaluate(self, expression: str) -> Any:
        res = self.send(
            "Runtime.evaluate", {"expression": expression, "returnByValue": True, "awaitPromise": True}
        )
        if "exceptionDetails" in res:
            raise RuntimeError(f"evaluate failed: {res['exceptionDetails']}")
        return res["result"].get("value")

    def close(self) -> None:
        ws = getattr(self, "ws", None)
        if ws is not None:
            try:
                ws.close()
            except Exception:  # noqa: BLE001 - best effort during teardown
                pass
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
        self._pump.join(timeout=5)
        if self.proc.stderr is not None:
            self.proc.stderr.close()


def inspect_page(b: Browser, path: Path) -> dict[str, Any]:
    """Load ``path`` and return what the checks need: problems found and per-element facts."""
    b.events.clear()
    url = path.resolve().as_uri()
    b.send("Page.navigate", {"url": url})
    b.wait_event("Page.loadEventFired", timeout=20.0)
    images = b.evaluate(
        "Array.from(document.images).map(i => ({complete: i.complete, w: i.naturalWidth, h: i.naturalHeight}))"
    )
    videos = b.evaluate(
        """Promise.all(Array.from(document.querySelectorAll('video')).map(v => new Promise(res => {
               const done = () => res({ready: v.readyState, w: v.videoWidth, h: v.videoHeight,
                                       error: v.error ? v.error.code : null});
               if (v.readyState >= 1 || v.error) { done(); return; }
               v.addEventListener('loadedmetadata', done, {once: true});
               v.addEventListener('error', done, {once: true});
               setTimeout(done, 5000);
           })))"""
    )
    title = b.evaluate("document.title")
    n_figures = b.evaluate("document.querySelectorAll('figure img').length")
    n_scripts = b.evaluate("document.scripts.length")
    # let late console messages arrive
    b.send("Runtime.evaluate", {"expression": "1"})
    problems: list[str] = []
    for ev in b.events:
        m, p = ev["method"], ev.get("params", {})
        if m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert", "warning"):
            problems.append(
                f"console {p['type']}: {[a.get('value', a.get('description')) for a in p.get('args', [])]}"
            )
        elif m == "Runtime.exceptionThrown":
            problems.append(f"exception: {p.get('exceptionDetails', {}).get('text')}")
        elif m == "Log.entryAdded" and p.get("entry", {}).get("level") in ("error", "warning"):
            problems.append(
                f"log {p['entry']['level']}: {p['entry'].get('text')} ({p['entry'].get('url', '')})"
            )
        elif m == "Network.requestWillBeSent":
            req_url = p.get("request", {}).get("url", "")
            if not (req_url.startswith("data:") or req_url == url):
                problems.append(f"external request: {req_url[:120]}")
        elif m == "Network.loadingFailed":
            problems.append(f"loading failed: {p.get('errorText')}")
    return {
        "problems": problems,
        "images": images,
        "videos": videos,
        "title": title,
        "n_figures": n_figures,
        "n_scripts": n_scripts,
    }
