"""Training runs end to end on a tiny synthetic dataset: resume, logs, errors, overrides."""

import dataclasses
import json

import pytest
import torch

from conceptact.data import LeRobotDataset
from conceptact.evaluation import EvalConfig
from conceptact.policies import load_policy
from conceptact.policies.common.pretrained import CheckpointError
from conceptact.training import TrainConfig, apply_overrides, load_run_config, train
from conceptact.training.logger import read_metrics
from conceptact.training.sampler import StepBatchSampler
from tests.data.conftest import make_dataset

from .conftest import tiny_config


def _weights(run_dir):
    return load_policy(run_dir / "checkpoints" / "0000006" / "pretrained_model").state_dict()


def test_resume_is_exact(dataset, tmp_path):
    # Dropout and the VAE's noise make every step depend on the restored RNG state.
    straight = train(tiny_config(dataset, tmp_path / "a", policy={**tiny_config(dataset, "x").policy, "dropout": 0.1}))
    first = tiny_config(dataset, tmp_path / "b", steps=3)
    first.policy["dropout"] = 0.1
    train(first)
    saved, policy_dict = load_run_config(tmp_path / "b")
    saved.steps = 6
    resumed = train(saved, resume=True, policy_config_dict=policy_dict)
    assert resumed.step == straight.step == 6
    a, b = _weights(tmp_path / "a"), _weights(tmp_path / "b")
    assert a.keys() == b.keys()
    for key in a:
        assert torch.equal(a[key], b[key]), key
    # The metrics of the resumed run are the uninterrupted run's, step for step.
    losses = lambda run: [(m["step"], m["loss"]) for m in read_metrics(run) if m["split"] == "train"]  # noqa: E731
    assert losses(tmp_path / "a") == losses(tmp_path / "b")


def test_resume_or_train_starts_a_new_run_and_goes_on_with_a_stopped_one(dataset, tmp_path):
    from conceptact.training import resume_or_train

    straight = train(tiny_config(dataset, tmp_path / "a"))
    assert resume_or_train(tiny_config(dataset, tmp_path / "b", steps=3)).step == 3  # nothing there: from the start
    resumed = resume_or_train(tiny_config(dataset, tmp_path / "b"))  # its checkpoint at 3: steps 4 to 6
    assert resumed.step == straight.step == 6
    steps = [m["step"] for m in read_metrics(tmp_path / "b") if m["split"] == "train"]
    assert steps == [1, 2, 3, 4, 5, 6]  # went on, never began again
    a, b = _weights(tmp_path / "a"), _weights(tmp_path / "b")
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_metrics_file_has_the_logged_keys(dataset, tmp_path):
    train(tiny_config(dataset, tmp_path / "run"))
    records = read_metrics(tmp_path / "run")
    train_rec = [r for r in records if r["split"] == "train"]
    val_rec = [r for r in records if r["split"] == "val"]
    assert [r["step"] for r in train_rec] == [1, 2, 3, 4, 5, 6]
    assert [r["step"] for r in val_rec] == [3, 6]
    expected = {
        "loss",
        "l1_loss",
        "kl_loss",
        "concept_loss",
        "concept_acc/shape",
        "concept_acc/color",
        "lr/main",
        "lr/backbone",
        "samples_per_s",
        "grad_norm",
    }
    assert expected <= set(train_rec[-1])
    assert {"loss", "l1_loss", "concept_loss"} <= set(val_rec[-1])
    assert "kl_loss" not in val_rec[-1]  # validation runs as deployed: z = 0, no posterior
    assert list((tmp_path / "run" / "tensorboard").glob("events.out.tfevents.*"))
    saved = json.loads((tmp_path / "run" / "config.json").read_text())
    assert saved["train"]["method"] == "conceptact" and saved["policy"]["type"] == "conceptact"
    assert saved["policy"]["cameras"] == ["scene", "wrist"] and saved["policy"]["dim_model"] == 32
    train_eps, val_eps = saved["episodes"]["train"][0], saved["episodes"]["val"][0]
    assert set(train_eps).isdisjoint(val_eps) and len(val_eps) == 1  # 20 % of 5 episodes


def test_concept_method_needs_annotations(tmp_path):
    bare = make_dataset(tmp_path / "bare", lengths=(6, 6), concepts=False)
    with pytest.raises(ValueError, match="meta/concepts.json"):
        train(tiny_config(bare, tmp_path / "run"))
    result = train(tiny_config(bare, tmp_path / "act", method="act", steps=2, holdout=0.0))  # ACT needs none
    assert result.step == 2


