from bayesdrive.control.blend import SHARE_MODES, ShareRule, human_share
from bayesdrive.control.humans import LaneFeedback, SimulatedHuman

__all__ = ["SHARE_MODES", "LaneFeedback", "ShareRule", "SimulatedHuman", "human_share"]
