"""DataModules and readers of the real formats; configs can name the DataModules by their short names."""

from gazeattn.data.driving_clips import DrivingClipsDataModule
from gazeattn.data.driving_datamodule import DrivingDataModule
from gazeattn.data.gaze_datamodule import GazeDataModule

__all__ = ["DrivingClipsDataModule", "DrivingDataModule", "GazeDataModule"]