def test_resume_with_mismatched_dataset_fails(dataset, tmp_path):
    train(tiny_config(dataset, tmp_path / "run", steps=3))
    one_cam = make_dataset(tmp_path / "one_cam", lengths=(6, 6), cameras=("observation.images.scene",))
    saved, policy_dict = load_run_config(tmp_path / "run")
    saved.datasets = [str(one_cam)]
    with pytest.raises(ValueError, match=r"expects cameras \['scene', 'wrist'\].*missing \['wrist'\]"):
        train(saved, resume=True, policy_config_dict=policy_dict)


def test_corrupt_training_state_fails_clearly(dataset, tmp_path):
    train(tiny_config(dataset, tmp_path / "run", steps=3))
    state = tmp_path / "run" / "checkpoints" / "0000003" / "training_state.pt"
    state.write_bytes(state.read_bytes()[:200])
    saved, policy_dict = load_run_config(tmp_path / "run")
    saved.steps = 6
    with pytest.raises(CheckpointError, match="training_state.pt"):
        train(saved, resume=True, policy_config_dict=policy_dict)


def test_existing_run_is_not_overwritten(dataset, tmp_path):
    train(tiny_config(dataset, tmp_path / "run", steps=3))
    with pytest.raises(FileExistsError, match="--resume"):
        train(tiny_config(dataset, tmp_path / "run", steps=3))


def test_overrides():
    cfg = apply_overrides(
        TrainConfig(),
        [
            "--policy.chunk_size=5",
            "--batch_size=16",
            "--train.seed=4",
            "--policy.pretrained_backbone=false",
            '--policy.cameras=["scene"]',
        ],
    )
    assert cfg.policy == {"chunk_size": 5, "pretrained_backbone": False, "cameras": ["scene"]}
    assert cfg.batch_size == 16 and cfg.seed == 4
    with pytest.raises(
        ValueError, match="--train.bach_size: no such training field of TrainConfig; did you mean batch_size"
    ):
        apply_overrides(TrainConfig(), ["--bach_size=16"])
    with pytest.raises(ValueError, match="steps=0"):
        apply_overrides(TrainConfig(), ["--steps=0"])


def test_sampler_is_a_function_of_step():
    full = StepBatchSampler(10, 4, seed=1)
    stream = iter(full)
    batches = [next(stream) for _ in range(6)]
    assert batches == [full.batch(s) for s in range(6)]
    resumed = iter(StepBatchSampler(10, 4, seed=1, start_step=4))
    assert next(resumed) == batches[4]
    halves = [StepBatchSampler(10, 4, seed=1, rank=r, world_size=2).batch(3) for r in range(2)]
    assert sorted(halves[0] + halves[1]) == sorted(batches[3])
    assert len(set(batches[0] + batches[1])) == 8  # no repeats within an epoch


@pytest.mark.parametrize("method", ["conceptact", "act", "lav-act"])  # ACT: no schema; LAV-ACT: descriptions
def test_periodic_simulation_eval_is_logged(tmp_path, method):
    from conceptact.sim.collect import collect_demonstrations

    ds = tmp_path / "ds"
    collect_demonstrations("sorting", ds, configs=["cube-green-1"], video_codec="h264", progress=False)
    cfg = tiny_config(
        ds,
        tmp_path / "run",
        steps=3,
        holdout=0.0,
        eval_every=2,
        eval=EvalConfig(episodes=2, max_steps=5),
        log_every=2,
        save_every=2,
        method=method,
    )
    train(cfg)
    evals = [r for r in read_metrics(tmp_path / "run") if r["split"] == "eval"]
    assert [r["step"] for r in evals] == [2, 3]  # every eval_every steps, and at the last step
    full = json.loads((tmp_path / "run" / "evals" / "step_0000003.json").read_text())
    assert [e["seed"] for e in full["episodes"]] == [3, 4]  # eval seed None: the run's seed (3)
    assert full["settings"]["split"] == "eval" and full["settings"]["max_steps"] == 5
    assert evals[0]["episodes"] == 2 and 0.0 <= evals[0]["mean_score"] <= 3.0
    assert {"success_rate", "grasp_rate", "wall_time_s"} <= set(evals[0])
    assert evals[0]["train_time_s"] > 0.0  # learning curves plot score against training time
    if method == "lav-act":  # trained on the dataset's own descriptions, the task's generic one filled in
        policy = load_policy(tmp_path / "run" / "checkpoints" / "0000002" / "pretrained_model")
        known = set(policy.embeddings.known)  # the training episodes' description, then the evaluated ones'
        assert "Pick up the green cube at location 1 and place it in area B" in known
        assert policy.config.generic_description == "Pick up the object and place it in the correct area"


