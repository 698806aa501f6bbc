import pytest

from conceptact.evaluation import EvalConfig, evaluate_policy
from conceptact.sim import get_task
from tests.evaluation.conftest import tiny_policy


def test_in_memory_policy_round_robin_and_state_restored():
    """What the trainer calls: an in-memory policy in train mode comes back in train mode, same config."""
    policy = tiny_policy("act")
    policy.train()
    config = policy.config
    configs = ["cube-red-1", "rectangle-yellow-3"]
    cfg = EvalConfig(task="sorting", episodes=3, seed=7, max_steps=3, configs=configs, n_action_steps=2)
    result = evaluate_policy(policy, cfg, progress=False)
    assert policy.training and policy.config is config
    assert [e.config_id for e in result.episodes] == ["cube-red-1", "rectangle-yellow-3", "cube-red-1"]
    assert [e.seed for e in result.episodes] == [7, 8, 9]
    assert all(e.steps == 3 and e.max_score == 3 and not e.grasped for e in result.episodes)
    assert all(e.concepts == {} for e in result.episodes)  # plain ACT has no concepts
    assert result.settings["n_action_steps"] == 2 and result.settings["max_steps"] == 3


def test_concept_predictions_and_truth():
    policy = tiny_policy("conceptact")
    result = evaluate_policy(policy, EvalConfig(task="sorting", episodes=1, max_steps=2), progress=False)
    (episode,) = result.episodes
    schema = get_task("sorting").concept_schema
    assert set(episode.concepts) == set(schema.names)
    shape = episode.concepts["shape"]
    assert len(shape.probs) == 3 and abs(sum(shape.probs) - 1) < 1e-4
    assert shape.value in schema["shape"].values and shape.true == "cube"  # first eval config: cube-red-1
    assert set(result.concept_accuracy()) == set(schema.names)


def test_invalid_arguments():
    policy = tiny_policy("act")
    with pytest.raises(ValueError, match="either n_action_steps or temporal_ensemble"):
        EvalConfig(task="sorting", n_action_steps=1, temporal_ensemble=0.01)
    with pytest.raises(ValueError, match="n_action_steps=9 exceeds chunk_size=5"):
        evaluate_policy(policy, EvalConfig(task="sorting", episodes=1, max_steps=1, n_action_steps=9), progress=False)
    assert policy.config.n_action_steps == 5
    with pytest.raises(ValueError, match=r"EvalConfig.episodes=0: expected a whole number ≥ 1"):
        EvalConfig(task="sorting", episodes=0)
    with pytest.raises(ValueError, match=r"EvalConfig.task='sortng': expected one of \['sorting', 'ordering'\]"):
        EvalConfig(task="sortng")
    with pytest.raises(ValueError, match="EvalConfig.task is unset"):
        evaluate_policy(policy, EvalConfig(), progress=False)


def test_ordering_with_heads_policy():
    policy = tiny_policy("conceptact-heads", task="ordering")
    result = evaluate_policy(policy, EvalConfig(task="ordering", episodes=1, max_steps=2), progress=False)
    (episode,) = result.episodes
    assert episode.max_score == 6 and result.max_score == 6
    schema = get_task("ordering").concept_schema
    assert set(episode.concepts) == set(schema.names)
    assert all(p.true is not None for p in episode.concepts.values())


def _closing(config: str = "cube-green-3", pan_deg: float = 0.0, roll_deg: float = 0.0):
    """The scripted demonstration with its shoulder pan and wrist roll offset: the monitor at its first close."""
    import numpy as np

    from conceptact.evaluation.episode import ClosingMonitor
    from conceptact.sim import ScriptedDemonstrator, make_env

    env = make_env("sorting", cameras=(), terminate_on_success=False)
    try:
        env.reset(seed=0, options={"config": config})
        demo = ScriptedDemonstrator(env, rng=np.random.default_rng(0))
        demo.reset()
        monitor = ClosingMonitor(env)
        while not demo.done and monitor.error_mm is None:
            action = demo.act() + np.array([pan_deg, 0, 0, 0, roll_deg, 0], dtype=np.float32)
            monitor.update(action)
            env.step(action)
        return monitor
    finally:
        env.close()


def test_closing_error_measures_where_the_hand_closes():
    right = _closing()
    assert right.error_mm < 5.0 and abs(right.height_mm) < 8.0  # on the cube's centre (±2 mm jitter)
    assert _closing(pan_deg=6.0).error_mm > 15.0  # 6° of shoulder pan at 20 cm reach: ≈ 2 cm off, a pushed cube


