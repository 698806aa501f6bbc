"""Datasets and a live server for the annotation page's tests."""

from __future__ import annotations

import threading
import time
from contextlib import contextmanager
from pathlib import Path

import pytest

from conceptact.annotator.app import bind, make_server, url_of
from conceptact.annotator.store import AnnotationStore
from tests.data.conftest import make_dataset

TEMPLATE = "Pick up the {color} {shape}"


@pytest.fixture
def annotated(tmp_path) -> Path:
    """3 episodes (30, 40, 25 frames at 10 fps, two cameras); 0 and 1 annotated, 2 not."""
    return make_dataset(tmp_path / "sort", lengths=(30, 40, 25))


@pytest.fixture
def store(annotated) -> AnnotationStore:
    return AnnotationStore.open(annotated, None)


@contextmanager
def running_server(store: AnnotationStore):
    """The real uvicorn server on a free localhost port, in a thread; yields its URL."""
    sock = bind("127.0.0.1", 0)
    server = make_server(store)
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    deadline = time.monotonic() + 20
    while not server.started:
        if time.monotonic() > deadline or not thread.is_alive():
            raise RuntimeError("annotation server did not start")
        time.sleep(0.02)
    try:
        yield url_of(sock)
    finally:
        server.should_exit = True
        thread.join(timeout=10)
