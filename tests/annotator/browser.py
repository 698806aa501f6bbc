"""Driving the annotation page in Debian's Chromium (headless, through Playwright), for any test venv."""

from __future__ import annotations

import os
import shutil

import pytest

CHROMIUM = os.environ.get("CONCEPTACT_CHROMIUM") or next(
    (p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None
)
NO_CHROMIUM = (
    "no Chromium on this machine: `make browser` installs Debian's chromium (needs apt-get as root or "
    "passwordless sudo); or set CONCEPTACT_CHROMIUM to a Chromium binary"
)
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason=NO_CHROMIUM)

ALL_PLAYING = (
    "[...document.querySelectorAll('#videos video')]"
    ".every(v => v.readyState >= 2 && v.currentTime > {start} + 0.3 && v.currentTime <= {end} + 0.05)"
)


def launch(playwright):
    return playwright.chromium.launch(executable_path=CHROMIUM, headless=True)


def open_page(browser, errors: list[str]):
    page = browser.new_page(viewport={"width": 1280, "height": 720})
    page.on("pageerror", lambda err: errors.append(str(err)))
    return page


def saved(page) -> None:
    """Wait until every pick sent so far has been answered by the server."""
    page.wait_for_function("document.body.dataset.pending === '0'", timeout=10_000)


def wait_playing(page, start: float, end: float) -> list[dict]:
    """Wait until every camera plays inside ``[start, end]`` s of its file; the videos' states."""
    page.wait_for_function(ALL_PLAYING.format(start=start, end=end), timeout=15_000)
    states = page.evaluate(
        "[...document.querySelectorAll('#videos video')].map(v => ({camera: v.dataset.camera, "
        "duration: v.duration, time: v.currentTime, error: v.error && v.error.code}))"
    )
    first = states[0]["time"]
    page.wait_for_function(f"document.querySelector('#videos video').currentTime != {first}", timeout=5_000)
    return states
