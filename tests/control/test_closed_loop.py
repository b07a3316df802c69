import math

import numpy as np
import pytest
import torch
from closed_loop_kit import broken, make_episode, max_offset

from bayesdrive.control import SimulatedHuman
from bayesdrive.control.perception import NetworkPerception, OraclePerception
from bayesdrive.models import SteeringModule, SteeringNet


def test_perfect_perception_alone_stays_in_lane():
    trace, _ = make_episode(kappa=0.0).run(seed=0)
    assert len(trace["e"]) == 80
    assert np.all(trace["share"] == 0.0)
    assert max_offset(trace) < 0.1
    assert trace["end_s"] == pytest.approx(80 * 0.05 * 15.0, rel=0.01)


def test_expert_alone_stays_in_lane():
    trace, _ = make_episode(kappa=math.inf, human=SimulatedHuman()).run(seed=0)
    assert np.all(trace["share"] == 1.0)
    assert max_offset(trace) < 0.1


def test_broken_network_leaves_the_lane_alone():
    trace, _ = make_episode(kappa=0.0, perception=broken()).run(seed=0)
    assert max_offset(trace) > 1.0


def test_broken_network_with_large_kappa_hands_over():
    trace, _ = make_episode(kappa=1.0, perception=broken(), human=SimulatedHuman(noise_std=0.001)).run(seed=0)
    assert np.all(trace["share"] > 0.99)
    assert max_offset(trace) < 0.5


def test_night_switch_hands_over_mid_episode():
    oracle = OraclePerception(var={"clear": 1e-6, "night": 4e-4})
    trace, frames = make_episode(kappa=1.0, perception=oracle, conditions=[[0, "clear"], [2.0, "night"]]).run(
        seed=0, keep_every=10
    )
    day, night = trace["t"] < 2.0, trace["t"] >= 2.0
    assert trace["share"][day].max() < 0.01
    assert trace["share"][night].min() > 0.99
    assert len(frames) == 8
    assert frames[-1].mean() < 0.5 * frames[0].mean()  # the night frames are dark


def _network() -> NetworkPerception:
    torch.manual_seed(0)
    module = SteeringModule(
        SteeringNet(dropout_kind="spatial"),
        optimizer=torch.optim.SGD,
        mc={"samples": 3},
        dropout_warmup_steps=0,
        channels_last=False,
    )
    module.set_label_statistics(0.0, 0.02)
    return NetworkPerception(module.predictor, samples=3)


def test_same_seed_same_episode_with_mc_dropout():
    run = lambda seed: make_episode(kappa=3.0, perception=_network(), steps=6, size=(66, 200)).run(seed)[0]  # noqa: E731
    a, b, c = run(0), run(0), run(1)
    for key in ("e", "mean", "var", "share", "u"):
        np.testing.assert_array_equal(a[key], b[key])
    assert np.all(a["var"] > 0)  # MC dropout really samples
    assert not np.array_equal(a["var"], c["var"])


@pytest.mark.parametrize("color", ["rgb", "yuv"])
def test_network_input_matches_the_training_pipeline(color):
    from bayesdrive.control.perception import to_tensor
    from bayesdrive.data import FrameDataset, FrameSet

    frames = np.random.default_rng(0).integers(0, 256, size=(3, 66, 200, 3), dtype=np.uint8)
    fs = FrameSet(
        images=frames,
        labels=np.zeros(3),
        split=np.array(["test"] * 3),
        drive=np.zeros(3),
        time_s=np.arange(3.0),
    )
    ds = FrameDataset(fs, np.arange(3), None, 0, color)
    expected = torch.stack([ds[i][0] for i in range(3)])
    torch.testing.assert_close(to_tensor(frames, color), expected)
