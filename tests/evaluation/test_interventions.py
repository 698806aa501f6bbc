"""Concept interventions: forcing ConceptACT's concept attention, judging whether an outcome followed, the CLI,
and what the report and training make of intervened evaluations.
"""

import json

import pytest
import torch

from conceptact.cli.main import main
from conceptact.evaluation import EvalConfig
from conceptact.evaluation.interventions import followed
from conceptact.experiments.report.evals import final_evals
from conceptact.policies.common.interventions import InterventionError, parse_interventions
from conceptact.sim import get_task
from conceptact.testing import synthetic_batch
from conceptact.training import TrainConfig
from tests.evaluation.conftest import tiny_policy

TARGET = 3  # `target`'s place in the sorting schema (shape, color, location, target)


def _obs(batch):
    return {k: v for k, v in batch.items() if k.startswith("observation.")}


def one_hot_policy(value: int):
    """ConceptACT whose `target` attention is value ``value``'s one-hot at every token, by its weights: every
    query is one large vector u, value ``value``'s key is u's direction and the others' keys are 0.
    """
    policy = tiny_policy("conceptact").eval()
    cls = policy.model.concept_layer.classes[TARGET]
    dim = cls.q.weight.shape[0]
    u = torch.zeros(dim)
    u[0] = 1e4
    with torch.no_grad():
        cls.q.weight.zero_()
        cls.q.bias.copy_(u)
        cls.k.weight.copy_(torch.eye(dim))
        cls.k.bias.zero_()
        cls.embeddings.zero_()
        cls.embeddings[value, 0] = 1.0
    return policy


def _chunk(policy, obs):
    return policy.predict_chunk(obs)


def test_forcing_the_value_the_policy_already_attends_to_changes_nothing():
    policy = one_hot_policy(value=1)  # B
    obs = _obs(synthetic_batch(policy.config, batch_size=3))
    probs = policy.predict_concepts(obs)["target"]
    assert torch.equal(probs, torch.tensor([[0.0, 1.0]] * 3))  # one-hot by construction
    free = _chunk(policy, obs)
    policy.intervene({"target": "B"})
    torch.testing.assert_close(_chunk(policy, obs), free, rtol=0, atol=1e-6)


def test_forcing_another_value_or_the_uniform_row_changes_the_chunk_and_clearing_restores_it():
    policy = one_hot_policy(value=1)
    obs = _obs(synthetic_batch(policy.config, batch_size=3))
    free = _chunk(policy, obs)
    policy.intervene({"target": "A"})
    assert (_chunk(policy, obs) - free).abs().max() > 1e-3
    assert torch.equal(policy.predict_concepts(obs)["target"], torch.tensor([[1.0, 0.0]] * 3))  # the read-out
    assert policy.interventions == {"target": "A"}
    policy.intervene({"target": "uniform", "color": "red"})
    probs = policy.predict_concepts(obs)
    assert torch.equal(probs["target"], torch.full((3, 2), 0.5))
    assert torch.equal(probs["color"][:, 0], torch.ones(3))
    policy.intervene({"all": "uniform"})
    for name, p in policy.predict_concepts(obs).items():
        torch.testing.assert_close(p, torch.full_like(p, 1.0 / p.shape[1]), msg=name)
    policy.intervene({})
    assert torch.equal(_chunk(policy, obs), free) and policy.interventions == {}


def test_an_intervention_is_never_saved_with_the_policy(tmp_path):
    from conceptact.policies import load_policy

    policy = one_hot_policy(value=1)
    policy.intervene({"target": "A"})
    loaded = load_policy(policy.save_pretrained(tmp_path / "p"))
    assert all(cls.forced is None for cls in loaded.model.concept_layer.classes) and loaded.interventions == {}


@pytest.mark.parametrize(
    ("interventions", "message"),
    [
        ({"colour": "red"}, "no concept class 'colour'; classes: ['shape', 'color', 'location', 'target']"),
        ({"target": "C"}, "'C' is not a value of 'target'; values: ['A', 'B'] or 'uniform'"),
        ({"all": "B"}, "'all' takes only 'uniform'"),
    ],
)
def test_bad_interventions_name_the_class_and_what_it_allows(interventions, message):
    with pytest.raises(InterventionError, match=message.replace("[", r"\[").replace("]", r"\]")):
        tiny_policy("conceptact").intervene(interventions)


@pytest.mark.parametrize("method", ["act", "conceptact-heads", "lav-act"])
def test_methods_without_a_concept_pathway_refuse(method):
    policy = tiny_policy(method)
    policy.intervene({})  # clearing is always fine
    with pytest.raises(InterventionError, match=f"method '{method}' has no concept pathway"):
        policy.intervene({"target": "B"})


def test_parse_interventions():
    assert parse_interventions(["target=B", " color = red "]) == {"target": "B", "color": "red"}
    for bad in (["target"], ["=B"], ["target="], ["target=A", "target=B"]):
        with pytest.raises(InterventionError, match="--intervene"):
            parse_interventions(bad)


