"""Driving the annotation page in Debian's Chromium (headless, through Playwright), for any test venv.

The tests start Chromium themselves and attach Playwright over the DevTools protocol, so that whatever happens
inside the browser (a renderer or GPU process that stops answering: CI once sat 85 minutes in this module),
the process is killed at the end of each test and a hang costs that test its timeout, not the whole run.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import subprocess
import tempfile
import threading
from collections.abc import Iterator

import pytest

CHROMIUM = os.environ.get("CONCEPTACT_CHROMIUM") or next(
    (p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None
)
NO_CHROMIUM = (
    "no Chromium on this machine: `make browser` installs Debian's chromium (needs apt-get as root or "
    "passwordless sudo); or set CONCEPTACT_CHROMIUM to a Chromium binary"
)
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason=NO_CHROMIUM)
# A browser that stops answering is killed after this long (a watchdog of our own, per browser): the
# Playwright call waiting on it then fails at once (TargetClosedError in a test, BrowserHung around a `with
# chromium()` block), and only a browser gone from under the test is retried, once, in a fresh one.
# Playwright's own timeouts (a page that never saves, a video that never plays) are failures, not retried.
BROWSER_TIMEOUT_S = 120
browser_test = [needs_chromium, pytest.mark.flaky(reruns=1, only_rerun=["BrowserHung", "TargetClosedError"])]


class BrowserHung(RuntimeError):
    pass


# No outside connections (this machine's network is closed: background fetches are refused many at a time,
# and at start Chromium looks up Google's hosts), no GPU, /tmp instead of a possibly small /dev/shm.
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-dev-shm-usage",
    "--disable-quic",
    "--no-first-run",
    "--no-default-browser-check",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-extensions",
    "--disable-breakpad",
    "--disable-hang-monitor",
    "--disable-background-timer-throttling",
    "--disable-backgrounding-occluded-windows",
    "--disable-renderer-backgrounding",
    "--mute-audio",
    "--autoplay-policy=no-user-gesture-required",
    "--remote-debugging-port=0",
)
LISTENING = re.compile(r"DevTools listening on (ws://\S+)")
START_TIMEOUT_S = 30

ALL_PLAYING = (
    "[...document.querySelectorAll('#videos video')]"
    ".every(v => v.readyState >= 2 && v.currentTime > {start} + 0.3 && v.currentTime <= {end} + 0.05)"
)


@contextlib.contextmanager
def chromium(timeout_s: float = BROWSER_TIMEOUT_S) -> Iterator:
    """A Playwright Browser on a Chromium of our own, killed (its whole process group) on exit or at timeout_s."""
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory(prefix="conceptact-chromium-") as profile:
        proc = subprocess.Popen(
            [CHROMIUM, *FLAGS, f"--user-data-dir={profile}", "about:blank"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,  # its renderers and GPU process die with it
        )
        hung = threading.Event()
        watchdog = threading.Timer(timeout_s, lambda: (hung.set(), _kill(proc)))
        watchdog.start()
        try:
            with sync_playwright() as p:
                try:
                    browser = p.chromium.connect_over_cdp(_devtools_url(proc), timeout=START_TIMEOUT_S * 1000)
                    browser.process_group = proc.pid
                    yield browser
                except Exception as err:
                    if hung.is_set():
                        raise BrowserHung(f"Chromium still busy after {timeout_s:.0f} s: killed ({err})") from err
                    raise
                finally:
                    _kill(proc)  # before Playwright stops: a dead browser cannot keep it waiting
        finally:
            watchdog.cancel()
            _kill(proc)


def _devtools_url(proc: subprocess.Popen) -> str:
    """Read Chromium's stderr until it says where DevTools listens; keep draining it after (a full pipe blocks)."""
    found: list[str] = []
    seen: list[str] = []
    ready = threading.Event()

    def read() -> None:
        for line in proc.stderr:
            if not found:
                seen.append(line)
                if m := LISTENING.search(line):
                    found.append(m.group(1))
                    ready.set()
        ready.set()

    threading.Thread(target=read, daemon=True).start()
    if not ready.wait(START_TIMEOUT_S) or not found:
        _kill(proc)
        raise RuntimeError(f"{CHROMIUM} did not open its DevTools port in {START_TIMEOUT_S} s: {''.join(seen)[-2000:]}")
    return found[0]


def _kill(proc: subprocess.Popen) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)


def open_page(browser, errors: list[str]):
    page = browser.new_page(viewport={"width": 1280, "height": 720})
    page.set_default_timeout(30_000)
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
