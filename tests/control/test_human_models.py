import numpy as np
import pytest

from bayesdrive.control import LaneFeedback, SimulatedHuman
from bayesdrive.control.metrics import count_runs
from bayesdrive.errors import ConfigError

IDEAL = np.sin(np.linspace(0.0, 20.0, 2000)) * 0.01


def test_expert_gives_the_ideal_command():
    out, lapsing = SimulatedHuman().track(IDEAL, 0.05, seed=0)
    np.testing.assert_array_equal(out, IDEAL)
    assert not lapsing.any()


def test_delayed_driver_lags_by_reaction_time():
    out, _ = SimulatedHuman(reaction_s=0.5).track(IDEAL, 0.05, seed=0)
    np.testing.assert_array_equal(out[10:], IDEAL[:-10])
    np.testing.assert_array_equal(out[:10], IDEAL[0])


def test_noisy_driver_adds_gaussian_noise_of_given_std():
    out, _ = SimulatedHuman(noise_std=0.003).track(IDEAL, 0.05, seed=1)
    residual = out - IDEAL
    assert residual.std() == pytest.approx(0.003, rel=0.1)
    assert abs(residual.mean()) < 3 * 0.003 / np.sqrt(len(IDEAL))


def test_inattentive_driver_holds_the_last_command_during_lapses():
    human = SimulatedHuman(lapse_rate_hz=0.2, lapse_s=1.0)
    out, lapsing = human.track(IDEAL, 0.05, seed=2)
    lapses, _ = count_runs(lapsing)
    assert 4 <= lapses <= 40  # ~0.2 Hz over 100 s
    held = np.flatnonzero(lapsing)
    np.testing.assert_array_equal(out[held], out[held - 1])  # every lapsing step repeats the one before
    np.testing.assert_array_equal(out[~lapsing], IDEAL[~lapsing])


def test_same_seed_same_driver():
    human = SimulatedHuman(noise_std=0.002, lapse_rate_hz=0.3)
    a, _ = human.track(IDEAL, 0.05, seed=5)
    b, _ = human.track(IDEAL, 0.05, seed=5)
    c, _ = human.track(IDEAL, 0.05, seed=6)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_lane_feedback_steers_back_towards_the_centre():
    fb = LaneFeedback(omega_n=1.0, zeta=0.9)
    assert fb.correction(1.0, 0.0, 15.0) == pytest.approx(-1.0 / 225.0)
    assert fb.correction(0.0, 0.1, 15.0) == pytest.approx(-2 * 0.9 / 15.0 * 0.1)


def test_bad_human_value_names_the_key():
    with pytest.raises(ConfigError, match="human.reaction_s"):
        SimulatedHuman(reaction_s=-0.1)
