"""Regenerate docs/annotate-web.png: the annotation page on simulated sorting demonstrations.

    MUJOCO_GL=egl .venv/bin/python docs/make_annotate_screenshot.py [--out docs/annotate-web.png]

Records six demonstrations, keeps the concepts of two of them (one whole, one partial), serves the page
with the task-string template as suggestions (dashed) and photographs it in headless Chromium mid-playback.
"""

from __future__ import annotations

import argparse
import tempfile
import threading
import time
from pathlib import Path

from playwright.sync_api import sync_playwright

from conceptact.annotator.app import bind, make_server, url_of
from conceptact.annotator.store import AnnotationStore
from conceptact.data.concepts_io import ConceptAnnotations
from conceptact.sim.collect import collect_demonstrations

TEMPLATE = "Pick up the {color} {shape} at location {location} and place it in area {target}"
CONFIGS = ["cube-green-1", "cylinder-blue-2", "rectangle-red-3", "cube-yellow-4", "cylinder-red-5", "rectangle-blue-2"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).with_name("annotate-web.png"))
    parser.add_argument("--chromium", default="/usr/bin/chromium")
    args = parser.parse_args()
    root = Path(tempfile.mkdtemp(prefix="annotate-shot-")) / "sorting"
    collect_demonstrations("sorting", root, configs=CONFIGS, image_size=(192, 256), progress=False)
    recorded = ConceptAnnotations.load(root, num_episodes=len(CONFIGS))
    kept = ConceptAnnotations(recorded.schema, num_episodes=len(CONFIGS))
    kept.set(0, recorded.get(0))
    kept.set(1, {"shape": recorded.get(1)["shape"]})
    kept.save(root)
    store = AnnotationStore.open(root, None, template=TEMPLATE)
    sock = bind("127.0.0.1", 0)
    server = make_server(store)
    threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True).start()
    while not server.started:
        time.sleep(0.05)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=args.chromium, headless=True)
        page = browser.new_page(viewport={"width": 1280, "height": 760})
        page.goto(url_of(sock))
        page.wait_for_selector("#episode-index:has-text('1')")  # the first episode left to do
        start = store.episode(1)["videos"][0]["start"]
        page.wait_for_function(f"document.querySelector('#videos video').currentTime > {start} + 2", timeout=20_000)
        page.keyboard.press(" ")  # pause mid-episode
        page.screenshot(path=str(args.out))
        browser.close()
    server.should_exit = True
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
