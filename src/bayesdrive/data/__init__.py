from bayesdrive.data.datamodule import DrivingDataModule, FrameDataset
from bayesdrive.data.frames import FrameSet
from bayesdrive.data.synthetic import SyntheticSource

__all__ = ["DrivingDataModule", "FrameDataset", "FrameSet", "SyntheticSource"]
