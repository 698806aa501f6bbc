"""A run asked to stop (SIGTERM, Ctrl-C) mid-step, or in an evaluation's rollouts, keeps that step in a checkpoint
and stops as it would have; resumed (the cut evaluation first), it is the uninterrupted run, weight for weight.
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


def signal_during_step(monkeypatch, at_call: int, times: int = 1, signum: int = signal.SIGTERM):
    """Make the ``at_call``-th optimiser step of the next run receive ``signum`` ``times`` times while it runs."""
    real, calls = trainer_module.train_step, []

    def step(*args, **kwargs):
        calls.append(1)
        if len(calls) == at_call:
            for _ in range(times):
                signal.raise_signal(signum)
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

    # a second one while the first waits: at once, without the checkpoint at step 5
    monkeypatch.setattr(trainer_module, "validate", signalling(signalling(trainer_module.validate)))
    twice = tmp_path / "twice"
    with pytest.raises(Stopped):
        train(tiny_config(dataset, twice, val_every=5))
    assert last(twice) == "0000003"


class FakeEval:
    """What ``evaluate_in_sim`` returns, from the policy's weights and a draw of torch's RNG (as rollouts may)."""

    def __init__(self, policy):
        self.value = float(sum(p.detach().sum() for p in policy.parameters())) + float(torch.rand(()))
        self.wall_time_s = 0.0

    def to_dict(self):
        return {"value": self.value}

    def summary(self):
        return {"value": self.value}


def fake_evals(monkeypatch, stop_at_call: int | None = None):
    """Evaluations that are a FakeEval; the ``stop_at_call``-th draws from the RNG, then receives SIGTERM."""
    calls = []

    def evaluate(policy, cfg, data):
        calls.append(1)
        if len(calls) == stop_at_call:
            torch.rand(5)  # part of an evaluation's draws before the stop
            signal.raise_signal(signal.SIGTERM)
            pytest.fail("the rollouts went on after the stop")
        return FakeEval(policy)

    monkeypatch.setattr(trainer_module, "evaluate_in_sim", evaluate)
    return calls


def evals(run_dir):
    return {p.name: p.read_text() for p in sorted((run_dir / "evals").glob("*.json"))}


@pytest.mark.parametrize(
    ("where", "stopped_at"),
    [("rollouts", 3), ("rollouts", 6), ("step", 3)],  # in the rollouts at 3 or the last ones; in the step before 3's
)
def test_a_stop_in_the_rollouts_keeps_the_step_and_the_resume_runs_them_first(
    dataset, tmp_path, monkeypatch, raising_sigterm, where, stopped_at
):
    policy = {**tiny_config(dataset, "x").policy, "dropout": 0.1}  # the steps after depend on the RNG state
    configured = lambda out: tiny_config(dataset, out, policy=policy, eval_every=3, save_every=6)  # noqa: E731
    fake_evals(monkeypatch)
    straight = tmp_path / "straight"
    train(configured(straight))
    run = tmp_path / "stopped"
    if where == "step":  # the rollouts due at the step are left for the resume, not waited for
        calls = fake_evals(monkeypatch)
        signal_during_step(monkeypatch, at_call=stopped_at)
    else:
        calls = fake_evals(monkeypatch, stop_at_call=stopped_at // 3)
    with pytest.raises(Stopped):
        train(configured(run))
    assert last(run) == f"{stopped_at:07d}"  # kept, though no periodic checkpoint falls there
    assert f"step_{stopped_at:07d}.json" not in evals(run)
    assert [r["step"] for r in read_metrics(run) if r["split"] == "eval"] == [3] * (stopped_at // 3 - 1)
    assert len(calls) == stopped_at // 3 - (where == "step")
    monkeypatch.undo()

    fake_evals(monkeypatch)
    saved, policy_dict = load_run_config(run)
    resumed = train(saved, resume=True, policy_config_dict=policy_dict)
    assert resumed.step == 6 and not resumed.already_complete
    assert evals(run) == evals(straight)  # the cut evaluation ran at its step, on the same RNG state
    a, b = weights(straight, 6), weights(run, 6)
    assert all(torch.equal(a[k], b[k]) for k in a)
    logged = lambda r: [(m["step"], m["split"], m.get("loss"), m.get("value")) for m in read_metrics(r)]  # noqa: E731
    assert logged(run) == logged(straight)
    assert train(saved, resume=True, policy_config_dict=policy_dict).already_complete


def test_a_handler_that_lets_the_run_go_on_gets_the_cut_evaluation_run_again(dataset, tmp_path, monkeypatch):
    seen = []
    before = signal.signal(signal.SIGTERM, lambda signum, frame: seen.append(signum))
    try:
        calls = fake_evals(monkeypatch, stop_at_call=1)
        run = tmp_path / "run"
        assert train(tiny_config(dataset, run, eval_every=3)).step == 6
    finally:
        signal.signal(signal.SIGTERM, before)
    assert seen == [signal.SIGTERM] and len(calls) == 3  # step 3 cut, step 3 again, step 6
    assert list(evals(run)) == ["step_0000003.json", "step_0000006.json"]


def test_an_ignored_signal_stays_ignored(dataset, tmp_path, monkeypatch):
    before = signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        signal_during_step(monkeypatch, at_call=2)
        assert train(tiny_config(dataset, tmp_path / "run")).step == 6
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGTERM, before)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])  # a scheduler's stop; Ctrl-C
def test_the_cli_stops_with_its_exit_code_after_the_checkpoint_and_says_how_to_go_on(
    dataset, tmp_path, monkeypatch, capsys, signum
):
    from conceptact.cli.main import main
    from conceptact.cli.train import stopped_at
    from conceptact.evaluation import EvalConfig

    run = tmp_path / "run"
    train(tiny_config(dataset, run, steps=3, eval_every=5, eval=EvalConfig(task="sorting")))  # evaluated after 5
    signal_during_step(monkeypatch, at_call=2, signum=signum)  # the resumed run's second step: step 5
    fake_evals(monkeypatch)
    # Python's own Ctrl-C handler, whatever this process inherited (a shell's background job ignores SIGINT)
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(SystemExit) as stopped:
            main(["train", "--resume", str(run), "--steps", "6"])
    finally:
        signal.signal(signal.SIGINT, before)
    assert stopped.value.code == 128 + signum  # 143 on SIGTERM, 130 on Ctrl-C (no traceback)
    assert last(run) == "0000005"
    said = capsys.readouterr().err
    assert f"stopped at step 5, kept in {run / 'checkpoints' / '0000005'}" in said
    assert f"continue with: conceptact train --resume {run}" in said
    assert "the evaluation at step 5 that the stop cut short runs first" in said  # left for the resume
    never_saved = tiny_config(dataset, tmp_path / "new")  # a second signal during the first step
    assert stopped_at(never_saved).startswith(f"stopped before the first checkpoint of {tmp_path / 'new'}")


SUBPROCESS = """
import signal, sys
from pathlib import Path
sys.path.insert(0, {root!r})
from conceptact.training import trainer
from tests.training.conftest import tiny_config
{patch}
trainer.train(tiny_config(Path({dataset!r}), Path({out!r}), eval_every={eval_every}))
print("not stopped")
"""
IN_STEP_2 = """
real, calls = trainer.train_step, []
def step(*args, **kwargs):
    calls.append(1)
    if len(calls) == 2:
        signal.raise_signal(signal.SIGTERM)
    return real(*args, **kwargs)
