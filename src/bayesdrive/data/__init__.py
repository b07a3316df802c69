from bayesdrive.data.datamodule import DrivingDataModule, FrameDataset, build_datamodule
from bayesdrive.data.frames import FrameSet
from bayesdrive.data.logsource import LogSource
from bayesdrive.data.synthetic import SyntheticSource
from bayesdrive.data.vehicle import Vehicle

__all__ = [
    "DrivingDataModule",
    "FrameDataset",
    "FrameSet",
    "LogSource",
    "SyntheticSource",
    "Vehicle",
    "build_datamodule",
]
