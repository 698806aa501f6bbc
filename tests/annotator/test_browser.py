"""The annotation page in a real browser: Debian's Chromium, headless, driven by Playwright.

`make browser` (run by `make test`) installs Chromium where it can; without one this module skips and
says so.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from conceptact.annotator.store import AnnotationStore
from conceptact.data.annotate import parse_schema
from conceptact.data.concepts_io import ConceptAnnotations
from conceptact.data.format import CONCEPTS_PATH
from tests.annotator.browser import BrowserHung, browser_test, chromium, open_page, saved, wait_playing
from tests.annotator.conftest import running_server
from tests.data.conftest import make_dataset

playwright = pytest.importorskip(
    "playwright.sync_api", reason="playwright is a dev dependency: pip install -e '.[dev]'"
)
pytestmark = browser_test


@pytest.fixture
def page():
    """A page in a browser of its own (started per test, ≈ 1 s), which dies with the test."""
    errors: list[str] = []
    with chromium() as browser:
        yield open_page(browser, errors)
    assert not errors, f"uncaught errors in the page: {errors}"


@pytest.mark.parametrize("codec", ["av1", "h264"])
def test_page_plays_videos_and_saves_keyboard_picks(tmp_path, page, codec):
    root = make_dataset(tmp_path / "sort", lengths=(30, 40, 25), concepts=False, codec=codec)
    schema_classes = ["color=red,green,blue", "shape=cube,cylinder,rectangle"]
    ann = ConceptAnnotations(parse_schema(class_specs=schema_classes), num_episodes=3)
    store = AnnotationStore.open(root, ann)
    with running_server(store) as url:
        page.goto(url)
        page.wait_for_selector("#episode-index:has-text('0')")
        # the first episode's videos play: a positive duration, and time moves inside episode 0's window
        videos = wait_playing(page, 0.0, 3.0)  # episode 0 is [0, 3) s of the shared file
        assert [v["camera"] for v in videos] == store.cameras
        assert all(v["error"] is None and v["duration"] > 0 for v in videos)

        # episode 0: 2 → color green, 3 → shape rectangle
        page.keyboard.press("2")
        page.keyboard.press("3")
        saved(page)
        assert page.inner_text("#episode-state") == "complete"
        # → episode 1, whose videos seek into the same files at 3 s
        page.keyboard.press("ArrowRight")
        page.wait_for_selector("#episode-index:has-text('1')")
        wait_playing(page, 3.0, 7.0)
        # 1 → color red, 2 → shape cylinder, ↑ back to color, u → color unknown
        page.keyboard.press("1")
        page.keyboard.press("2")
        page.keyboard.press("ArrowUp")
        page.keyboard.press("u")
        saved(page)
        assert page.inner_text("#episode-state") == "partial"
        assert page.inner_text("#coverage").startswith("1/3 complete · 1 partial · 1 none")

        on_disk = ConceptAnnotations.load(root)
        assert on_disk.get(0) == {"color": "green", "shape": "rectangle"}
        assert on_disk.get(1) == {"shape": "cylinder"}
        assert on_disk.get(2) == {}
        assert page.get_attribute("#episode-list li[data-episode='0']", "data-state") == "complete"

        # ← back to episode 0: the page shows what was saved
        page.keyboard.press("ArrowLeft")
        page.wait_for_selector("#episode-index:has-text('0')")
        assert page.inner_text(".concept[data-class='color'] button.chosen") == "2green"
        page.screenshot(path=str(tmp_path / "page.png"))
        assert (tmp_path / "page.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert not page.is_visible("#error"), page.inner_text("#error-text")


def test_page_shows_a_conflict_and_saves_nothing_over_it(tmp_path, page):
    root = make_dataset(tmp_path / "sort", lengths=(10, 10, 10))
    store = AnnotationStore.open(root, None)
    with running_server(store) as url:
        page.goto(url)
        page.wait_for_selector("#episode-index:has-text('2')")  # the first episode left to do
        # the page opens on an episode that starts 2 s into the shared files: every camera plays there
        wait_playing(page, 2.0, 3.0)
        other = ConceptAnnotations.load(root, num_episodes=3)  # another process writes meanwhile
        other.set(2, {"color": "red"})
        other.save(root)
        theirs = (root / CONCEPTS_PATH).read_bytes()
        page.keyboard.press("1")
        saved(page)
        assert page.is_visible("#error")
        assert "episode 2 was changed" in page.inner_text("#error-text")
        assert (root / CONCEPTS_PATH).read_bytes() == theirs
        assert page.inner_text("#save-status") == "not saved"
        # reloading shows their value; a pick then saves
        page.click("#reload")
        page.wait_for_selector(".concept[data-class='color'] button.chosen:has-text('red')")
        # this schema is (shape, color): the highlight starts on shape, the first class left to do
        page.keyboard.press("3")
        saved(page)
        assert ConceptAnnotations.load(root).get(2) == {"color": "red", "shape": "rectangle"}
        # another annotator finishes... un-finishes episode 1 meanwhile: no conflict, and the list shows it
        other = ConceptAnnotations.load(root, num_episodes=3)
        other.set(1, {"color": None})
        other.save(root)
        assert page.get_attribute("#episode-list li[data-episode='1']", "data-state") == "complete"
        page.keyboard.press("ArrowDown")  # past the last class: stays on color
        page.keyboard.press("2")
        saved(page)
        assert ConceptAnnotations.load(root).get(2) == {"color": "green", "shape": "rectangle"}
        assert ConceptAnnotations.load(root).get(1) == other.get(1)
        assert page.get_attribute("#episode-list li[data-episode='1']", "data-state") == "partial"
        assert not page.is_visible("#error")


def test_template_suggestions_are_accepted_with_enter(tmp_path, page):
    root = make_dataset(tmp_path / "sort", lengths=(10, 10, 10), concepts=False)
    schema = parse_schema(class_specs=["color=red,green,blue", "shape=cube,cylinder,rectangle"])
    store = AnnotationStore.open(
        root, ConceptAnnotations(schema, num_episodes=3), template="Pick up the {color} {shape}"
    )
    with running_server(store) as url:
        page.goto(url)
        page.wait_for_selector("#episode-index:has-text('0')")
        assert page.inner_text(".concept[data-class='shape'] button.suggested") == "1cube"
        assert page.is_visible("#suggestion-hint")
        assert ConceptAnnotations.load(root).get(0) == {}  # shown, not saved
        page.keyboard.press("Enter")
        saved(page)
        assert ConceptAnnotations.load(root).get(0) == {"color": "red", "shape": "cube"}
        assert not page.is_visible("#suggestion-hint")
        # the filter hides finished episodes (except the one on screen); n jumps to the next to do
        page.select_option("#state-filter", "todo")
        page.keyboard.press("n")
        page.wait_for_selector("#episode-index:has-text('1')")
        shown = page.eval_on_selector_all("#episode-list li", "els => els.map(e => e.dataset.episode)")
        assert shown == ["1", "2"]


def test_a_held_key_picks_once_and_modifiers_pick_nothing(tmp_path, page):
    root = make_dataset(tmp_path / "sort", lengths=(10, 10, 10), concepts=False)
    ann = ConceptAnnotations(parse_schema(class_specs=["color=red,green,blue", "shape=cube,cylinder"]), num_episodes=3)
    store = AnnotationStore.open(root, ann)
    with running_server(store) as url:
        page.goto(url)
        page.wait_for_selector("#episode-index:has-text('0')")
        page.keyboard.press("Control+2")  # a browser shortcut, not a pick
        page.keyboard.down("2")
        page.keyboard.down("2")  # auto-repeat: the same key again while held
        page.keyboard.down("2")
        page.keyboard.up("2")
        saved(page)
        assert ConceptAnnotations.load(root).get(0) == {"color": "green"}  # shape untouched
        page.focus("#text-filter")
        page.keyboard.type("1")  # typing in the filter is not a pick either
        page.keyboard.press("Escape")
        saved(page)
        assert ConceptAnnotations.load(root).get(0) == {"color": "green"}
        assert not page.is_visible("#error")


def test_a_v21_dataset_plays_one_file_per_episode(tmp_path, page):
    from tests.data.test_legacy import write_v21

    root = write_v21(tmp_path / "legacy")
    ann = ConceptAnnotations(parse_schema(class_specs=["color=red,green"]), num_episodes=2)
    store = AnnotationStore.open(root, ann)
    with running_server(store) as url:
        page.goto(url)
        page.wait_for_selector("#episode-index:has-text('0')")
        page.keyboard.press("2")
        saved(page)
        page.keyboard.press("ArrowRight")
        page.wait_for_selector("#episode-index:has-text('1')")
        end = store.episode(1)["videos"][0]["end"]
        videos = wait_playing(page, 0.0, end)  # its own file, from 0 s
        assert all(v["duration"] > 0 and v["error"] is None for v in videos)
        page.keyboard.press("1")
        saved(page)
        assert ConceptAnnotations.load(root).get(0) == {"color": "green"}
        assert ConceptAnnotations.load(root).get(1) == {"color": "red"}


def test_a_browser_that_stops_answering_is_killed_not_waited_for():
    """The watchdog: a page stuck in a loop costs its timeout and leaves no Chromium behind."""
    groups = []
    with pytest.raises(BrowserHung, match="still busy after 8 s"):
        with chromium(timeout_s=8) as browser:  # ample for Chromium to start on a slow machine
            groups.append(browser.process_group)
            page = open_page(browser, [])
            page.evaluate("() => { while (true) {} }")  # Playwright has no timeout for this
    assert len(groups) == 1 and _alive_in_group(groups[0]) == []


def _alive_in_group(group: int) -> list[int]:
    """Processes of a process group that still run (zombies wait for init to reap them: dead already)."""
    alive = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()  # after "pid (name)": state ppid pgrp ...
        except OSError:
            continue
        if int(fields[2]) == group and fields[0] != "Z":
            alive.append(int(stat.parent.name))
    return alive
