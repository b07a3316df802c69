"""The project's error classes and its one range check: bad input is one line naming the key or file.

Every app prints an `InputError` as `error: <message>` and exits non-zero. Torch-free, so the analysis
and search layers raise them without importing the network.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator


class InputError(ValueError):
    """Bad input (a config value, a data file): the apps print the message as one line and exit non-zero."""


class ConfigError(InputError):
    """A config value outside its allowed range; the message names the key."""


class DataError(InputError):
    """A data file or row the readers cannot use; the message names the file and row."""


def input_error(err: BaseException | None) -> InputError | None:
    """The `InputError` that `err` is or was raised from: Hydra's instantiate wraps a constructor's own."""
    while err is not None and not isinstance(err, InputError):
        err = err.__cause__
    return err


@contextlib.contextmanager
def unwrapped_input_errors() -> Iterator[None]:
    """An `InputError` raised inside Hydra's instantiate leaves as itself, so the app prints its one line
    (Hydra's wrapper spans several and names the target, not the key). Also a decorator."""
    try:
        yield
    except Exception as err:
        cause = input_error(err)
        if cause is None or cause is err:
            raise
        raise cause from None


def check(ok: bool, key: str, allowed: str, value: object) -> None:
    """`key must be <allowed>, got <value>` unless `ok`: the one way a value is range-checked."""
    if not ok:
        raise ConfigError(f"{key} must be {allowed}, got {value!r}")
