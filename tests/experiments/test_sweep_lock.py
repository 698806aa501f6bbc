"""One writer per sweep directory: a second driver, a restart or an export beside a running sweep is refused."""

import errno
import json
import os
import signal
import subprocess
import sys
import textwrap

import pytest

from conceptact import dirlock
from conceptact.cli.main import main
from conceptact.experiments.sweep import lock as sweep_lock
from conceptact.experiments.sweep.config import SweepConfig
from conceptact.experiments.sweep.export import export_sweep
from conceptact.experiments.sweep.lock import DRIVER_FILE, SweepBusyError, holder, holding
from conceptact.experiments.sweep.protocol import record_sweep
from conceptact.experiments.sweep.restart import restart_task
from conceptact.experiments.sweep.results_table import ResultsTable
from conceptact.experiments.sweep.run import run_sweep
from conceptact.experiments.sweep.status import render_status, sweep_status

SWEEP = dict(name="held", tasks=["sorting"], methods=["act"], fractions=[1.0], seeds=[0], steps=10)
TOML = 'name = "held"\ntasks = ["sorting"]\nmethods = ["act"]\nfractions = [1.0]\nseeds = [0]\nsteps = 10\n'


@pytest.fixture(autouse=True)
def impatient(monkeypatch):
    monkeypatch.setattr(sweep_lock, "PATIENCE_S", 0.1)


class Refuses:
    """No executor may be reached: the lock is refused before anything is written."""

    def describe(self):
        return "none"

    def run(self, jobs, on_done):
        raise AssertionError("a refused sweep ran cells")


def test_a_second_holder_is_refused_naming_the_first_and_the_note_goes_with_the_lock(tmp_path):
    out = tmp_path / "study"
    assert holder(out) is None  # no directory: nobody
    with holding(out, "sweep 'held'"):
        note = holder(out)
        assert note["pid"] == os.getpid() and note["doing"] == "sweep 'held'"
        with pytest.raises(SweepBusyError, match=rf"process {os.getpid()} on .*sweep 'held'.*a restart of sorting"):
            with holding(out, "a restart of sorting"):
                pass
        assert holder(out)["doing"] == "sweep 'held'"  # the refused one changed nothing
    assert holder(out) is None and not (out / DRIVER_FILE).exists()
    with holding(out, "again"):  # free again
        assert holder(out)["doing"] == "again"


def test_a_running_driver_refuses_a_second_sweep_a_restart_and_an_export_into_it(tmp_path):
    out = tmp_path / "study"
    sweep = SweepConfig.from_dict(SWEEP)
    record_sweep(sweep, out)
    before = (out / "sweep.json").read_bytes()
    with holding(out, "sweep 'held'"):
        with pytest.raises(SweepBusyError, match=r"sweep 'held' would write beside it"):
            run_sweep(sweep, out, Refuses(), progress=False)
        with pytest.raises(SweepBusyError, match=r"a restart of sorting would write beside it"):
            restart_task(sweep, out, "sorting")
        elsewhere = tmp_path / "elsewhere"
        record_sweep(sweep, elsewhere)
        with pytest.raises(SweepBusyError, match=rf"an export from {elsewhere} would write beside it"):
            export_sweep(elsewhere, out)
        assert (out / "sweep.json").read_bytes() == before
        assert not ResultsTable(out).exists() and not (out / "superseded").exists()
    assert restart_task(sweep, out, "sorting").finished == 0  # once the holder has gone


def test_a_killed_driver_leaves_no_lock_behind(tmp_path):
    out = tmp_path / "study"
    script = textwrap.dedent(
        f"""
        import sys, time
        from conceptact.experiments.sweep.lock import holding
        with holding({str(out)!r}, "sweep 'held'"):
            print("held", flush=True)
            time.sleep(60)
        """
    )
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "held"
        assert holder(out)["pid"] == child.pid
        with pytest.raises(SweepBusyError, match=f"process {child.pid}"):
            with holding(out, "a second driver"):
                pass
    finally:
        child.send_signal(signal.SIGKILL)  # no finally of its own runs: the note stays, the lock does not
        child.wait()
    assert (out / DRIVER_FILE).exists() and holder(out) is None
    with holding(out, "a second driver"):
        assert json.loads((out / DRIVER_FILE).read_text())["pid"] == os.getpid()


def test_status_says_who_is_running_and_the_cli_refuses_a_second_driver(tmp_path, capsys):
    out = tmp_path / "study"
    sweep = SweepConfig.from_dict(SWEEP)
    record_sweep(sweep, out)
    assert "nothing is running in it now" in render_status(sweep_status(sweep, out, workers=1))
    sweep_file = tmp_path / "held.toml"
    sweep_file.write_text(TOML)
    with holding(out, "sweep 'held'"):
        status = sweep_status(sweep, out, workers=1)
        assert status["running"]["pid"] == os.getpid()
        assert f"running now: sweep 'held', process {os.getpid()}" in render_status(status)
        assert main(["sweep", str(sweep_file), "--out", str(out), "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert f"conceptact sweep: error: {out}: process {os.getpid()}" in err and "then run this again" in err
    assert sweep_status(sweep, out, workers=1)["running"] is None


def test_a_filesystem_without_directory_locks_is_said_and_not_fatal(tmp_path, monkeypatch, capsys):
    def no_lock(fd, operation):  # NFS: flock is a write lock there, which a directory opened to read cannot take
        raise OSError(errno.EBADF, "Bad file descriptor")

    monkeypatch.setattr(dirlock.fcntl, "flock", no_lock)
    out = tmp_path / "study"
    with holding(out, "sweep 'held'"):
        assert json.loads((out / DRIVER_FILE).read_text())["doing"] == "sweep 'held'"
        assert holder(out) is None
    assert "does not lock directories, so nothing stops a second sweep" in capsys.readouterr().err

    def broken(fd, operation):
        raise OSError(errno.EIO, "Input/output error")

    monkeypatch.setattr(dirlock.fcntl, "flock", broken)
    with pytest.raises(OSError, match="Input/output error"):
        with holding(out, "sweep 'held'"):
            pass
