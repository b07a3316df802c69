"""Hydra sweep syntax -> Optuna distributions, and the errors a bad entry gives."""

from __future__ import annotations

import pytest
from hydra.core.override_parser.overrides_parser import OverridesParser
from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution

from bayesdrive.search.space import SearchSpaceError, override, parse

PARSER = OverridesParser.create()


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("interval(0.5, 0.99)", FloatDistribution(0.5, 0.99)),
        ("tag(log, interval(1e-4, 1e-1))", FloatDistribution(1e-4, 1e-1, log=True)),
        ("int(interval(8, 64))", IntDistribution(8, 64)),
        ("tag(log, int(interval(8, 64)))", IntDistribution(8, 64, log=True)),
        ("range(1, 9, 2)", IntDistribution(1, 7, step=2)),
        ("range(0.5, 1.0, 0.25)", FloatDistribution(0.5, 0.75, step=0.25)),
        ("choice(16, 32, 64)", CategoricalDistribution([16, 32, 64])),
        ("spatial,element", CategoricalDistribution(["spatial", "element"])),
    ],
)
def test_sweep_syntax_maps_to_distribution(text: str, expected: object) -> None:
    assert parse({"x": text}, [], PARSER).distributions == {"x": expected}


def test_fixed_values_pass_through_and_command_line_wins() -> None:
    space = parse(
        {"lr": "interval(0.1, 1)", "trainer.max_epochs": "3"}, ["lr=choice(0.1, 0.2)", "seed=4"], PARSER
    )
    assert space.distributions == {"lr": CategoricalDistribution([0.1, 0.2])}
    assert space.fixed == ["trainer.max_epochs=3", "seed=4"]


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("intervl(0.1, 1)", "Unknown function 'intervl'"),
        ("interval(0.1)", "missing a required argument"),
        ("interval(1.0, 0.1)", "low <= high"),
        ("tag(log, interval(0, 1))", "low > 0"),
        ("shuffle(1, 2)", "shuffle"),
        ("choice([1, 2], [3])", "choices must be"),
    ],
)
def test_bad_entry_names_key_and_text(text: str, reason: str) -> None:
    with pytest.raises(SearchSpaceError) as err:
        parse({"model.optimizer.lr": text}, [], PARSER)
    message = str(err.value)
    assert f"model.optimizer.lr={text}" in message and reason in message and "\n" not in message


def test_grid_from_choices_and_ranges_only() -> None:
    space = parse({"a": "choice(x, y)", "b": "range(1, 4)"}, [], PARSER)
    assert space.grid() == {"a": ["x", "y"], "b": [1, 2, 3]}
    with pytest.raises(SearchSpaceError, match="'c': a grid needs"):
        parse({"c": "interval(0, 1)"}, [], PARSER).grid()


@pytest.mark.parametrize(
    "value", ["spatial", "b c", "true", "it's", "sqlite:////tmp/a b.db", 0.1, 3, True, None]
)
def test_override_round_trips_through_hydra_grammar(value: object) -> None:
    assert PARSER.parse_override(override("key", value)).value() == value
