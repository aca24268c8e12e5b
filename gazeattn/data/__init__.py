"""DataModules and readers of the real formats; configs can name the DataModules by their short names.

The DataModules (and with them Lightning) are imported on first use, so that a process that only reads or
writes data (a `gazeattn prepare` worker, a reader) does not pay for Lightning's import.
"""

from __future__ import annotations

import importlib

_HOMES = {
    "DrivingClipsDataModule": "gazeattn.data.driving_clips",
    "DrivingDataModule": "gazeattn.data.driving_datamodule",
    "GazeDataModule": "gazeattn.data.gaze_datamodule",
}
DATAMODULE_MODULES = tuple(sorted(set(_HOMES.values())))

__all__ = list(_HOMES)


def __getattr__(name: str):
    """A DataModule class by its short name, imported on first use (PEP 562)."""
    if name in _HOMES:
        return getattr(importlib.import_module(_HOMES[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
