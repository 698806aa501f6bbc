"""The command line as a newcomer meets it: what the tool is for, its verbs in workflow order, its version."""

import re
from importlib.metadata import version

import pytest

from conceptact.cli.main import main


def test_help_says_what_the_tool_is_for_and_lists_the_workflow_first(capsys):
    with pytest.raises(SystemExit) as done:
        main(["--help"])
    assert done.value.code == 0
    text = capsys.readouterr().out
    assert "episode-level concepts" in text and "register(subparsers)" not in text
    listed = re.findall(r"^    (\w+)\s", text, flags=re.M)
    assert listed == [
        "collect", "annotate", "train", "eval", "sweep", "report", "demo", "tasks", "render", "params", "concepts"
    ]  # fmt: skip


def test_version_is_the_installed_distributions(capsys):
    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    assert capsys.readouterr().out.strip() == f"conceptact {version('conceptact')}"


def test_output_into_a_reader_that_has_gone_ends_quietly():
    """`conceptact tasks show sorting | head -0`: the reader closes its end; the verb exits 141 (128 + SIGPIPE) with no
    BrokenPipeError traceback, neither from the verb's writes nor from the interpreter's flush at exit.
    """
    import os
    import signal
    import subprocess
    import sys

    read, write = os.pipe()
    os.close(read)  # the reader is gone before the first write: every write fails
    try:
        done = subprocess.run(
            [sys.executable, "-m", "conceptact.cli.main", "tasks", "show", "sorting"],
            stdout=write,
            stderr=subprocess.PIPE,
            timeout=120,
        )
    finally:
        os.close(write)
    assert done.returncode == 128 + signal.SIGPIPE, done.stderr.decode()
    assert done.stderr.decode() == ""
