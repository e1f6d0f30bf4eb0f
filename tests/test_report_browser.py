"""The HTML report opened in a real headless Chromium, driven over the DevTools protocol.

The test starts Debian's ``chromium`` itself (``--remote-debugging-port=0``; the port is read from the
"DevTools listening on ws://..." line on stderr), opens the report from a ``file://`` URL and checks:
no console errors, no uncaught exceptions, no request for anything that is not inside the file (no
network, no side files), every ``<img>`` decoded (``naturalWidth > 0``), and the embedded video's
metadata loads. Chromium missing is a failure, not a skip: the project's bootstrap installs it.
The checker is itself tested on pages that must fail it (a console error, a broken image, an
external request).
"""

from __future__ import annotations

import base64
import json
import os
import queue
import re
import shutil
import subprocess
import tempfile
import threading
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import websocket  # dev dependency: websocket-client

from skysentry.report import (
    EncounterRecord,
    FrameSnapshot,
    OverlayVideoWriter,
    Report,
    plot_detection_statistics,
    write_encounter_report,
)

_BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def _find_chromium() -> str:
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


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    exe = _find_chromium()
    with tempfile.TemporaryDirectory(prefix="skysentry-chromium-") as profile:
        b = Browser(exe, profile)
        try:
            b.send("Page.enable")
            b.send("Runtime.enable")
            b.send("Log.enable")
            b.send("Network.enable")
            yield b
        finally:
            b.close()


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


def _demo_like_report(out: Path) -> tuple[Path, int]:
    """The closed-loop encounter report with every kind of content the demo puts in it."""
    rng = np.random.default_rng(0)
    n = 120
    t = np.arange(n) * 0.07
    own0 = np.c_[20.0 * t, np.zeros(n), np.full(n, -100.0)]
    intruder = np.c_[400.0 - 40.0 * t, np.full(n, 2.0), np.full(n, -100.0)]
    own = own0.copy()
    own[60:, 1] = 6.0 * (t[60:] - t[60]) ** 2
    frame = rng.normal(160.0, 2.0, (120, 160)).astype(np.float32)
    frame[60:63, 80:84] -= 35.0
    stats = {
        "greedy1": np.linspace(0, 1, n),
        "greedy2": np.linspace(0, 0.4, n),
        "isd_log10": np.linspace(0, 30, n),
    }
    size = 2.0 / (10.0 - t)
    video = out / "camera.webm"
    with OverlayVideoWriter(video, fps=14.3, scale=2) as vw:
        for k in range(20):
            vw.write(
                frame, box=(81.5, 61.0, 4.0, 3.0), crosshair=(81.0, 61.0), text=[f"t = {k * 0.07:.2f} s"]
            )
    record = EncounterRecord(
        t=t,
        own=own,
        intruder=intruder,
        own_no_avoid=own0,
        intruder_no_avoid=intruder,
        detection_t=t,
        statistics=stats,
        thresholds={"greedy1": 0.6},
        declarations={"greedy1": 2.0},
        params_t=t,
        params={"x": 0.1 * t, "y": 0 * t, "sx": 10 * size, "sy": 5 * size},
        rates_t=t,
        rates={"x": np.full(n, 0.1), "sx": 20.0 / (10.0 - t) ** 2},
        limits={"x": 0.5, "sx": np.linspace(0.2, 0.5, n)},
        decision="C",
        decision_time=4.2,
        first_detection_time=2.0,
        first_detection_rule="greedy1",
        snapshots=[
            FrameSnapshot("first declaration", 2.0, frame, 61, 81, (81.5, 61.0, 4.0, 3.0)),
            FrameSnapshot("decision", 4.2, frame, 61, 81, (81.5, 61.0, 4.0, 3.0)),
        ],
        video=video,
        config={"perception": "vision", "fps": 14.3},
        notes="Synthetic record for the browser test.",
    )
    path = write_encounter_report(record, out / "report.html", title="skysentry closed-loop demo (test)")
    # a plain Report with a linked (not embedded) lossless video and a table, too
    lossless = out / "camera.mkv"
    with OverlayVideoWriter(lossless, fps=14.3) as vw:
        vw.write(frame, box=(81.5, 61.0, 4.0, 3.0))
    extra = Report("extra").table({"rule": ["greedy1", "isd"], "h": [0.6, 12.0]}).video(lossless, "linked")
    extra.text("**bold** `code`").write(out / "extra.html")
    return path, 5


def test_report_loads_in_chromium_with_figures(browser: Browser, tmp_path: Path) -> None:
    path, n_fig = _demo_like_report(tmp_path)
    os.remove(tmp_path / "camera.webm")  # embedded: the report must not need the side file
    info = inspect_page(browser, path)
    assert info["problems"] == []
    assert info["title"] == "skysentry closed-loop demo (test)"
    assert info["n_scripts"] == 0
    assert info["n_figures"] == n_fig
    assert len(info["images"]) == n_fig
    for img in info["images"]:
        assert img["complete"] and img["w"] > 100 and img["h"] > 100, img
    assert len(info["videos"]) == 1
    v = info["videos"][0]
    assert v["error"] is None and v["ready"] >= 1 and (v["w"], v["h"]) == (320, 240), v
    extra = inspect_page(browser, tmp_path / "extra.html")
    assert extra["problems"] == [] and extra["images"] == [] and extra["videos"] == []


def test_checker_catches_console_error_broken_image_and_external_request(
    browser: Browser, tmp_path: Path
) -> None:
    """The browser checks above must be able to fail."""
    bad = tmp_path / "bad.html"
    good_png = Report("x").figure(plot_detection_statistics([0.0, 1.0], {"s": [0.0, 1.0]})).html()
    uri = re.search(r'src="(data:image/png;base64,[^"]+)"', good_png)
    assert uri is not None
    # (a truncated PNG still shows its decoded part in Chromium, so corrupt it instead)
    truncated = "data:image/png;base64," + base64.b64encode(b"\x89PNG\r\n\x1a\n not an image").decode()
    bad.write_text(
        "<!DOCTYPE html><html><head><title>bad</title><link rel='icon' href='data:,'></head><body>"
        f"<img src='{uri.group(1)}'><img src='{truncated}'>"
        "<img src='missing-side-file.png'>"
        "<script>console.error('boom')</script></body></html>",
        encoding="utf-8",
    )
    info = inspect_page(browser, bad)
    widths = [img["w"] for img in info["images"]]
    assert widths[0] > 0 and widths[1] == 0 and widths[2] == 0
    text = "\n".join(info["problems"])
    assert "console error" in text and "boom" in text
    assert "missing-side-file.png" in text
