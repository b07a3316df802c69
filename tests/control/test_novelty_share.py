"""The novelty share rule: hand over where the frame's novelty p-value is at most delta (closed loop)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from closed_loop_kit import make_episode

from bayesdrive.control.blend import NoveltyShare
from bayesdrive.control.perception import OraclePerception
from bayesdrive.control.plots import _rule_curves
from bayesdrive.control.tradeoff import write_tradeoff
from bayesdrive.errors import ConfigError
from conftest import write_episode_record


class DarkFramesAreNovel(OraclePerception):
    """The oracle, with a novelty p-value of 0.01 for a dark frame (night) and 0.5 otherwise."""

    def novelty(self, frames: np.ndarray, score: str) -> np.ndarray:
        assert score == "gmm"
        return np.where(np.asarray(frames, dtype=np.float64).mean(axis=(1, 2, 3)) < 60, 0.01, 0.5)


def test_the_share_is_one_exactly_where_p_is_at_most_delta() -> None:
    rule = NoveltyShare(delta=0.05, score="gmm")
    np.testing.assert_array_equal(rule.share([0.01, 0.05, 0.06, 1.0]), [1.0, 1.0, 0.0, 0.0])
    u, s = rule.blend([0.1, 0.1], [0.3, 0.3], [0.01, 0.9])
    np.testing.assert_allclose(u, [0.3, 0.1]) and np.testing.assert_array_equal(s, [1, 0])
    assert NoveltyShare(0.0, "gmm").policy == "network" and rule.kappa is None
    with pytest.raises(ConfigError, match="control.delta must be in"):
        NoveltyShare(1.0, "gmm")


def test_the_closed_loop_hands_over_at_night_and_not_by_day() -> None:
    episode = make_episode(perception=DarkFramesAreNovel(var={"clear": 0.0}), steps=60)
    episode.rule = NoveltyShare(delta=0.05, score="gmm")
    episode.schedule = type(episode.schedule)(((0.0, "clear"), (1.5, "night")))
    trace, _ = episode.run(seed=0)
    night = trace["condition"] == "night"
    assert night.any() and (~night).any()
    np.testing.assert_array_equal(trace["share"], (trace["novelty_p"] <= 0.05).astype(float))
    assert trace["share"][night].mean() == 1.0 and trace["share"][~night].mean() == 0.0


def test_the_oracle_has_no_novelty() -> None:
    with pytest.raises(ConfigError, match="control.share=novelty needs a network"):
        OraclePerception().novelty(np.zeros((1, 2, 2, 3)), "gmm")


def test_the_tradeoff_keeps_the_novelty_rule_apart(tmp_path) -> None:
    variance = {"share": "variance", "tolerance": None, "level": None}

    def novelty(delta: float) -> dict:
        return {
            "share": "novelty",
            "kappa": None,
            "tolerance": None,
            "level": None,
            "delta": delta,
            "score": "gmm",
        }

    jobs = [
        ("network", variance | {"kappa": 0.0}, 0, 0.0),
        ("shared", variance | {"kappa": 1.0}, 0, 0.5),
        ("shared", novelty(0.1), 0, 0.3),
        ("shared", novelty(0.01), 0, 0.2),
        ("shared", novelty(0.01), 1, 0.4),
        ("human", variance | {"kappa": math.inf}, 0, 1.0),
    ]
    for job, (policy, rule, seed, share) in enumerate(jobs):
        write_episode_record(tmp_path, job, policy, rule, seed, share)
    rows = write_tradeoff(tmp_path)
    assert [(r["policy"], r["share"], r["kappa"], r["delta"]) for r in rows] == [
        ("network", "", 0.0, None),
        ("shared", "variance", 1.0, None),
        ("human", "", math.inf, None),
        ("shared", "novelty", None, 0.01),
        ("shared", "novelty", None, 0.1),
    ]
    assert rows[3]["seeds"] == 2 and rows[3]["mean_share"] == pytest.approx(0.3) and rows[3]["score"] == "gmm"
    curves = _rule_curves([r for r in rows if r["policy"] == "shared"])
    assert {knob: len(line) for (_, knob), line in curves.items()} == {"kappa": 1, "delta": 2}


def test_either_hands_over_where_one_of_its_rules_does() -> None:
    from bayesdrive.control.blend import ConformalShare, EitherShare

    rule = EitherShare(NoveltyShare(0.05, "gmm"), ConformalShare(0.01, 0.95))
    p, half_width = np.array([0.01, 0.5, 0.5, 0.01]), np.array([0.001, 0.02, 0.001, 0.02])
    np.testing.assert_array_equal(rule.share((p, half_width)), [1, 1, 0, 1])
    reading = rule.reading({"var": np.zeros(4), "half_width": half_width, "novelty_p": p})
    u, s = rule.blend(np.zeros(4), np.ones(4), reading)
    np.testing.assert_array_equal(u, s) and np.testing.assert_array_equal(s, [1, 1, 0, 1])
    assert rule.policy == "shared" and rule.kappa is None and rule.score == "gmm"
    assert EitherShare(NoveltyShare(0.0, "gmm"), ConformalShare(math.inf, 0.95)).policy == "network"
    episode = make_episode(perception=DarkFramesAreNovel(var={"clear": 0.0}), steps=2)
    with pytest.raises(ConfigError, match="^control.share=either needs conformal intervals"):
        type(episode)(**{**episode.__dict__, "rule": rule})
