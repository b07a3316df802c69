"""Seeds derived from the run seed, so every random stream (order, masks per epoch and rank) is fixed."""

from __future__ import annotations

import hashlib


def derived_seed(seed: int, *tags: object) -> int:
    blob = ":".join(str(t) for t in (seed, *tags)).encode()
    return int.from_bytes(hashlib.sha256(blob).digest()[:8], "little") >> 1
