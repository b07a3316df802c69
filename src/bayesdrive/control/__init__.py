from bayesdrive.control.blend import SHARE_MODES, ShareRule, blend, human_share
from bayesdrive.control.humans import LaneFeedback, SimulatedHuman

__all__ = ["SHARE_MODES", "LaneFeedback", "ShareRule", "SimulatedHuman", "blend", "human_share"]