def test_learning_rate_schedules():
    from conceptact.training.trainer import lr_factor

    cosine = TrainConfig(steps=110, warmup_steps=10, lr_schedule="cosine")
    assert [lr_factor(s, cosine) for s in (0, 4, 9)] == [0.1, 0.5, 1.0]
    assert lr_factor(10, cosine) == 1.0
    assert lr_factor(60, cosine) == pytest.approx(0.5)
    assert lr_factor(110, cosine) == pytest.approx(0.0, abs=1e-12)
    assert lr_factor(500, cosine) == pytest.approx(0.0, abs=1e-12)  # past the end (longer resume): stays at 0
    constant = TrainConfig(steps=110, warmup_steps=0, lr_schedule="constant")
    assert {lr_factor(s, constant) for s in (0, 55, 109)} == {1.0}
    # Fields left at None take the preset's value, and the saved config records it.
    assert (TrainConfig(preset="cpu").lr_schedule, TrainConfig(preset="cpu").warmup_steps) == ("cosine", 100)
    assert (TrainConfig(preset="paper").lr_schedule, TrainConfig(preset="paper").warmup_steps) == ("constant", 0)
    assert TrainConfig.from_dict(TrainConfig(preset="cpu").to_dict()).lr_schedule == "cosine"
    with pytest.raises(ValueError, match="preset='gpu'"):
        TrainConfig(preset="gpu")
    with pytest.raises(ValueError, match="lr_schedule='linear'"):
        TrainConfig(lr_schedule="linear")
    with pytest.raises(ValueError, match="precision='fp16'"):
        TrainConfig(precision="fp16")


def test_cosine_schedule_reaches_the_logged_learning_rate(dataset, tmp_path):
    train(
        tiny_config(
            dataset,
            tmp_path / "run",
            steps=6,
            lr_schedule="cosine",
            warmup_steps=2,
            policy={**tiny_config(dataset, "x").policy, "lr": 1e-3},
        )
    )
    lrs = [r["lr/main"] for r in read_metrics(tmp_path / "run") if r["split"] == "train"]
    # Logged after each step's scheduler update: factors 1.0 (end of warm-up), then the cosine from step 2.
    assert lrs[1] == pytest.approx(1e-3 * 1.0)
    assert lrs[-1] == pytest.approx(0.0, abs=1e-12) and lrs[3] < lrs[2]


def test_bf16_autocast_trains_on_cpu(dataset, tmp_path):
    result = train(tiny_config(dataset, tmp_path / "run", steps=3, precision="bf16"))
    losses = [r["loss"] for r in read_metrics(tmp_path / "run") if r["split"] == "train"]
    assert result.step == 3 and all(torch.isfinite(torch.tensor(losses)))
    # The saved weights stay fp32: autocast changes the arithmetic, never the stored parameters.
    assert all(t.dtype == torch.float32 for t in _weights_at(tmp_path / "run", 3).values())


def test_training_time_is_logged_and_continues_on_resume(dataset, tmp_path):
    train(tiny_config(dataset, tmp_path / "run", steps=3))
    saved, policy_dict = load_run_config(tmp_path / "run")
    saved.steps = 6
    train(saved, resume=True, policy_config_dict=policy_dict)
    times = [r["train_time_s"] for r in read_metrics(tmp_path / "run") if r["split"] == "train"]
    assert len(times) == 6 and all(b > a for a, b in zip(times, times[1:]))


