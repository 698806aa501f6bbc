import json

import av
import pytest

from conceptact.cli.main import main
from tests.evaluation.conftest import tiny_policy


def _decoded_frames(path):
    with av.open(str(path)) as container:
        return [f.to_ndarray(format="rgb24") for f in container.decode(container.streams.video[0])]


def test_eval_writes_table_json_and_video(checkpoint, tmp_path, capsys):
    videos = tmp_path / "videos"
    rc = main(
        [
            "eval",
            "--checkpoint",
            str(checkpoint),
            "--task",
            "sorting",
            "--episodes",
            "1",
            "--max-steps",
            "6",
            "--video",
            str(videos),
            "--no-progress",
        ]
    )
    assert rc == 0
    out = capsys.readouterr().out
    assert "cube-red-1" in out and "mean" in out
    report = json.loads((checkpoint / "eval.json").read_text())
    for key in (
        "mean_score",
        "success_rate",
        "grasp_rate",
        "mean_normalized_score",
        "per_config",
        "settings",
        "episodes",
        "concept_accuracy",
    ):
        assert key in report
    (episode,) = report["episodes"]
    assert episode["config_id"] == "cube-red-1" and episode["steps"] == 6 and episode["score"] == 0
    assert set(episode["concepts"]) == {"shape", "color", "location", "target"}
    assert episode["concepts"]["color"]["true"] == "red"
    assert report["settings"]["checkpoint"] == str(checkpoint)
    assert report["settings"]["n_action_steps"] == 5 and report["settings"]["temporal_ensemble_coeff"] is None
    frames = _decoded_frames(episode["video"])
    assert len(frames) == 6 + 1  # every observation the policy acted on, plus the final state
    height, width, _ = frames[0].shape
    assert width == 2 * 64 * 3 and height > 64 * 3  # two cameras side by side, ×3, over the text panel
    assert [p.name for p in videos.iterdir()] == ["episode_000_cube-red-1.mp4"]  # no temporary files left


def test_temporal_ensemble_json_to_stdout(checkpoint, tmp_path, capsys):
    out = tmp_path / "te.json"
    rc = main(
        [
            "eval",
            "--checkpoint",
            str(checkpoint),
            "--task",
            "sorting",
            "--episodes",
            "1",
            "--max-steps",
            "3",
            "--temporal-ensemble",
            "0.01",
            "--json",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    printed = json.loads(capsys.readouterr().out)  # stdout is pure JSON
    assert printed == json.loads(out.read_text())
    assert printed["settings"]["n_action_steps"] == 1 and printed["settings"]["temporal_ensemble_coeff"] == 0.01


def test_execution_flags_are_exclusive(checkpoint, capsys):
    with pytest.raises(SystemExit) as exc:
        main(
            [
                "eval",
                "--checkpoint",
                str(checkpoint),
                "--task",
                "sorting",
                "--temporal-ensemble",
                "0.01",
                "--n-action-steps",
                "1",
            ]
        )
    assert exc.value.code == 2
    assert "not allowed with" in capsys.readouterr().err


@pytest.mark.parametrize(
    "overrides, message",
    [
        (
            {"cameras": ("scene", "top")},
            "policy cameras ['scene', 'top'] do not match the 'sorting' env's cameras ['scene', 'wrist']",
        ),
        ({"state_dim": 7}, "policy state/action size 7/6 does not match the 'sorting' env's 6/6"),
    ],
)
def test_checkpoint_env_mismatch(tmp_path, capsys, overrides, message):
    ckpt = tiny_policy("act", **overrides).save_pretrained(tmp_path / "ckpt")
    rc = main(["eval", "--checkpoint", str(ckpt), "--task", "sorting", "--episodes", "1", "--max-steps", "1"])
    assert rc == 2
    assert message in capsys.readouterr().err
    assert not (ckpt / "eval.json").exists()


def test_missing_and_corrupt_checkpoint(checkpoint, tmp_path, capsys):
    rc = main(["eval", "--checkpoint", str(tmp_path / "nope"), "--task", "sorting"])
    assert rc == 2 and "does not exist" in capsys.readouterr().err
    broken = tmp_path / "broken"
    broken.mkdir()
    for name in ("config.json", "stats.safetensors"):
        (broken / name).write_bytes((checkpoint / name).read_bytes())
    (broken / "model.safetensors").write_bytes((checkpoint / "model.safetensors").read_bytes()[:1000])
    rc = main(["eval", "--checkpoint", str(broken), "--task", "sorting"])
    assert rc == 2 and "model.safetensors: corrupt" in capsys.readouterr().err


def test_batch_flag_steps_episodes_in_lockstep_and_rejects_zero(checkpoint, tmp_path, capsys):
    out = tmp_path / "eval.json"
    base = ["eval", "--checkpoint", str(checkpoint), "--task", "sorting", "--episodes", "3", "--max-steps", "3"]
    assert main([*base, "--batch", "2", "--out", str(out), "--no-progress"]) == 0
    report = json.loads(out.read_text())
    assert report["settings"]["batch"] == 2 and [e["episode"] for e in report["episodes"]] == [0, 1, 2]
    capsys.readouterr()
    assert main([*base, "--batch", "0", "--no-progress"]) == 2
    assert "EvalConfig.batch=0: expected a whole number ≥ 1" in capsys.readouterr().err
