"""The LeRobot plugin, inside LeRobot (its own venv: `make test-lerobot-plugin`; skipped elsewhere)."""

import importlib.metadata
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

lerobot = pytest.importorskip("lerobot", reason="the plugin tests run in the LeRobot venv (make test-lerobot-plugin)")

import torch  # noqa: E402
from lerobot.utils.import_utils import register_third_party_plugins  # noqa: E402

register_third_party_plugins()  # what every lerobot-* command does first: imports lerobot_policy_conceptact

TINY = {"dim_model": 32, "n_heads": 2, "dim_feedforward": 64, "chunk_size": 4, "n_action_steps": 1}
TRAIN = Path(sys.executable).with_name("lerobot-train")
AUTHORS = "Grasping Color: {color} Shape: {shape} Location: {location} Dropoff: {target}"


def lerobot_train(dataset: Path, out: Path, steps: int, policy_type: str = "conceptact", **overrides) -> list[dict]:
    """Run lerobot-train as a user would; the logged metrics of every log step."""
    output = _train_output(dataset, out, policy_type, steps, overrides)
    logs = re.findall(r"step:(\d+) .*?loss:([\d.]+).*?concept_loss:([\d.]+)", output)
    return [{"step": int(s), "loss": float(loss), "concept_loss": float(c)} for s, loss, c in logs]


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    from conceptact.sim.collect import collect_demonstrations

    path = tmp_path_factory.mktemp("plugin") / "sorting"
    configs = ["cube-green-1", "cylinder-blue-2", "rectangle-red-3"]
    collect_demonstrations("sorting", path, configs=configs, video_codec="h264", progress=False)
    return path


@pytest.fixture(scope="module")
def trained(dataset, tmp_path_factory) -> tuple[Path, list[dict]]:
    out = tmp_path_factory.mktemp("plugin") / "out"
    logs = lerobot_train(dataset, out, steps=32, concept_weight=1.0, lr=1e-3, lr_backbone=1e-3)
    return out, logs


def test_installed_name_keeps_underscores_and_types_register():
    names = {d.metadata["Name"] for d in importlib.metadata.distributions()}
    assert "lerobot_policy_conceptact" in names  # what LeRobot's plugin discovery matches on
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()
    assert {"conceptact", "conceptact_heads", "lav_act"} <= set(PreTrainedConfig.get_known_choices())
    assert get_policy_class("conceptact_heads").__name__ == "ConceptACTHeadsPolicy"


def test_lerobot_train_learns_the_concepts(trained):
    _, logs = trained
    assert [r["step"] for r in logs] == [4, 8, 12, 16, 20, 24, 28, 32]
    assert all(r["concept_loss"] > 0 for r in logs)
    first, last = logs[0]["concept_loss"] + logs[1]["concept_loss"], logs[-2]["concept_loss"] + logs[-1]["concept_loss"]
    assert last < first - 0.1  # two log steps each (batches of 4 are noisy); ln 3 + ln 4 + ln 5 + ln 2 at chance


def test_saved_output_loads_and_acts_through_lerobots_processors_as_conceptact_does(trained):
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    from conceptact.policies import load_policy
    from conceptact.sim import make_env
    from conceptact.training.checkpoint import resolve_policy_dir

    out, _ = trained
    directory = out / "checkpoints" / "last" / "pretrained_model"
    policy = get_policy_class("conceptact").from_pretrained(directory)
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(directory))
    ours = load_policy(resolve_policy_dir(out))  # the same checkpoint, loaded without LeRobot
    env = make_env("sorting", image_size=(96, 128))
    try:
        obs, _ = env.reset(seed=0, options={"config": "cube-red-1"})
    finally:
        env.close()
    frame = {"observation.state": torch.from_numpy(obs["observation.state"]).float()}
    for key in ("observation.images.scene", "observation.images.wrist"):
        frame[key] = torch.from_numpy(np.ascontiguousarray(obs[key])).permute(2, 0, 1).float() / 255.0
    policy.reset()
    action = post(policy.select_action(pre(dict(frame))))
    ours.reset()
    expected = ours.select_action(obs)
    assert action.shape == (1, 6)
    torch.testing.assert_close(action[0], expected, rtol=1e-4, atol=1e-4)


