from types import SimpleNamespace

import pytest
import torch

from conceptact.concepts import ConceptClass, ConceptSchema
from conceptact.evaluation import ConceptPrediction, EpisodeResult, EvalResult
from conceptact.evaluation.episode import ConceptTracker
from conceptact.evaluation.results import areas_in_order


def _episode(i, config_id, score, grasped, concepts=None, first=None, **extra):
    return EpisodeResult(
        episode=i,
        config_id=config_id,
        seed=i,
        score=score,
        max_score=3,
        steps=10,
        success=score == 3,
        grasped=grasped,
        concepts=concepts or {},
        first_concepts=first or {},
        **extra,
    )


CUBE = ConceptPrediction(probs=[0.7, 0.2, 0.1], value="cube", confidence=0.7, true="cube")
NOT_CUBE = ConceptPrediction(probs=[0.1, 0.8, 0.1], value="rectangle", confidence=0.8, true="cube")


def test_aggregates_hand_computed():
    result = EvalResult(
        task="sorting",
        split="eval",
        settings={"seed": 0, "rule": "prose"},
        episodes=[
            _episode(0, "a", 3, True, {"shape": NOT_CUBE}, {"shape": CUBE}),
            _episode(1, "b", 0, False, {"shape": NOT_CUBE}, {"shape": NOT_CUBE}),
            _episode(2, "a", 1, True, {"shape": CUBE}, {"shape": CUBE}),
        ],
    )
    assert result.mean_score == 4 / 3
    assert result.mean_normalized_score == (1 + 0 + 1 / 3) / 3
    assert result.success_rate == 1 / 3
    assert result.grasp_rate == 2 / 3
    assert result.per_config() == {
        "a": {"episodes": 2, "mean_score": 2.0, "success_rate": 0.5},
        "b": {"episodes": 1, "mean_score": 0.0, "success_rate": 0.0},
    }
    assert result.concept_accuracy() == {"shape": 2 / 3}  # the first query's, where the annotator looked
    assert result.concept_accuracy("last") == {"shape": 1 / 3}
    assert result.summary()["episodes"] == 3
    d = result.to_dict()
    assert d["n_episodes"] == 3 and len(d["episodes"]) == 3 and d["rule"] == "prose"
    assert d["concept_accuracy"] == {"shape": 2 / 3} and d["concept_accuracy_at"] == "first_query"
    assert d["concept_accuracy_last_query"] == {"shape": 1 / 3}
    assert d["episodes"][1]["concepts"]["shape"]["correct"] is False
    assert d["episodes"][0]["first_concepts"]["shape"]["correct"] is True
    assert d["episodes"][0]["normalized_score"] == 1.0
    table = result.format_table()
    assert "mean" in table and "1.33 / 3" in table and "first query: shape 67%" in table


def test_per_object_table_hand_made():
    red = ConceptPrediction(probs=[0.9, 0.1], value="red", confidence=0.9, true="red")
    green = ConceptPrediction(probs=[0.2, 0.8], value="green", confidence=0.8, true="red")
    result = EvalResult(
        task="sorting",
        split="eval",
        settings={},
        episodes=[
            _episode(
                0,
                "cube-red-1",
                3,
                True,
                first={"color": red},
                object_type="red cube",
                held_out=True,
                outcome={"area": "A"},
            ),
            _episode(
                1,
                "cube-red-2",
                2,
                True,
                first={"color": green},
                object_type="red cube",
                held_out=True,
                outcome={"area": "B"},
            ),
            _episode(
                2,
                "cube-red-3",
                1,
                True,
                first={"color": red},
                object_type="red cube",
                held_out=True,
                outcome={"area": None},
            ),
            _episode(
                3, "cube-green-1", 0, False, first={"color": green}, object_type="green cube", outcome={"area": None}
            ),
        ],
    )
    rows = result.per_object()
    assert list(rows) == ["red cube", "green cube"]
    cube = rows["red cube"]
    assert cube["held_out"] and cube["episodes"] == 3
    assert cube["grasp_rate"] == 1.0 and cube["placed_rate"] == 2 / 3 and cube["success_rate"] == 1 / 3
    assert list(cube["areas"].items()) == [("A", 1), ("B", 1), ("None", 1)]
    assert cube["first_query"] == {"color": {"red": 2, "green": 1}}
    assert cube["first_query_accuracy"] == {"color": 2 / 3} and cube["truth"] == {"color": "red"}
    assert not rows["green cube"]["held_out"] and rows["green cube"]["grasp_rate"] == 0.0
    table = result.format_table()
    assert "red cube *" in table and "A:1, B:1" in table and "color red:2 green:1" in table


