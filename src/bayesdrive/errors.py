"""The project's error classes and its one range check: bad input is one line naming the key or file.

Every app prints an `InputError` as `error: <message>` and exits non-zero. Torch-free, so the analysis
and search layers raise them without importing the network.
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad input (a config value, a data file): the apps print the message as one line and exit non-zero."""


class ConfigError(InputError):
    """A config value outside its allowed range; the message names the key."""


class DataError(InputError):
    """A data file or row the readers cannot use; the message names the file and row."""


def check(ok: bool, key: str, allowed: str, value: object) -> None:
    """`key must be <allowed>, got <value>` unless `ok`: the one way a value is range-checked."""
    if not ok:
        raise ConfigError(f"{key} must be {allowed}, got {value!r}")
