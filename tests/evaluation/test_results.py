from conceptact.evaluation import ConceptPrediction, EpisodeResult, EvalResult


def _episode(i, config_id, score, grasped, concepts=None):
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
    )


def test_aggregates_hand_computed():
    shape = ConceptPrediction(probs=[0.7, 0.2, 0.1], value="cube", confidence=0.7, true="cube")
    wrong = ConceptPrediction(probs=[0.1, 0.8, 0.1], value="rectangle", confidence=0.8, true="cube")
    result = EvalResult(
        task="sorting",
        split="eval",
        settings={"seed": 0},
        episodes=[
            _episode(0, "a", 3, True, {"shape": shape}),
            _episode(1, "b", 0, False, {"shape": wrong}),
            _episode(2, "a", 1, True, {"shape": shape}),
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
    assert result.concept_accuracy() == {"shape": 2 / 3}
    assert result.summary()["episodes"] == 3
    d = result.to_dict()
    assert d["n_episodes"] == 3 and len(d["episodes"]) == 3
    assert d["episodes"][1]["concepts"]["shape"]["correct"] is False
    assert d["episodes"][0]["normalized_score"] == 1.0
    table = result.format_table()
    assert "mean" in table and "1.33 / 3" in table and "shape 67%" in table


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