SCHEMA = ConceptSchema((ConceptClass("shape", ("cube", "rectangle", "cylinder")),))


def _believing(value_index: int) -> dict:
    probs = torch.full((1, 3), 0.1)
    probs[0, value_index] = 0.8
    return {"shape": probs}


def test_tracker_first_query_and_curve_on_a_hand_made_episode():
    """20 steps: right for the first 10, then wrong (the object has left its location): the first query
    says cube, and the curve is 1 over the first half, 0 over the second.
    """
    policy = SimpleNamespace(config=SimpleNamespace(schema=SCHEMA), last_concepts=None)
    tracker = ConceptTracker(policy, {"shape": "cube"})
    for t in range(20):
        policy.last_concepts = _believing(0 if t < 10 else 2)
        tracker.update()
    assert tracker.first["shape"].value == "cube" and tracker.first["shape"].correct
    assert tracker.first["shape"].confidence == pytest.approx(0.8)
    assert tracker.curve() == {"shape": [1.0] * 5 + [0.0] * 5}
    # a 5-step episode fills every other tenth; means over episodes skip the empty bins
    short = ConceptTracker(policy, {"shape": "cube"})
    for _ in range(5):
        policy.last_concepts = _believing(0)
        short.update()
    assert short.curve() == {"shape": [1.0, None] * 5}
    episodes = [
        _episode(0, "a", 3, True, concept_curve=tracker.curve()),
        _episode(1, "a", 3, True, concept_curve=short.curve()),
    ]
    curve = EvalResult("sorting", "eval", {}, episodes).concept_curve()
    assert curve["fractions"] == pytest.approx([0.05 + 0.1 * b for b in range(10)])
    assert curve["shape"] == [1.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.5, 0.0, 0.5, 0.0]


def test_tracker_ignores_policies_without_concepts():
    policy = SimpleNamespace(config=SimpleNamespace(), last_concepts=None)
    tracker = ConceptTracker(policy, {"shape": "cube"})
    tracker.update()
    assert tracker.first == {} and tracker.curve() == {}
    assert EvalResult("sorting", "eval", {}, [_episode(0, "a", 0, False)]).concept_curve() == {}


def test_empty_result_is_all_zero():
    result = EvalResult(task="sorting", split="eval", settings={}, episodes=[])
    assert result.summary() == {
        "mean_score": 0.0,
        "max_score": 0,
        "mean_normalized_score": 0.0,
        "success_rate": 0.0,
        "grasp_rate": 0.0,
        "episodes": 0,
        "median_closing_error_mm": None,
        "median_closing_height_mm": None,
    }


def test_position_rates_and_first_pick_from_ordering_outcomes():
    def outcome(bottom, middle, top, first):
        flags = {"bottom": bottom, "middle": middle, "top": top}
        positions = {k: {"zone": "1", "picked": True, "in_area": True, "at_position": v} for k, v in flags.items()}
        return {"positions": positions, "stack": [], "first_pick": "1", "first_pick_correct": first}

    episodes = [
        _episode(0, "s00-123", 6, True, object_type="s00", outcome=outcome(True, True, True, True)),
        _episode(1, "s00-231", 2, True, object_type="s00", outcome=outcome(True, False, False, True)),
        _episode(2, "s01-123", 0, False, object_type="s01", outcome=outcome(False, False, False, False)),
        _episode(3, "s01-312", 4, True, object_type="s01", outcome=outcome(True, True, False, False)),
    ]
    result = EvalResult("ordering", "eval", {}, episodes)
    assert result.position_rates() == {"bottom": 0.75, "middle": 0.5, "top": 0.25, "first_pick": 0.5}
    assert result.to_dict()["position_rates"] == result.position_rates()
    assert result.per_object()["s01"]["position_rates"] == {"bottom": 0.5, "middle": 0.5, "top": 0.0, "first_pick": 0.0}
    sorting = EvalResult("sorting", "eval", {}, [_episode(0, "a", 3, True, outcome={"area": "A"})])
    assert sorting.position_rates() == {}
    record = result.record()  # what the demo and the benchmarks keep
    assert record["position_rates"] == result.position_rates() and record["per_object"] == result.per_object()
    assert record["grasp_rate"] == 0.75 and record["concept_accuracy"] == {}
    assert "position_rates" not in sorting.record() and sorting.record()["mean_score"] == 3


def test_areas_read_in_one_order_whatever_the_episodes_order():
    assert list(areas_in_order({"None": 2, "B": 1, "A": 4})) == ["A", "B", "None"]