def test_conceptact_eval_scores_the_lerobot_output(trained, tmp_path):
    out, _ = trained
    report = tmp_path / "eval.json"
    cmd = [sys.executable, "-m", "conceptact.cli.main", "eval", "--checkpoint", str(out), "--task", "sorting"]
    run = subprocess.run(
        [*cmd, "--episodes", "1", "--max-steps", "5", "--out", str(report), "--no-progress"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode == 0, run.stderr
    result = json.loads(report.read_text())
    assert result["n_episodes"] == 1 and set(result["concept_accuracy"]) == {"shape", "color", "location", "target"}


@pytest.fixture(scope="module")
def recorded(dataset, tmp_path_factory) -> Path:
    """The demonstrations rewritten frame by frame by LeRobot's own writer: the authors' task strings, no concepts."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset as LeRobotWriter

    from conceptact.data import LeRobotDataset

    ours = LeRobotDataset(dataset)
    features = {
        k: {kk: v for kk, v in f.items() if kk in ("dtype", "shape", "names")}
        for k, f in ours.features.items()
        if k.startswith("observation.") or k == "action"
    }
    root = tmp_path_factory.mktemp("plugin") / "recorded"
    writer = LeRobotWriter.create("local/recorded", fps=ours.fps, features=features, root=root, use_videos=True)
    for ep in range(ours.num_episodes):
        task = AUTHORS.format(**ours.concepts.get(ep))  # "Grasping Color: green Shape: cube Location: 1 …"
        numeric = ours.episode(ep)
        images = {k: ours.frames(ep, k) for k in ours.camera_keys}
        for t in range(int(ours.episode_lengths[ep])):
            frame = {k: numeric[k][t] for k in features if k not in images}
            writer.add_frame({**frame, **{k: v[t] for k, v in images.items()}, "task": task})
        writer.save_episode()
    writer.finalize()
    assert not (root / "meta" / "concepts.json").exists()
    return root


def test_a_lerobot_recorded_dataset_trains_through_the_task_string_fallback(recorded, tmp_path):
    logs = lerobot_train(recorded, tmp_path / "out", steps=8)
    assert logs and all(r["concept_loss"] > 0 for r in logs)
    saved = json.loads((tmp_path / "out" / "checkpoints" / "last" / "pretrained_model" / "config.json").read_text())
    assert sorted(saved["concept_schema"]) == ["color", "location", "shape", "target"]  # the template's fields
    assert sorted(saved["concept_schema"]["target"]) == ["A", "B"]  # the values the task strings name


def test_the_annotation_page_plays_and_annotates_a_dataset_lerobot_wrote(recorded, tmp_path):
    """`conceptact annotate --web --template` on LeRobot's own files: its episode windows, its codec, in Chromium."""
    import shutil

    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

    from conceptact.annotator.store import AnnotationStore
    from conceptact.data.annotate import assignments_from_template
    from conceptact.data.concepts_io import ConceptAnnotations, schema_from_values
    from conceptact.data.video import probe_video
    from tests.annotator.browser import CHROMIUM, NO_CHROMIUM, chromium, open_page, saved, wait_playing
    from tests.annotator.conftest import running_server

    root = tmp_path / "recorded"
    shutil.copytree(recorded, root)
    meta = LeRobotDatasetMetadata("local/recorded", root=root)
    found, unmatched = assignments_from_template(
        [meta.episodes[ep]["tasks"][0] for ep in range(meta.total_episodes)], AUTHORS
    )
    assert not unmatched
    schema = schema_from_values(found.values(), ["color", "shape", "location", "target"])
    store = AnnotationStore.open(root, ConceptAnnotations(schema, num_episodes=meta.total_episodes), template=AUTHORS)
    assert store.suggestions == found  # every task string parsed into its four values
    for ep in range(meta.total_episodes):
        for cam, segment in zip(meta.video_keys, store.episode(ep)["videos"], strict=True):
            assert segment["camera"] == cam
            assert segment["start"] == pytest.approx(meta.episodes[ep][f"videos/{cam}/from_timestamp"])
            assert segment["end"] == pytest.approx(meta.episodes[ep][f"videos/{cam}/to_timestamp"], abs=1 / meta.fps)
    codecs = {probe_video(p)["codec"] for p in store.video_files}
    assert codecs <= {"av1", "h264"}, codecs

    if CHROMIUM is None:
        pytest.skip(NO_CHROMIUM)
    errors: list[str] = []
    with running_server(store) as url, chromium() as browser:
        page = open_page(browser, errors)
        page.goto(url)
        page.wait_for_selector("#episode-index:has-text('0')")
        first = store.episode(0)["videos"][0]
        videos = wait_playing(page, first["start"], first["end"])
        assert all(v["duration"] > 0 and v["error"] is None for v in videos)
        page.keyboard.press("Enter")  # accept the task string's values
        saved(page)
        page.keyboard.press("ArrowRight")
        page.wait_for_selector("#episode-index:has-text('1')")
        second = store.episode(1)["videos"][0]
        wait_playing(page, second["start"], second["end"])
        page.keyboard.press("2")  # color: the second value, whatever the suggestion says
        saved(page)
    assert not errors
    on_disk = ConceptAnnotations.load(root)
    assert on_disk.get(0) == found[0]
    assert on_disk.get(1) == {"color": schema["color"].values[1]}


def test_a_concept_policy_without_concepts_or_matching_tasks_fails_clearly(dataset, tmp_path):
    from lerobot_policy_conceptact.concept_labels import ConceptLabels

    with pytest.raises(ValueError, match=r"no meta/concepts.json, and none of its 1 task string\(s\) match"):
        ConceptLabels.from_dataset(tmp_path, 1, ["pick the thing"], AUTHORS)


@pytest.mark.parametrize("method", ["conceptact", "conceptact-heads", "act"])  # act: LeRobot's own ACT
def test_a_conceptact_train_checkpoint_exports_to_lerobot_in_one_command(dataset, tmp_path, method):
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    from conceptact.policies import load_policy
    from conceptact.testing import TINY_POLICY
    from conceptact.training import TrainConfig, train

    run = tmp_path / "run"
    policy_overrides = {**TINY_POLICY, "chunk_size": 4, "n_action_steps": 4, "temporal_ensemble_coeff": None}
    if method == "act":  # LeRobot's ACT has a frozen-batch-norm ResNet
        policy_overrides.update(vision_backbone="resnet18", backbone_norm="frozen_bn")
    cfg = TrainConfig(
        datasets=[str(dataset)],
        method=method,
        steps=3,
        batch_size=2,
        out=str(run),
        progress=False,
        policy=policy_overrides,
        holdout=0.0,
    )
    train(cfg)
    out = tmp_path / "exported"
    cmd = [sys.executable, "-m", "lerobot_policy_conceptact.export", str(run), str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    kind = method.replace("-", "_")
    policy = get_policy_class(kind).from_pretrained(out)
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(out))
    ours = load_policy(run / "checkpoints" / "0000003" / "pretrained_model")
    state = torch.randn(6)
    images = {f"observation.images.{c}": torch.rand(3, *ours.config.image_size) for c in ours.config.cameras}
    policy.reset()
    ours.reset()
    action = post(policy.select_action(pre({"observation.state": state, **images})))
    # Two float32 implementations summing in different orders (a ResNet-18 for `act`): actions in degrees agree
    # to ~1e-5 relative, more than assert_close's float32 default (1.3e-6) allows on every weight draw.
    expected = ours.select_action({"observation.state": state, **images})
    torch.testing.assert_close(action[0], expected, rtol=1e-4, atol=1e-4)
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert again.returncode != 0 and "not empty" in again.stderr  # never overwrites


def test_lav_act_trains_on_the_task_strings_and_reads_the_task_at_deployment(dataset, tmp_path):
    pytest.importorskip("transformers", reason="LAV-ACT's text encoder: conceptact[language]")
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    out = tmp_path / "out"
    logs = re.findall(r"step:\d+ .*?l1_loss:([\d.]+)", _train_output(dataset, out, "lav_act"))
    assert logs  # trained (no concept loss: LAV-ACT conditions on the description instead)
    directory = out / "checkpoints" / "last" / "pretrained_model"
    policy = get_policy_class("lav_act").from_pretrained(directory)
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(directory))
    frame = {"observation.state": torch.zeros(6)}
    for cam in ("scene", "wrist"):
        frame[f"observation.images.{cam}"] = torch.rand(3, 96, 128)
    with pytest.raises(KeyError, match="task"):
        policy.select_action(pre(dict(frame)))
    policy.reset()
    task = "Pick up the red cube at location 3 and place it in area A"
    action = post(policy.select_action(pre({**frame, "task": task})))
    assert action.shape == (1, 6) and torch.isfinite(action).all()


def _train_output(dataset: Path, out: Path, policy_type: str, steps: int = 8, overrides: dict | None = None) -> str:
    cmd = [
        str(TRAIN),
        "--dataset.repo_id=local/test",
        f"--dataset.root={dataset}",
        f"--policy.type={policy_type}",
        "--policy.preset=cpu",
        f"--policy.overrides={json.dumps({**TINY, **(overrides or {})})}",
        "--policy.push_to_hub=false",
        "--policy.device=cpu",
        f"--steps={steps}",
        "--batch_size=4",
        f"--output_dir={out}",
        f"--save_freq={steps}",
        "--log_freq=4",
        "--wandb.enable=false",
        "--num_workers=0",
        "--seed=0",
    ]
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    run = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    return run.stdout + run.stderr


# --- the benchmark inside LeRobot's evaluation loop: --env.type=conceptact --------------------------------------
EVAL = Path(sys.executable).with_name("lerobot-eval")


class ReplayPolicy(torch.nn.Module):
    """Replays fixed action sequences, one per sub-env (zeros once one runs out): LeRobot's loop scores them."""

    def __init__(self, actions: list[np.ndarray]):
        super().__init__()
        self.actions, self.t = actions, 0

    def reset(self):
        self.t = 0

    def select_action(self, batch):
        rows = [a[self.t] if self.t < len(a) else np.zeros(6, np.float32) for a in self.actions]
        self.t += 1
        return torch.from_numpy(np.stack(rows))


def demonstrator_episode(config: str, seed: int) -> tuple[np.ndarray, int]:
    """The scripted demonstrator's actions in conceptact's own eval env, and the score they reach."""
    from conceptact.sim import make_env
    from conceptact.sim.demonstrator import ScriptedDemonstrator

    env = make_env("sorting", image_size=(96, 128))
    try:
        demo = ScriptedDemonstrator(env)
        obs, _ = env.reset(seed=seed, options={"config": config})
        demo.reset()
        actions, terminated, truncated = [], False, False
        while not (demo.done or terminated or truncated):
            action = demo.act(obs)
            actions.append(action)
            obs, _, terminated, truncated, info = env.step(action)
        return np.stack(actions).astype(np.float32), info["score"]
    finally:
        env.close()


def test_lerobots_loop_on_our_env_runs_conceptact_evals_episodes_and_scores_them_as_we_do():
    """Seed S + i → configuration i of the held-out split (S a multiple of 10), the same initial state as
    `conceptact eval --seed S`, and LeRobot's sum/max reward and success equal to our score and full score."""
    from lerobot.envs.factory import make_env, make_env_config
    from lerobot.scripts.lerobot_eval import rollout

    from conceptact.sim import get_task

    held_out = [c.id for c in get_task("sorting").configurations_for("eval")]
    start = 1000  # lerobot-eval's default seed
    episodes = [demonstrator_episode(held_out[i], start + i) for i in range(2)]
    assert [score for _, score in episodes] == [3, 3]
    cfg = make_env_config("conceptact", task="sorting")
    vec = make_env(cfg, n_envs=2, use_async_envs=False)["conceptact"][0]
    try:
        identity = lambda x: x  # noqa: E731  (no normalisation: the actions are already in joint units)
        data = rollout(
            vec, ReplayPolicy([a for a, _ in episodes]), identity, identity, identity, identity,
            seeds=[start, start + 1],
        )  # fmt: skip
        obs, reset_info = vec.reset(seed=[start, start + 1])
        assert list(reset_info["config_id"]) == held_out[:2]
        assert list(vec.call("task_description")) == [
            get_task("sorting").configuration(c).description for c in held_out[:2]
        ]
    finally:
        vec.close()
    for env_ix, (actions, _) in enumerate(episodes):
        done = int(torch.argmax(data["done"][env_ix].int()))
        assert done == len(actions) - 1  # the episode ended where conceptact's did: on full score
        rewards = data["reward"][env_ix, : done + 1]
        assert rewards[:-1].abs().sum() == 0 and rewards[-1] == 3  # the score, once, at the end
        assert bool(data["success"][env_ix, done])

    from conceptact.sim import make_env as ours

    env = ours("sorting", image_size=(96, 128))
    try:
        mine, _ = env.reset(seed=start + 1, options={"config": held_out[1]})
    finally:
        env.close()
    np.testing.assert_array_equal(obs["agent_pos"][1], mine["observation.state"])
    np.testing.assert_array_equal(obs["pixels"]["wrist"][1], mine["observation.images.wrist"])


def test_lerobots_async_envs_build_ours_in_their_own_processes():
    """lerobot-eval's default: sub-envs in forkserver processes, which must find the registered gym ids."""
    from lerobot.envs.factory import make_env, make_env_config

    from conceptact.sim import get_task

    train = [c.id for c in get_task("ordering").configurations_for("train")]
    vec = make_env(make_env_config("conceptact", task="ordering", split="train"), n_envs=2, use_async_envs=True)
    vec = vec["conceptact"][0]
    try:
        assert type(vec).__name__ == "AsyncVectorEnv"
        obs, info = vec.reset(seed=[0, 55])
        assert list(info["config_id"]) == [train[0], train[55 % len(train)]]
        assert obs["pixels"]["scene"].shape == (2, 96, 128, 3) and obs["agent_pos"].shape == (2, 6)
    finally:
        vec.close()


SMALL_VIDEOS = {"render_height": 96, "render_width": 128}  # lerobot-eval renders up to 10 episodes


def lerobot_eval(policy_dir: Path, out: Path, episodes: int, steps: int, policy_args=(), **env) -> dict:
    """Run lerobot-eval as a user would; its eval_info.json."""
    cmd = [
        str(EVAL),
        f"--policy.path={policy_dir}",
        *policy_args,
        "--env.type=conceptact",
        *[f"--env.{k}={v}" for k, v in {"task": "sorting", "episode_length": steps, **SMALL_VIDEOS, **env}.items()],
        f"--eval.n_episodes={episodes}",
        f"--eval.batch_size={episodes}",
        "--eval.use_async_envs=false",
        "--policy.device=cpu",
        f"--output_dir={out}",
    ]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=900, env={"MUJOCO_GL": "egl", **os.environ})
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    return json.loads((out / "eval_info.json").read_text())


