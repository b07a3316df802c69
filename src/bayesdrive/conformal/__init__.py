"""Online conformal intervals along a drive (`online`: the trackers; `summary`: one split's intervals and
whether they held)."""

from bayesdrive.conformal.online import KINDS, ConformalConfig
from bayesdrive.conformal.summary import conformal_sequence, conformal_split, level_key

__all__ = ["KINDS", "ConformalConfig", "conformal_sequence", "conformal_split", "level_key"]
