from bayesdrive.control.blend import blend, human_share

__all__ = ["blend", "human_share"]