def test_followed_on_hand_made_final_states():
    sorting = get_task("sorting", "prose")
    red_cube = next(c for c in sorting.configurations if c.concepts["color"] == "red" and c.concepts["shape"] == "cube")
    assert red_cube.target == "A"
    judge = lambda outcome, iv: followed("sorting", "prose", red_cube, outcome, iv)  # noqa: E731
    assert judge({"area": "B"}, {"target": "B"}) is True
    assert judge({"area": "A"}, {"target": "B"}) is False
    assert judge({"area": None}, {"target": "B"}) is False  # never placed
    assert judge({"area": "B"}, {"color": "yellow"}) is True  # a yellow cube goes to B under prose
    assert judge({"area": "A"}, {"color": "green"}) is False  # a green cube goes to B too
    assert judge({"area": "A"}, {"shape": "rectangle"}) is True  # a red rectangle: A
    assert judge({"area": "A"}, {"location": "5"}) is True  # the rule ignores the location
    assert judge({"area": "A"}, {"color": "yellow", "target": "A"}) is True  # target is what it follows
    assert judge({"area": "A"}, {"color": "uniform"}) is None and judge({"area": "A"}, {"all": "uniform"}) is None
    assert followed("sorting", "formula", red_cube, {"area": "A"}, {"color": "green"}) is True  # formula: A

    ordering = get_task("ordering")
    config = ordering.configurations[0]
    assert followed("ordering", None, config, {"stack": ["2", "3", "1"]}, {"ordering": "231"}) is True
    assert followed("ordering", None, config, {"stack": ["2", "3"]}, {"ordering": "231"}) is False
    assert followed("ordering", None, config, {"stack": ["1", "2", "3"]}, {"object_0_color": "red"}) is None


def _eval(checkpoint, *extra):
    args = ["eval", "--checkpoint", str(checkpoint), "--task", "sorting", "--episodes", "2", "--max-steps", "4"]
    return main([*args, "--no-progress", *extra])


def test_the_cli_records_interventions_beside_the_policy_own_eval(checkpoint, capsys):
    (checkpoint / "eval.json").unlink(missing_ok=True)
    assert _eval(checkpoint, "--intervene", "target=B", "--intervene", "color=uniform") == 0
    out = capsys.readouterr().out
    assert "interventions target=B, color=uniform: followed in 0% of episodes" in out
    assert "first-query read-out below is the intervened one" in out
    path = checkpoint / "eval_target=B_color=uniform.json"
    report = json.loads(path.read_text())
    assert not (checkpoint / "eval.json").exists()  # the policy's own evaluation is not overwritten
    assert report["interventions"] == {"target": "B", "color": "uniform"} == report["settings"]["interventions"]
    assert report["followed_rate"] == 0.0 and "mean_score" in report  # 4 steps: nothing placed, still scored
    assert [e["followed"] for e in report["episodes"]] == [False, False]
    assert all(e["first_concepts"]["target"]["value"] == "B" for e in report["episodes"])
    assert all(e["first_concepts"]["color"]["probs"] == [0.25] * 4 for e in report["episodes"])


@pytest.mark.parametrize(
    ("flag", "message"),
    [
        ("target=C", "values: ['A', 'B'] or 'uniform'"),
        ("size=big", "no concept class 'size'"),
        ("target", "expected CLASS=VALUE"),
    ],
)
def test_the_cli_rejects_bad_interventions_in_one_line(checkpoint, capsys, flag, message):
    assert _eval(checkpoint, "--intervene", flag) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_the_cli_says_a_method_without_concept_pathway_cannot_be_intervened_on(tmp_path, capsys):
    heads = tiny_policy("conceptact-heads").save_pretrained(tmp_path / "heads")
    assert _eval(heads, "--intervene", "target=B") == 2
    assert "method 'conceptact-heads' has no concept pathway into its actions" in capsys.readouterr().err
    assert not any(heads.glob("eval*.json"))


def test_the_report_leaves_out_an_intervened_eval_json_and_training_refuses_interventions(tmp_path):
    run = tmp_path / "runs" / "cell"
    run.mkdir(parents=True)
    (run / "eval.json").write_text(json.dumps({"interventions": {"target": "B"}, "episodes": []}))
    rows = [{"cell": "cell", "task": "sorting", "method": "conceptact", "policy": None, "status": "ok"}]
    (cell,) = final_evals(tmp_path, rows)
    assert cell.result is None and "intervened evaluation (target=B)" in cell.reason
    with pytest.raises(ValueError, match="intervene afterwards with conceptact eval --intervene"):
        TrainConfig(eval=EvalConfig(interventions={"target": "B"}))
    with pytest.raises(ValueError, match="EvalConfig.interventions"):
        EvalConfig(interventions={"target": 1})