trainer.train_step = step
"""
IN_ROLLOUTS = """
def evaluate(*args, **kwargs):
    signal.raise_signal(signal.SIGTERM)
trainer.evaluate_in_sim = evaluate
"""


@pytest.mark.parametrize(("patch", "eval_every"), [(IN_STEP_2, 0), (IN_ROLLOUTS, 2)])
def test_a_worker_process_with_the_default_handler_saves_then_dies_of_the_signal(dataset, tmp_path, patch, eval_every):
    """A sweep's worker: no handler of its own, so the signal ends it, as before, once the step is kept (stopped
    in step 2, or in the rollouts of the evaluation after it).
    """
    from pathlib import Path

    root = str(Path(__file__).resolve().parents[2])
    out = tmp_path / "run"
    script = SUBPROCESS.format(root=root, dataset=str(dataset), out=str(out), patch=patch, eval_every=eval_every)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert done.returncode == -signal.SIGTERM, done.stderr[-2000:]
    assert "not stopped" not in done.stdout
    assert last(out) == "0000002" and not (out / "evals").exists()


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


def test_real_rollouts_cut_short_leave_the_policy_as_it_was_and_rerun_to_the_same_result(
    tmp_path, monkeypatch, raising_sigterm
):
    """In the simulator: the stop unwinds the rollouts (environments closed, the policy's execution settings
    restored) before the checkpoint is saved, and the resume's evaluation is the uninterrupted run's, episode
    for episode.
    """
    import json

    from conceptact.evaluation import EvalConfig
    from conceptact.evaluation.episode import EpisodeRun
    from conceptact.sim.collect import collect_demonstrations

    ds = tmp_path / "ds"
    collect_demonstrations("sorting", ds, configs=["cube-green-1"], video_codec="h264", progress=False)
    configured = lambda out: tiny_config(  # noqa: E731
        ds, out, steps=2, holdout=0.0, eval_every=2, eval=EvalConfig(episodes=2, max_steps=6), save_every=5
    )
    straight, run = tmp_path / "straight", tmp_path / "stopped"
    train(configured(straight))
    real, calls = EpisodeRun.step, []

    def step(self, *args):
        calls.append(1)
        if len(calls) == 3:
            signal.raise_signal(signal.SIGTERM)
        return real(self, *args)

    monkeypatch.setattr(EpisodeRun, "step", step)
    with pytest.raises(Stopped):
        train(configured(run))
    monkeypatch.undo()
    assert len(calls) == 3 and last(run) == "0000002" and not (run / "evals").exists()
    policy_config = lambda r: json.loads((r / "checkpoints/0000002/pretrained_model/config.json").read_text())  # noqa: E731
    assert policy_config(run) == policy_config(straight)  # n_action_steps etc. as trained, not as evaluated

    saved, policy_dict = load_run_config(run)
    assert not train(saved, resume=True, policy_config_dict=policy_dict).already_complete
    episodes = lambda r: json.loads((r / "evals/step_0000002.json").read_text())["episodes"]  # noqa: E731
    assert episodes(run) == episodes(straight) and len(episodes(run)) == 2  # scores, concepts, closing errors
