"""Shared pytest fixtures."""

from __future__ import annotations

import tempfile
from collections.abc import Iterator

import pytest

from _browser import Browser, find_chromium


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    exe = find_chromium()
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
