"""One sampler per trial, seeded by the trial number: fixed-seed searches resume without replaying."""

from __future__ import annotations

import optuna
from omegaconf import OmegaConf

from bayesdrive.search.space import SearchSpace
from bayesdrive.search.sweep import OptunaSearch

SPACE = SearchSpace({"lr": optuna.distributions.FloatDistribution(1e-4, 1e-1, log=True)})


def _proposal(search: OptunaSearch, number: int) -> float:
    study = optuna.create_study(sampler=search._sampler(number, SPACE))
    return study.ask(SPACE.distributions).params["lr"]


def _search(seed: int | None) -> OptunaSearch:
    settings = OmegaConf.create(
        {"storage": "sqlite:///x.db", "direction": "minimize", "directions": None, "n_trials": 10,
         "sampler": {"_target_": "optuna.samplers.RandomSampler", "seed": seed}}
    )  # fmt: skip
    return OptunaSearch(settings, sweeper=None)


def test_same_seed_and_number_give_the_same_proposal_other_numbers_differ() -> None:
    first, again = _search(0), _search(0)
    proposals = [_proposal(first, n) for n in range(5)]
    assert proposals == [_proposal(again, n) for n in range(5)]  # a resumed run proposes what it would have
    assert len(set(proposals)) == 5  # trial 3 of a resumed run is not trial 0 of the first run again
    assert [_proposal(_search(1), n) for n in range(5)] != proposals


def test_grid_sampler_gets_its_space_from_the_params() -> None:
    search = _search(0)
    search.s.sampler = OmegaConf.create({"_target_": "optuna.samplers.GridSampler", "seed": 0})
    grid = SearchSpace({"bs": optuna.distributions.CategoricalDistribution([16, 32, 64])})
    study = optuna.create_study(sampler=search._sampler(0, grid))
    assert sorted(study.ask(grid.distributions).params["bs"] for _ in range(3)) == [16, 32, 64]
    assert search.target(grid) == 3