def test_each_start_records_the_machine_it_trained_on(dataset, tmp_path):
    from conceptact.machine import machine_label, read_machines

    train(tiny_config(dataset, tmp_path / "run", steps=3))
    saved, policy_dict = load_run_config(tmp_path / "run")
    saved.steps = 6
    with open(tmp_path / "run" / "machines.jsonl", "a") as f:
        f.write('{"from_step": 9, "cpu"')  # a line cut by a kill: skipped, and the next start is a line of its own
    train(saved, resume=True, policy_config_dict=policy_dict)
    first, resumed = read_machines(tmp_path / "run")
    assert (first["from_step"], resumed["from_step"]) == (0, 3)
    assert first["device"] == "cpu" and first["torch"] == torch.__version__
    assert first["torch_threads"] == torch.get_num_threads() and first["cores"] >= 1
    assert first["cpu"] and set(first["cpu_features"]) <= {"avx2", "avx512f", "avx512_bf16", "amx_bf16"}
    assert machine_label(first).startswith(first["cpu"])
    assert read_machines(tmp_path / "nothing") == []


def test_a_thread_change_mid_run_is_recorded_from_its_step(dataset, tmp_path, monkeypatch):
    from conceptact.machine import read_machines
    from conceptact.training import trainer

    start, calls = torch.get_num_threads(), iter(range(6))

    def changes_after_the_third_step():  # as the watch would, here or in an evaluation's rollouts
        if next(calls) == 2:
            torch.set_num_threads(start + 1)

    monkeypatch.setattr(trainer, "poll_cores", changes_after_the_third_step)
    try:
        train(tiny_config(dataset, tmp_path / "run", steps=6))
    finally:
        torch.set_num_threads(start)
    machines = read_machines(tmp_path / "run")
    assert [m["from_step"] for m in machines] == [0, 3]
    assert [m["torch_threads"] for m in machines] == [start, start + 1]


def test_machine_labels_name_the_widest_vector_instructions():
    from conceptact.machine import machine_label

    assert machine_label({"cpu": "AMD EPYC", "cpu_features": ["avx2"], "device": "cpu"}) == "AMD EPYC (AVX2)"
    xeon = {"cpu": "Intel Xeon", "cpu_features": ["avx2", "avx512f", "amx_bf16"], "device": "cpu"}
    assert machine_label(xeon) == "Intel Xeon (AMX)"
    assert machine_label({**xeon, "cpu_features": ["avx2", "avx512f"]}) == "Intel Xeon (AVX-512)"
    assert machine_label({"cpu": "Apple M2", "cpu_features": [], "device": "mps"}) == "mps on Apple M2"
    assert machine_label({**xeon, "device": "NVIDIA H100"}) == "NVIDIA H100 on Intel Xeon (AMX)"
    zen1 = {"cpu": "AMD EPYC", "cpu_generation": "family 23 model 1", "cpu_features": ["avx2"], "device": "cpu"}
    assert machine_label(zen1) == "AMD EPYC (AVX2, family 23 model 1)"  # not the same machine as a later EPYC's
    assert machine_label({**zen1, "cpu_features": []}) == "AMD EPYC (family 23 model 1)"


def test_the_cpu_is_read_from_the_first_processor_of_cpuinfo():
    from conceptact.machine import _cpu_info

    block = "processor\t: {n}\nvendor_id\t: AuthenticAMD\ncpu family\t: {family}\nmodel\t\t: {model}\n"
    block += "model name\t: AMD EPYC\nflags\t\t: fpu {flags}\n\n"
    first = block.format(n=0, family=23, model=1, flags="avx2 sse4_2")
    info = _cpu_info(first + block.format(n=1, family=25, model=17, flags="avx512f"))
    assert info == {"model name": "AMD EPYC", "generation": "family 23 model 1", "flags": {"fpu", "avx2", "sse4_2"}}
    arm = "processor\t: 0\nBogoMIPS\t: 50.00\nFeatures\t: fp asimd\nCPU part\t: 0xd0c\n\n"
    assert _cpu_info(arm) == {"model name": None, "generation": None, "flags": set()}
    assert _cpu_info("") == {"model name": None, "generation": None, "flags": set()}


def _weights_at(run_dir, step):
    return load_policy(run_dir / "checkpoints" / f"{step:07d}" / "pretrained_model").state_dict()