def test_lerobot_eval_and_conceptact_eval_score_the_plugins_checkpoint_alike(trained, tmp_path):
    out, _ = trained
    info = lerobot_eval(out / "checkpoints" / "last" / "pretrained_model", tmp_path / "lerobot", episodes=2, steps=30)
    ours = tmp_path / "eval.json"
    cmd = [sys.executable, "-m", "conceptact.cli.main", "eval", "--checkpoint", str(out), "--task", "sorting"]
    cmd += ["--episodes", "2", "--max-steps", "30", "--seed", "1000", "--out", str(ours), "--no-progress"]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    (theirs,) = info["per_task"]
    mine = json.loads(ours.read_text())["episodes"]
    assert [e["seed"] for e in mine] == [1000, 1001] and info["overall"]["n_episodes"] == 2
    assert theirs["metrics"]["sum_rewards"] == theirs["metrics"]["max_rewards"] == [e["score"] for e in mine]
    assert theirs["metrics"]["successes"] == [e["success"] for e in mine]
    assert len(theirs["metrics"]["video_paths"]) == 2 and all(
        Path(p).is_file() for p in theirs["metrics"]["video_paths"]
    )


def test_the_plugins_conceptact_takes_interventions_from_its_config_and_lerobot_eval_runs_them(trained, tmp_path):
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    from conceptact.policies.common.interventions import InterventionError

    out, _ = trained
    directory = out / "checkpoints" / "last" / "pretrained_model"
    kind = get_policy_class("conceptact")
    plain = kind.from_pretrained(directory)
    config = PreTrainedConfig.from_pretrained(directory)
    config.interventions = {"target": "B"}
    forced = kind.from_pretrained(directory, config=config)
    assert plain.inner.interventions == {} and forced.inner.interventions == {"target": "B"}
    pre, _ = make_pre_post_processors(plain.config, pretrained_path=str(directory))
    frame = {"observation.state": torch.zeros(6)}
    for cam in ("scene", "wrist"):
        frame[f"observation.images.{cam}"] = torch.rand(3, 96, 128)
    batch = pre(dict(frame))
    assert forced.inner.predict_concepts(batch)["target"].tolist() == [[0.0, 1.0]]
    assert not torch.equal(plain.predict_action_chunk(batch), forced.predict_action_chunk(batch))
    config.interventions = {"target": "C"}
    with pytest.raises(InterventionError, match="values: \\['A', 'B'\\] or 'uniform'"):
        kind.from_pretrained(directory, config=config)
    info = lerobot_eval(
        directory, tmp_path / "forced", episodes=1, steps=10, policy_args=['--policy.interventions={"target": "B"}']
    )
    assert info["overall"]["n_episodes"] == 1


