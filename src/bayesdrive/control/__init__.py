from bayesdrive.control.blend import SHARE_MODES, ConformalShare, ShareRule, human_share
from bayesdrive.control.humans import LaneFeedback, SimulatedHuman

__all__ = ["SHARE_MODES", "ConformalShare", "LaneFeedback", "ShareRule", "SimulatedHuman", "human_share"]