def test_closing_yaw_error_says_whether_the_fingers_meet_the_grip_axes():
    """A rectangle is gripped across its short side only: rolled 90°, the fingers face its long side; a cube
    rolled 90° offers its other face pair, as good as the first.
    """
    assert _closing("rectangle-blue-2").yaw_error_deg < 8.0
    assert _closing("rectangle-blue-2", roll_deg=90.0).yaw_error_deg > 80.0
    assert _closing("rectangle-blue-2", roll_deg=30.0).yaw_error_deg == pytest.approx(30.0, abs=8.0)
    assert _closing("cube-green-3", roll_deg=90.0).yaw_error_deg < 8.0


def test_episode_without_closing_has_no_closing_error():
    policy = tiny_policy("act")
    result = evaluate_policy(policy, EvalConfig(task="sorting", episodes=1, max_steps=2), progress=False)
    assert result.episodes[0].closing_error_mm is None and result.median_closing_error_mm is None
    assert result.summary()["median_closing_error_mm"] is None


def test_lockstep_episodes_match_one_at_a_time_and_rows_follow_their_episode():
    """Batched rollouts: same configurations, seeds and order as batch 1, the same first-query concepts (to
    float32 rounding: the observations are the same, the batch only sums in another order), and videos or
    not per episode as asked.
    """
    import torch

    policy = tiny_policy("conceptact")
    configs = ["cube-red-1", "rectangle-yellow-3", "cube-red-4"]
    base = EvalConfig(task="sorting", episodes=5, seed=3, max_steps=4, configs=configs)
    one = evaluate_policy(policy, base, progress=False)
    three = evaluate_policy(policy, base.replace(batch=3), progress=False)
    assert three.settings["batch"] == 3 and one.settings["batch"] == 1
    for a, b in zip(one.episodes, three.episodes, strict=True):
        assert (a.episode, a.config_id, a.seed, a.steps) == (b.episode, b.config_id, b.seed, b.steps)
        for name, pred in a.first_concepts.items():
            torch.testing.assert_close(torch.tensor(pred.probs), torch.tensor(b.first_concepts[name].probs))
    # the first queries differ between configurations, so a row mixed up with another episode would show
    assert one.episodes[0].first_concepts["location"].probs != one.episodes[1].first_concepts["location"].probs


def test_a_lockstep_episode_that_ends_first_leaves_the_others_as_they_were():
    """Episodes of 3 and 6 steps in one wave: the long one's last query equals its solo rollout's."""
    import torch

    from conceptact.evaluation.episode import EpisodeRun, run_lockstep
    from conceptact.sim.env import make_env

    policy = tiny_policy("conceptact", temporal_ensemble_coeff=0.01, n_action_steps=1)
    task = get_task("sorting")
    envs = [make_env(task, image_size=tuple(policy.config.image_size), max_episode_steps=s) for s in (3, 6)]
    try:
        config = task.configuration("cube-green-2")
        runs = [EpisodeRun(policy, env, config, seed=5, episode=i) for i, env in enumerate(envs)]
        short, long = run_lockstep(policy, runs)
        assert (short.episode, short.steps, long.episode, long.steps) == (0, 3, 1, 6)
        (solo,) = run_lockstep(policy, [EpisodeRun(policy, envs[1], config, seed=5, episode=1)])
    finally:
        for env in envs:
            env.close()
    assert solo.steps == 6
    for name, pred in solo.concepts.items():
        torch.testing.assert_close(torch.tensor(pred.probs), torch.tensor(long.concepts[name].probs))
    assert long.closing_error_mm == solo.closing_error_mm


def test_ensembler_rows_kept_go_on_as_if_alone():
    import torch

    from conceptact.policies.common.ensembler import TemporalEnsembler

    chunks = torch.randn(5, 3, 4, 2)  # 5 steps of (B=3, T=4, A=2) chunks
    both, alone = TemporalEnsembler(0.1, 4), TemporalEnsembler(0.1, 4)
    for t in range(5):
        if t == 2:
            both.select_rows(torch.tensor([2]))
        out = both.update(chunks[t] if t < 2 else chunks[t][[2]])
        torch.testing.assert_close(out[-1], alone.update(chunks[t][[2]])[0])
