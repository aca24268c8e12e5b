"""A synthetic driving world that writes the real formats (gaze recordings, CoRL2017 CIL HDF5).

Python API: `generate(SynthConfig(...))` writes data like `gazeattn synth`; `record_episode` and `cil_stream`
yield rendered frames without writing anything.
"""

from gazeattn.synthetic.command import generate, synth
from gazeattn.synthetic.config import (
    CilSet,
    CilSpec,
    Mount,
    Population,
    RecordingSet,
    RecordingSpec,
    SynthConfig,
)
from gazeattn.synthetic.episodes import cil_stream, record_episode

__all__ = [
    "generate", "synth", "SynthConfig", "RecordingSpec", "RecordingSet", "CilSpec", "CilSet", "Mount",
    "Population", "record_episode", "cil_stream",
]  # fmt: skip
