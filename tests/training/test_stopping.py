"""A run asked to stop (SIGTERM, Ctrl-C) mid-step keeps that step in a checkpoint and stops as it would have;
resumed, it is the uninterrupted run, weight for weight.
"""

import signal
import subprocess
import sys
import threading

import pytest
import torch

from conceptact.policies import load_policy
from conceptact.training import load_run_config, train
from conceptact.training import trainer as trainer_module
from conceptact.training.logger import read_metrics
from conceptact.training.stopping import StopRequest

from .conftest import tiny_config


class Stopped(Exception):
    """What the test's own SIGTERM handler raises (the CLI's raises Terminated)."""


@pytest.fixture
def raising_sigterm():
    def handler(signum, frame):
        raise Stopped(signum)

    before = signal.signal(signal.SIGTERM, handler)
    yield
    signal.signal(signal.SIGTERM, before)


def signal_during_step(monkeypatch, at_call: int, times: int = 1):
    """Make the ``at_call``-th optimiser step of the next run receive SIGTERM ``times`` times while it runs."""
    real, calls = trainer_module.train_step, []

    def step(*args, **kwargs):
        calls.append(1)
        if len(calls) == at_call:
            for _ in range(times):
                signal.raise_signal(signal.SIGTERM)
        return real(*args, **kwargs)

    monkeypatch.setattr(trainer_module, "train_step", step)


def weights(run_dir, step):
    return load_policy(run_dir / "checkpoints" / f"{step:07d}" / "pretrained_model").state_dict()


def last(run_dir):
    return (run_dir / "checkpoints" / "last").read_text()


def test_stopped_mid_step_keeps_the_step_and_resumes_exactly(dataset, tmp_path, monkeypatch, raising_sigterm):
    policy = {**tiny_config(dataset, "x").policy, "dropout": 0.1}  # every step depends on the RNG state
    straight = tmp_path / "straight"
    train(tiny_config(dataset, straight, policy=policy))
    run = tmp_path / "stopped"
    signal_during_step(monkeypatch, at_call=4)
    with pytest.raises(Stopped):  # the handler that was there before still gets the signal
        train(tiny_config(dataset, run, policy=policy))
    assert last(run) == "0000004"  # between the periodic checkpoints (every 3 steps): step 4 was kept
    assert max(r["step"] for r in read_metrics(run)) == 4
    monkeypatch.undo()

    saved, policy_dict = load_run_config(run)
    assert train(saved, resume=True, policy_config_dict=policy_dict).step == 6
    a, b = weights(straight, 6), weights(run, 6)
    assert all(torch.equal(a[k], b[k]) for k in a)
    losses = lambda r: [(m["step"], m["loss"]) for m in read_metrics(r) if m["split"] == "train"]  # noqa: E731
    assert losses(run) == losses(straight)
    times = [m["train_time_s"] for m in read_metrics(run) if m["split"] == "train"]
    assert all(b > a for a, b in zip(times, times[1:]))  # the time axis goes on from the stopped step


def test_a_second_signal_or_one_outside_a_step_stops_at_once(dataset, tmp_path, monkeypatch, raising_sigterm):
    run = tmp_path / "insisted"
    signal_during_step(monkeypatch, at_call=5, times=2)
    with pytest.raises(Stopped):
        train(tiny_config(dataset, run))
    assert last(run) == "0000003"  # the periodic checkpoint only: step 5 was not finished
    monkeypatch.undo()

    def signalling(real):
        def call(*args, **kwargs):
            signal.raise_signal(signal.SIGTERM)
            return real(*args, **kwargs)

        return call

    # during the validation at step 3 (deferred, as the step's training): that step's checkpoint, then the stop
    validating = tmp_path / "validating"
    monkeypatch.setattr(trainer_module, "validate", signalling(trainer_module.validate))
    with pytest.raises(Stopped):
        train(tiny_config(dataset, validating))
    assert last(validating) == "0000003" and [r["split"] for r in read_metrics(validating)][-1] == "val"
    monkeypatch.undo()

    # during the evaluation's rollouts at step 3 (minutes on a real run): at once, before that step's checkpoint
    evaluating = tmp_path / "evaluating"
    monkeypatch.setattr(trainer_module, "evaluate_in_sim", signalling(lambda *a, **k: pytest.fail("not stopped")))
    with pytest.raises(Stopped):
        train(tiny_config(dataset, evaluating, eval_every=3))
    assert not (evaluating / "checkpoints" / "last").exists()


def test_an_ignored_signal_stays_ignored(dataset, tmp_path, monkeypatch):
    before = signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        signal_during_step(monkeypatch, at_call=2)
        assert train(tiny_config(dataset, tmp_path / "run")).step == 6
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGTERM, before)


def test_the_cli_stops_with_its_exit_code_after_the_checkpoint(dataset, tmp_path, monkeypatch):
    from conceptact.cli.main import main

    run = tmp_path / "run"
    train(tiny_config(dataset, run, steps=3))
    signal_during_step(monkeypatch, at_call=2)  # the resumed run's second step: step 5
    with pytest.raises(SystemExit) as stopped:
        main(["train", "--resume", str(run), "--steps", "6"])
    assert stopped.value.code == 128 + signal.SIGTERM  # what `conceptact train` exits with on SIGTERM
    assert last(run) == "0000005"


SUBPROCESS = """
import signal, sys
from pathlib import Path
sys.path.insert(0, {root!r})
from conceptact.training import trainer
from tests.training.conftest import tiny_config
real = trainer.train_step
calls = []
def step(*args, **kwargs):
    calls.append(1)
    if len(calls) == 2:
        signal.raise_signal(signal.SIGTERM)
    return real(*args, **kwargs)
trainer.train_step = step
trainer.train(tiny_config(Path({dataset!r}), Path({out!r})))
print("not stopped")
"""


def test_a_worker_process_with_the_default_handler_saves_then_dies_of_the_signal(dataset, tmp_path):
    """A sweep's worker: no handler of its own, so the signal ends it, as before, once the step is kept."""
    from pathlib import Path

    root = str(Path(__file__).resolve().parents[2])
    script = SUBPROCESS.format(root=root, dataset=str(dataset), out=str(tmp_path / "run"))
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert done.returncode == -signal.SIGTERM, done.stderr[-2000:]
    assert "not stopped" not in done.stdout
    assert last(tmp_path / "run") == "0000002"


def test_nothing_is_installed_off_the_main_thread():
    seen = {}

    def probe():
        with StopRequest() as stop:
            seen["enabled"] = stop.enabled

    before = signal.getsignal(signal.SIGTERM)
    thread = threading.Thread(target=probe)
    thread.start()
    thread.join()
    assert seen == {"enabled": False} and signal.getsignal(signal.SIGTERM) is before
