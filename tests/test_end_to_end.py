"""The whole pipeline on tiny budgets: collect → train → evaluate, through the CLI and the demo job."""

import json

import av

from conceptact.cli.main import main
from conceptact.data import LeRobotDataset
from conceptact.evaluation import EvalConfig
from conceptact.experiments.demo import DemoConfig, format_table, run_demo
from conceptact.sim import get_task
from conceptact.testing import TINY_POLICY

TINY = [
    "--policy.dim_model=32",
    "--policy.n_heads=2",
    "--policy.dim_feedforward=64",
    "--policy.chunk_size=5",
    "--policy.n_action_steps=5",
    "--policy.n_encoder_layers=2",
    "--policy.n_vae_encoder_layers=1",
]


def test_collect_train_eval_cli(tmp_path, capsys):
    ds = tmp_path / "ds"
    assert (
        main(
            [
                "collect",
                "--task",
                "sorting",
                "--configs",
                "cube-green-1",
                "rectangle-blue-3",
                "--out",
                str(ds),
                "--no-progress",
                "--video-codec",
                "h264",
            ]
        )
        == 0
    )
    assert LeRobotDataset(ds).num_episodes == 2
    run = tmp_path / "run"
    assert (
        main(
            [
                "train",
                "--dataset",
                str(ds),
                "--method",
                "conceptact",
                "--steps",
                "3",
                "--out",
                str(run),
                "--no-progress",
                "--batch_size=4",
                "--holdout=0.5",
                *TINY,
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert (
        main(
            [
                "eval",
                "--checkpoint",
                str(run),
                "--task",
                "sorting",
                "--episodes",
                "1",
                "--max-steps",
                "20",
                "--json",
                "--no-progress",
            ]
        )
        == 0
    )  # a run directory resolves to its last checkpoint
    report = json.loads(capsys.readouterr().out)
    saved = run / "checkpoints" / "0000003" / "pretrained_model" / "eval.json"
    assert json.loads(saved.read_text())["episodes"] == report["episodes"]
    assert report["n_episodes"] == 1
    episode = report["episodes"][0]
    assert episode["steps"] == 20 and 0 <= episode["score"] <= 3
    assert set(episode["concepts"]) == {"shape", "color", "location", "target"}
    assert set(episode["first_concepts"]) == {"shape", "color", "location", "target"}
    # the resolved rule in every artefact: dataset, run config, checkpoint, eval.json
    assert LeRobotDataset(ds).concepts.source == {"task": "sorting", "rule": "prose"}
    assert json.loads((run / "config.json").read_text())["train"]["eval"]["rule"] == "prose"
    trained = json.loads((run / "checkpoints" / "0000003" / "pretrained_model" / "training_data.json").read_text())
    assert trained == {"datasets": [str(ds)], "task": "sorting", "rule": "prose"}
    assert report["rule"] == "prose" == report["settings"]["rule"]
    # scoring under another rule than the policy learnt is allowed, and said
    args = ["eval", "--checkpoint", str(run), "--task", "sorting", "--episodes", "1", "--max-steps", "2"]
    assert main([*args, "--rule", "formula", "--json", "--no-progress"]) == 0
    captured = capsys.readouterr()
    assert "trained on data collected under 'prose'" in captured.err
    assert json.loads(captured.out)["rule"] == "formula"


def tiny_demo(tmp_path, **changes) -> DemoConfig:
    """A demo of one or two configurations, two steps and a tiny model: minutes become seconds."""
    values = dict(
        out=str(tmp_path / "demo"),
        configs=("cube-green-2",),
        episodes_per_config=1,
        steps=2,
        batch_size=4,
        eval=EvalConfig(episodes=1, max_steps=15, video_episodes=1),
        train_eval_episodes=2,
        progress=False,
        policy=dict(TINY_POLICY),
    )
    return DemoConfig(**{**values, **changes})


def test_demo_job_writes_its_report(tmp_path):
    cfg = tiny_demo(tmp_path, episodes_per_config=2)  # two episodes: where each policy looks can be measured
    summary = run_demo(cfg)
    saved = json.loads((tmp_path / "demo" / "report" / "summary.json").read_text())
    assert saved["methods"].keys() == {"act", "conceptact"}
    assert saved["rule"] == saved["config"]["rule"] == "prose"  # the resolved default, never null
    assert LeRobotDataset(tmp_path / "demo" / "dataset").concepts.source == {"task": "sorting", "rule": "prose"}
    for method, result in saved["methods"].items():
        assert {"mean_score", "success_rate", "grasp_rate", "episodes", "per_object"} <= set(result)
        assert list(result["per_object"]) == ["red cube"] and result["per_object"]["red cube"]["held_out"]
        assert bool(result["concept_accuracy"]) == (method == "conceptact")
        for part in ("all", "first"):  # on the training data: images or state swapped between the two episodes
            assert set(result["reach"][part]) == {"images", "state", "spread"} and result["reach"][part]["spread"] > 0
        run_config = json.loads((tmp_path / "demo" / "runs" / method / "config.json").read_text())
        assert run_config["train"]["eval"]["rule"] == "prose"
        assert json.loads((tmp_path / "demo" / "report" / f"eval_{method}.json").read_text())["rule"] == "prose"
        assert result["episodes"] == 1 and 0 <= result["mean_score"] <= 3
        in_dist = result["train_configs"]  # the same policy on training configurations, for comparison
        assert in_dist["episodes"] == 2 and {"mean_score", "success_rate", "grasp_rate"} <= set(in_dist)
        train_eval = json.loads((tmp_path / "demo" / "report" / f"eval_{method}_train_configs.json").read_text())
        assert {e["config_id"] for e in train_eval["episodes"]} <= {
            c.id for c in get_task("sorting").configurations_for("train")
        }
        videos = list((tmp_path / "demo" / "report" / "videos" / method).glob("*.mp4"))
        assert len(videos) == 1
        with av.open(str(videos[0])) as container:
            assert sum(1 for _ in container.decode(video=0)) == 16  # 15 steps + the initial frame
    assert saved["wall_time_s"] == summary["wall_time_s"] > 0
    table = format_table(summary)
    assert "held-out configurations" in table and "training configurations" in table
    assert (tmp_path / "demo" / "report" / "training_curves.png").stat().st_size > 10_000
    assert (tmp_path / "demo" / "report" / "concept_curves.png").stat().st_size > 10_000
    assert "red cube *" in table and "first-query concept accuracy" in table
    md = (tmp_path / "demo" / "report" / "summary.md").read_text()
    assert table in md and "'Every draw'" in md and md.startswith("# conceptact demo: sorting, rule prose, seed 0")
    assert "Where each policy looks" in md and "where it looks, first frame" in table
    assert "No expected range: these settings differ" in md  # a toy run: no draws were measured there
    assert main(["report", str(tmp_path / "demo")]) == 0  # a demo's output: its summary, not a sweep's error
    # A second run reuses the complete dataset instead of collecting again.
    again = run_demo(cfg)
    assert again["methods"].keys() == {"act", "conceptact"}


def test_ordering_demo_at_a_toy_size(tmp_path):
    """`conceptact demo --task ordering`: two training configurations, a few steps, the per-position report."""
    cfg = tiny_demo(
        tmp_path,
        task="ordering",
        configs=("s01-123", "s01-231"),
        eval=EvalConfig(episodes=1, max_steps=10, video_episodes=0),
        train_eval_episodes=1,
    )
    summary = run_demo(cfg)
    assert summary["task"] == "ordering" and summary["rule"] == "default"
    first_held_out = get_task("ordering").configurations_for("eval")[0]
    for method, result in summary["methods"].items():
        assert result["max_score"] == 6 and result["episodes"] == 1
        assert set(result["position_rates"]) == {"bottom", "middle", "top", "first_pick"}
        assert list(result["per_object"]) == [first_held_out.id.split("-")[0]]
        assert bool(result["concept_accuracy"]) == (method == "conceptact")
        assert "ordering" in result["concept_accuracy"] or method == "act"
    table = format_table(summary)
    assert "b0%" in table or "b100%" in table


def test_each_task_has_its_demo_steps_and_demonstrations_and_an_explicit_count_wins():
    from conceptact.experiments.demo import DEMO_EPISODES_PER_CONFIG, DEMO_STEPS, DemoConfig

    assert DemoConfig().steps == DEMO_STEPS["sorting"] == 5900
    assert DemoConfig(task="ordering").steps == DEMO_STEPS["ordering"] > 5900
    assert DemoConfig(task="ordering", steps=7).steps == 7
    assert DemoConfig().episodes_per_config == DEMO_EPISODES_PER_CONFIG["sorting"] == 3
    assert DemoConfig(task="ordering").episodes_per_config == DEMO_EPISODES_PER_CONFIG["ordering"] == 2
    assert DemoConfig(episodes_per_config=1).episodes_per_config == 1