@pytest.mark.parametrize("max_norm", [1e-3, 1e3])  # clipping, and the skipped pass when none is needed
def test_clip_gradients_is_clip_grad_norm_bit_for_bit(max_norm):
    from conceptact.policies import make_config, make_policy
    from conceptact.testing import TINY_POLICY, synthetic_batch
    from conceptact.training.trainer import clip_gradients

    def gradients(clip):
        torch.manual_seed(0)
        policy = make_policy(make_config("act", "paper", **TINY_POLICY))
        policy(synthetic_batch(policy.config, 2))[0].backward()
        norm = clip(policy)
        return float(norm), [p.grad.clone() for p in policy.parameters()]

    norm, ours = gradients(lambda p: clip_gradients(p, max_norm, torch.device("cpu")))
    norm_torch, theirs = gradients(lambda p: torch.nn.utils.clip_grad_norm_(p.parameters(), max_norm))
    assert norm == norm_torch and (norm > max_norm) == (max_norm < 1)
    assert all(torch.equal(a, b) for a, b in zip(ours, theirs))


def test_resuming_a_finished_run_says_it_is_complete(dataset, tmp_path, capsys):
    from conceptact.cli.main import main

    train(tiny_config(dataset, tmp_path / "run"))
    before = read_metrics(tmp_path / "run")
    saved, policy_dict = load_run_config(tmp_path / "run")
    result = train(saved, resume=True, policy_config_dict=policy_dict)
    assert result.already_complete and result.step == 6
    assert result.last_metrics == [r for r in before if r["split"] == "train"][-1]  # the run's last logged step
    assert read_metrics(tmp_path / "run") == before  # nothing trained, nothing logged again
    capsys.readouterr()
    assert main(["train", "--resume", str(tmp_path / "run")]) == 0
    out = capsys.readouterr().out
    assert "already complete at 6 steps" in out and "nan" not in out


def test_eval_config_nests_overrides_and_loads_legacy_flat_fields():
    cfg = apply_overrides(TrainConfig(), ["--eval.episodes=3", "--eval.task=ordering", "--eval.split=train"])
    assert cfg.eval.episodes == 3 and cfg.eval.task == "ordering" and cfg.eval.split == "train"
    assert TrainConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg  # what config.json round-trips
    with pytest.raises(
        ValueError, match=r"--eval.epsiodes: no such evaluation field of EvalConfig; did you mean episodes"
    ):
        apply_overrides(TrainConfig(), ["--eval.epsiodes=3"])
    # Run configs saved before EvalConfig kept the fields flat.
    legacy = TrainConfig.from_dict({"eval_every": 5, "eval_episodes": 4, "eval_task": "sorting", "eval_max_steps": 20})
    assert legacy.eval_every == 5 and legacy.eval == EvalConfig(task="sorting", episodes=4, max_steps=20)
    with pytest.raises(ValueError, match=r"TrainConfig.method='conceptactt': expected one of \['act', "):
        TrainConfig(method="conceptactt")
    with pytest.raises(ValueError, match=r"EvalConfig.split='test'"):
        TrainConfig(eval={"split": "test"})


def test_keep_checkpoints_prunes_older_ones_and_resume_still_works(tmp_path, dataset):
    run = tmp_path / "run"
    cfg = tiny_config(dataset, run, steps=6, save_every=2, keep_checkpoints=1)
    train(cfg)
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == ["0000006", "last"]
    longer = TrainConfig.from_dict({**cfg.to_dict(), "steps": 8})
    result = train(longer, resume=True, policy_config_dict=load_run_config(run)[1])
    assert result.step == 8 and sorted(p.name for p in (run / "checkpoints").iterdir()) == ["0000008", "last"]
    with pytest.raises(ValueError, match="keep_checkpoints=-1"):
        TrainConfig(keep_checkpoints=-1)


def test_the_rule_comes_from_the_data_and_a_run_never_resumes_under_another(tmp_path):
    from conceptact.sim.collect import collect_demonstrations
    from conceptact.training.setup import dataset_rule

    ds = tmp_path / "formula"
    collect_demonstrations("sorting", ds, configs=["cube-green-1"], rule="formula", video_codec="h264", progress=False)
    assert LeRobotDataset(ds).concepts.source == {"task": "sorting", "rule": "formula"}
    cfg = tiny_config(ds, tmp_path / "run", steps=2, save_every=1, holdout=0.0)
    train(cfg)  # eval.rule unset: the data's rule, not the default (prose)
    saved, policy_dict = load_run_config(tmp_path / "run")
    assert saved.eval.task == "sorting" and saved.eval.rule == "formula"
    saved.steps = 3
    prose = dataclasses.replace(saved, eval=saved.eval.replace(rule="prose"))
    with pytest.warns(UserWarning, match="collected under 'formula'"):
        with pytest.raises(ValueError, match="started under the sorting rule 'formula' and cannot be resumed"):
            train(prose, resume=True, policy_config_dict=policy_dict)
    # concepts.json written before the rule was recorded: the targets tell it (cube-green → A only by formula)
    path = ds / "meta" / "concepts.json"
    data = json.loads(path.read_text())
    del data["source"]
    path.write_text(json.dumps(data))
    assert dataset_rule([LeRobotDataset(ds)], "sorting") == "formula"