def test_lerobot_eval_scores_lerobots_own_act_trained_on_a_collected_dataset(dataset, tmp_path):
    out = tmp_path / "act"
    cmd = [
        str(TRAIN),
        "--dataset.repo_id=local/test",
        f"--dataset.root={dataset}",
        "--policy.type=act",
        "--policy.dim_model=32",
        "--policy.n_heads=2",
        "--policy.dim_feedforward=64",
        "--policy.chunk_size=4",
        "--policy.n_action_steps=4",
        "--policy.n_encoder_layers=1",
        "--policy.n_decoder_layers=1",
        "--policy.use_vae=false",
        "--policy.pretrained_backbone_weights=null",
        "--policy.push_to_hub=false",
        "--policy.device=cpu",
        "--steps=2",
        "--batch_size=2",
        f"--output_dir={out}",
        "--save_freq=2",
        "--wandb.enable=false",
        "--num_workers=0",
        # evaluating in our env while it trains (LeRobot 0.6's flag; --eval_freq before)
        "--env.type=conceptact",
        "--env.episode_length=10",
        *[f"--env.{k}={v}" for k, v in SMALL_VIDEOS.items()],
        "--env_eval_freq=2",
        "--eval.n_episodes=1",
        "--eval.batch_size=1",
    ]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=900, env={"MUJOCO_GL": "egl", **os.environ})
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert "Eval policy at step 2" in run.stdout + run.stderr
    assert (out / "eval" / "videos_step_000002" / "conceptact_0" / "eval_episode_0.mp4").is_file()
    info = lerobot_eval(out / "checkpoints" / "last" / "pretrained_model", tmp_path / "eval", episodes=3, steps=10)
    (scored,) = info["per_task"]
    assert len(scored["metrics"]["max_rewards"]) == 3 and info["overall"]["n_episodes"] == 3
    assert all(0 <= r <= 3 for r in scored["metrics"]["max_rewards"]) and "pc_success" in info["overall"]


