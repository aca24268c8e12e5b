"""A synthetic driving world that writes the real formats (gaze recordings, CoRL2017 CIL HDF5).

Python API: `generate(SynthConfig(...))` writes data like `gazeattn synth`; `record_episode` and `cil_stream`
yield rendered frames without writing anything. Importing this package registers the gymnasium environment
`gazeattn/Drive-v0` (gazeattn.synthetic.env.DriveEnv): `gymnasium.make("gazeattn/Drive-v0", town=..., ...)`, and
its vector form (gazeattn.synthetic.vector_env.DriveVectorEnv): `gymnasium.make_vec("gazeattn/Drive-v0", num_envs=N)`.
"""

import gymnasium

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

if "gazeattn/Drive-v0" not in gymnasium.registry:
    gymnasium.register("gazeattn/Drive-v0", entry_point="gazeattn.synthetic.env:DriveEnv",
                       vector_entry_point="gazeattn.synthetic.vector_env:DriveVectorEnv")

__all__ = [
    "generate", "synth", "SynthConfig", "RecordingSpec", "RecordingSet", "CilSpec", "CilSet", "Mount",
    "Population", "record_episode", "cil_stream",
]  # fmt: skip