def test_concept_classes_supervise_a_subset_of_the_annotated_classes(dataset, tmp_path):
    from conceptact.data.dataset import EpisodeFrameDataset
    from conceptact.training.setup import select_classes

    cfg = tiny_config(dataset, tmp_path / "run", steps=2, concept_classes=["color"])
    train(cfg)
    policy = load_policy(tmp_path / "run" / "checkpoints" / "0000002" / "pretrained_model")
    assert policy.config.schema.names == ["color"]
    logged = [r for r in read_metrics(tmp_path / "run") if r["split"] == "train"][-1]
    assert "concept_acc/color" in logged and not any("shape" in k for k in logged)
    with pytest.raises(ValueError, match=r"concept_classes \['colour'\] are not annotated in .*classes: \["):
        train(tiny_config(dataset, tmp_path / "bad", steps=1, concept_classes=["colour"]))
    with pytest.raises(ValueError, match="expected distinct class names"):
        tiny_config(dataset, tmp_path / "bad", concept_classes=["color", "color"])
    # without the choice, a class the schema lacks is still refused, never dropped silently
    color_only = select_classes(LeRobotDataset(dataset).concepts.schema, ["color"], dataset)
    with pytest.raises(ValueError, match=r"concept class\(es\) \['shape'\] are not in the given schema"):
        EpisodeFrameDataset(LeRobotDataset(dataset), 4, concept_schema=color_only)


def test_the_concept_signal_is_logged_every_n_steps_and_changes_no_weight(dataset, tmp_path):
    policy = {**tiny_config(dataset, "x").policy, "dropout": 0.1}  # every step draws from the RNG
    measured = train(tiny_config(dataset, tmp_path / "a", policy=policy, concept_signal_every=2, log_every=3))
    plain = train(tiny_config(dataset, tmp_path / "b", policy=policy, concept_signal_every=0))
    logged = {m["step"]: m.get("concept_signal") for m in read_metrics(tmp_path / "a") if m["split"] == "train"}
    assert sorted(s for s, v in logged.items() if v is not None) == [2, 4, 6]
    assert all(v > 0 for v in logged.values() if v is not None)
    assert not any("concept_signal" in m for m in read_metrics(tmp_path / "b"))
    a, b = _weights(tmp_path / "a"), _weights(tmp_path / "b")
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert measured.step == plain.step == 6


def test_where_the_policy_looks_is_logged_every_n_steps_and_at_the_last_and_changes_no_weight(dataset, tmp_path):
    policy = {**tiny_config(dataset, "x").policy, "dropout": 0.1}  # every step draws from the RNG
    train(tiny_config(dataset, tmp_path / "a", policy=policy, reach_every=4, log_every=5))
    train(tiny_config(dataset, tmp_path / "b", policy=policy, reach_every=0))
    keys = {f"reach/{w}_{p}" for w in ("images", "state") for p in ("first", "all")}
    measured = {m["step"]: m for m in read_metrics(tmp_path / "a") if m["split"] == "train" and keys & set(m)}
    assert sorted(measured) == [4, 6]  # every 4 steps and at the last, logged though log_every is 5
    assert all(keys <= set(m) and all(m[k] >= 0 for k in keys) for m in measured.values())
    assert any(m[k] > 0 for m in measured.values() for k in keys)  # a random network still moves with its inputs
    assert not any(keys & set(m) for m in read_metrics(tmp_path / "b"))
    a, b = _weights(tmp_path / "a"), _weights(tmp_path / "b")
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_reach_needs_two_episodes_and_a_count(tmp_path):
    one = make_dataset(tmp_path / "one", lengths=(12,))
    train(tiny_config(one, tmp_path / "run", steps=2, reach_every=1, holdout=0.0))
    assert not any(any(k.startswith("reach/") for k in m) for m in read_metrics(tmp_path / "run"))
    with pytest.raises(ValueError, match=r"reach_every=-1: expected N ≥ 0"):
        tiny_config(one, tmp_path / "bad", reach_every=-1)