GUIDE = Path(__file__).resolve().parents[2] / "docs" / "lerobot.md"


def guide_commands(program: str) -> list[list[str]]:
    """The arguments of each of docs/lerobot.md's ``program`` commands, as a shell would split them."""
    import shlex

    blocks = re.findall(r"^```\n(.*?)^```", GUIDE.read_text(), flags=re.S | re.M)
    lines = [line for b in blocks for line in b.replace("\\\n", " ").splitlines()]
    commands = [shlex.split(line) for line in lines if line.startswith(program + " ")]
    assert commands, f"no {program} command in {GUIDE}"
    return [words[1:] for words in commands]


def guide_command(program: str) -> list[str]:
    (command,) = guide_commands(program)
    return command


def parse_as_lerobot(main, args: list[str], monkeypatch):
    """The config LeRobot's own ``@parser.wrap()`` builds from ``args``, as the command line would, without
    running the command (no arm, no camera).
    """
    from lerobot.configs import parser

    config_class = next(iter(main.__annotations__.values()))

    def keep(cfg: config_class):  # the wrapper reads this annotation, as on the real function
        return cfg

    monkeypatch.setattr(sys, "argv", [main.__name__, *args])
    return parser.wrap()(keep)()


def test_the_guides_lerobot_record_command_parses_as_lerobot_would(monkeypatch):
    from lerobot.scripts.lerobot_record import record

    cfg = parse_as_lerobot(record, guide_command("lerobot-record"), monkeypatch)
    assert cfg.robot.type == "so100_follower" and cfg.teleop.type == "so100_leader"
    assert set(cfg.robot.cameras) == {"scene", "wrist"}  # the camera keys the policy is trained on
    assert cfg.dataset.root == "data/sorting" and cfg.dataset.push_to_hub is False


