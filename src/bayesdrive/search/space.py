"""Hydra sweep syntax -> Optuna distributions, and back to overrides.

`choice(a,b)` / `a,b` -> categorical; `range(lo,hi[,step])` -> int (or stepped float); `interval(lo,hi)` ->
float; `int(interval(lo,hi))` -> int; `tag(log, ...)` -> log scale. Anything that is not a sweep is a fixed
override passed to every trial.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import ChoiceSweep, IntervalSweep, Override, RangeSweep
from hydra.errors import CompactHydraException
from optuna.distributions import BaseDistribution, CategoricalDistribution, FloatDistribution, IntDistribution
from optuna.trial import Trial


class SearchSpaceError(CompactHydraException, ValueError):
    """A search-space entry Optuna cannot use; the message names the parameter and its text.

    Hydra prints a CompactHydraException as its message alone (no traceback) and exits non-zero.
    """


@dataclass
class SearchSpace:
    distributions: dict[str, BaseDistribution] = field(default_factory=dict)
    fixed: list[str] = field(default_factory=list)  # overrides applied to every trial

    def grid(self) -> dict[str, list[Any]]:
        """The GridSampler search space: every parameter must be a choice or a range."""
        grid = {}
        for name, dist in self.distributions.items():
            if isinstance(dist, CategoricalDistribution):
                grid[name] = list(dist.choices)
            elif dist.step is not None and not dist.log:
                n = round((dist.high - dist.low) / dist.step)
                grid[name] = [dist.low + i * dist.step for i in range(n + 1)]
            else:
                raise SearchSpaceError(f"search space {name!r}: a grid needs choice(...) or range(...)")
        return grid


def parse(params: Mapping[str, str], arguments: Sequence[str], parser: OverridesParser) -> SearchSpace:
    """Search space from the sweeper's `params` and the command line's arguments (the latter win)."""
    overrides: dict[str, Override] = {}
    for line in [f"{key}={value}" for key, value in params.items()] + list(arguments):
        try:
            override = parser.parse_override(line)
        except Exception as err:  # Hydra's parse errors are multi-line: keep the reason
            reason = " ".join(str(err).split()) or type(err).__name__
            raise SearchSpaceError(f"search space {line!r}: {reason}") from err
        overrides[override.get_key_element()] = override
    space = SearchSpace()
    for key, override in overrides.items():
        if override.is_sweep_override():
            space.distributions[key] = distribution(override)
        else:
            space.fixed.append(f"{key}={override.get_value_element_as_str()}")
    return space


def distribution(override: Override) -> BaseDistribution:
    value = override.value()
    where = f"search space {override.input_line!r}"
    if getattr(value, "shuffle", False):
        raise SearchSpaceError(f"{where}: shuffle() has no meaning for a search")
    try:
        if isinstance(value, ChoiceSweep):
            choices = list(override.sweep_iterator())
            if not all(c is None or isinstance(c, bool | int | float | str) for c in choices):
                raise ValueError("choices must be numbers, strings, booleans or null")
            return CategoricalDistribution(choices)
        if isinstance(value, RangeSweep):
            values = list(override.sweep_iterator())
            if not values:
                raise ValueError("empty range")
            if all(isinstance(v, int) for v in values):
                return IntDistribution(values[0], values[-1], step=int(value.step))
            return FloatDistribution(values[0], values[-1], step=float(value.step))
        if isinstance(value, IntervalSweep):
            log = "log" in value.tags
            if isinstance(value.start, int) and isinstance(value.end, int):
                return IntDistribution(value.start, value.end, log=log)
            return FloatDistribution(float(value.start), float(value.end), log=log)
    except (ValueError, TypeError) as err:
        raise SearchSpaceError(f"{where}: {err}") from err
    raise SearchSpaceError(f"{where}: unsupported sweep type")


def suggest(trial: Trial, name: str, dist: BaseDistribution) -> Any:
    if isinstance(dist, CategoricalDistribution):
        return trial.suggest_categorical(name, dist.choices)
    if isinstance(dist, IntDistribution):
        return trial.suggest_int(name, dist.low, dist.high, step=dist.step, log=dist.log)
    return trial.suggest_float(name, dist.low, dist.high, step=dist.step, log=dist.log)


_BARE = re.compile(r"[A-Za-z_][\w./\-]*")


def override(name: str, value: Any) -> str:
    """`name=value` in Hydra's override grammar (strings that would parse as something else are quoted)."""
    if isinstance(value, str) and not (
        _BARE.fullmatch(value) and value.lower() not in ("true", "false", "null")
    ):
        value = "'" + value.replace("\\", "\\\\").replace("'", "\\'") + "'"
    elif isinstance(value, bool):
        value = str(value).lower()
    elif value is None:
        value = "null"
    return f"{name}={value}"