def test_the_guides_lerobot_rollout_command_loads_the_trained_policy_and_its_interventions(trained, monkeypatch):
    from lerobot.scripts.lerobot_rollout import rollout

    model = trained[0] / "checkpoints" / "last" / "pretrained_model"
    args = guide_command("lerobot-rollout")
    (path,) = [a for a in args if a.startswith("--policy.path=")]
    assert path == "--policy.path=outputs/conceptact/checkpoints/last/pretrained_model"  # lerobot-train's output_dir
    args = [f"--policy.path={model}" if a == path else a for a in args]
    cfg = parse_as_lerobot(rollout, args, monkeypatch)
    assert cfg.policy.type == "conceptact" and cfg.strategy.type == "base" and cfg.duration == 60
    assert set(cfg.robot.cameras) == {"scene", "wrist"}
    steered = parse_as_lerobot(rollout, [*args, '--policy.interventions={"target": "B"}'], monkeypatch)
    assert steered.policy.interventions == {"target": "B"}  # the guide's way to steer the arm


def test_the_guides_lerobot_train_commands_parse_as_lerobot_would(monkeypatch):
    from lerobot.scripts.lerobot_train import train

    real, sim = guide_commands("lerobot-train")  # section 4 (the arm's data), section 6 (the simulator's)
    cfg = parse_as_lerobot(train, real, monkeypatch)
    assert cfg.policy.type == "conceptact" and cfg.policy.preset == "paper" and cfg.steps == 30000
    assert cfg.dataset.root == "data/sorting" and str(cfg.output_dir) == "outputs/conceptact"
    cfg = parse_as_lerobot(train, sim, monkeypatch)
    assert cfg.policy.preset == "cpu" and cfg.dataset.root == "data/sim_sorting"


def test_the_guides_lerobot_eval_command_parses_as_lerobot_would(trained, monkeypatch):
    from lerobot.scripts.lerobot_eval import eval_main

    (args,) = guide_commands("lerobot-eval")
    model = trained[0] / "checkpoints" / "last" / "pretrained_model"
    args = [f"--policy.path={model}" if a.startswith("--policy.path=") else a for a in args]
    cfg = parse_as_lerobot(eval_main, args, monkeypatch)
    assert cfg.env.type == "conceptact" and cfg.env.task == "sorting" and cfg.eval.n_episodes == 20
    assert cfg.policy.type == "conceptact"
