"""What `gazeattn synth` generates: plain dataclasses, so every field is a config key and a flag."""

from __future__ import annotations

from dataclasses import dataclass, field

from gazeattn.errors import GazeattnError
from gazeattn.synthetic.confound import Confound
from gazeattn.synthetic.render import CameraRig
from gazeattn.synthetic.town import LAYOUTS
from gazeattn.synthetic.weather import TEST_WEATHERS, TRAIN_WEATHERS, WEATHERS

__all__ = ["Mount", "Population", "RecordingSet", "RecordingSpec", "CilSet", "CilSpec", "SynthConfig"]

ALL_WEATHERS = list(TRAIN_WEATHERS)  # the data's weathers; the test weathers stay out ("new weather" is honest)


@dataclass
class Mount:
    """The roof camera on the vehicle: metres ahead of its centre, height, pitch (deg); one camera for all data."""

    x: float = 1.0
    z: float = 1.7
    pitch: float = -3.0

    def rig(self, width: int, height: int, fov: float) -> CameraRig:
        """The CameraRig of this mount at a resolution and horizontal fov."""
        return CameraRig(width, height, fov, self.x, self.z, self.pitch)


@dataclass
class Population:
    """Other road users per episode, drawn uniformly from [min, max] (the paper: 20-40 cars, 120-200 people)."""

    vehicles: tuple[int, int] = (8, 15)
    pedestrians: tuple[int, int] = (20, 40)


@dataclass
class RecordingSet:
    """`episodes` gaze recordings named `<prefix>_eNN` of one subject in one town."""

    prefix: str = "Town01_s01"
    town: str = "Town01"
    subject: str = "s01"
    episodes: int = 1


@dataclass
class RecordingSpec:
    """Gaze recordings (docs/formats.md): frames per episode at fps, camera size and fov, weathers cycled.

    red_start: share of each set's episodes that begin waiting at a red light, spread evenly over the set
    (stratified, so that small splits still hold their share of 'traffic' frames).
    """

    fps: float = 25.0
    width: int = 256
    height: int = 112
    fov: float = 90.0
    frames: int = 300
    sets: list[RecordingSet] = field(default_factory=lambda: [RecordingSet()])
    weathers: list[str] = field(default_factory=lambda: list(ALL_WEATHERS))
    red_start: float = 0.3


@dataclass
class CilSet:
    """`files` consecutive CIL files driven in one town."""

    town: str = "Town01"
    files: int = 1


@dataclass
class CilSpec:
    """CoRL2017 CIL HDF5 (docs/formats.md): rgb at width x height, rgb_hires from the same camera, at fps.

    Expert episodes drive routes of route_m metres (uniform in the range) to their end, and follow one another
    across files; each run of `chunk_files` files is one independent stream (a unit of work and of resume).
    noise_rate: steering-noise events per second on the executed controls (0 turns the noise off).
    balance_turns: plan each stream's routes so that its junctions give left, right and straight equally often
    (each junction takes the least-given command it allows, ties at random); off, every junction's move is drawn
    uniformly, and a few-file split may hold almost no turns to one side.
    """

    fps: float = 10.0
    width: int = 200
    height: int = 88
    hires_width: int = 256
    hires_height: int = 112
    fov: float = 90.0
    frames_per_file: int = 200
    chunk_files: int = 4
    route_m: tuple[float, float] = (250.0, 600.0)
    noise_rate: float = 0.1
    balance_turns: bool = False
    train: list[CilSet] = field(default_factory=lambda: [CilSet()])
    val: list[CilSet] = field(default_factory=lambda: [CilSet()])
    weathers: list[str] = field(default_factory=lambda: list(ALL_WEATHERS))


@dataclass
class SynthConfig:
    """Everything `synth` writes under `out`; deterministic per seed.

    confound: the confounded world's switch (gazeattn.synthetic.confound, docs/confound.md): the previous
    action drawn in a small patch on every frame the world writes (gaze recordings, CIL rgb and rgb_hires)
    and on the closed loop's frames (`gazeattn drive` reads it from this config). Default: none, no patch.
    """

    out: str = "data/synth"
    seed: int = 0
    workers: int = 1
    mount: Mount = field(default_factory=Mount)
    population: Population = field(default_factory=Population)
    recordings: RecordingSpec | None = field(default_factory=RecordingSpec)
    cil: CilSpec | None = field(default_factory=CilSpec)
    confound: Confound = field(default_factory=Confound)

    def check(self) -> None:
        """GazeattnError (a ValueError) naming the field of the first bad value."""
        self.confound.check()
        if self.workers < 1:
            raise GazeattnError(f"workers: must be >= 1, got {self.workers}")
        lo, hi = self.population.vehicles
        if not 0 <= lo <= hi:
            raise GazeattnError(f"population.vehicles: expected 0 <= min <= max, got {self.population.vehicles}")
        lo, hi = self.population.pedestrians
        if not 0 <= lo <= hi:
            raise GazeattnError(f"population.pedestrians: expected 0 <= min <= max, got {self.population.pedestrians}")
        specs = [("recordings", self.recordings), ("cil", self.cil)]
        for name, spec in specs:
            if spec is None:
                continue
            for key in ("width", "height", "fps") + (("hires_width", "hires_height") if name == "cil" else ()):
                if getattr(spec, key) <= 0:
                    raise GazeattnError(f"{name}.{key}: must be > 0, got {getattr(spec, key)}")
            if not 0 < spec.fov < 180:
                raise GazeattnError(f"{name}.fov: expected a value in (0, 180), got {spec.fov}")
            for w in spec.weathers:
                if w in TEST_WEATHERS:
                    raise GazeattnError(f"{name}.weathers: {w!r} is a test weather of the driving suite (its 'new "
                                        f"weather' condition); train on {', '.join(TRAIN_WEATHERS)}")
                if w not in WEATHERS:
                    raise GazeattnError(f"{name}.weathers: unknown preset {w!r}; choose from {', '.join(TRAIN_WEATHERS)}")
            if not spec.weathers:
                raise GazeattnError(f"{name}.weathers: give at least one preset")
            sets = spec.sets if name == "recordings" else [*spec.train, *spec.val]
            for s in sets:
                if s.town not in LAYOUTS:
                    raise GazeattnError(f"{name}: unknown town {s.town!r}; choose from {', '.join(LAYOUTS)}")
        if self.recordings is not None:
            if self.recordings.frames < 1:
                raise GazeattnError(f"recordings.frames: must be >= 1, got {self.recordings.frames}")
            if not 0.0 <= self.recordings.red_start <= 1.0:
                raise GazeattnError(f"recordings.red_start: expected a share in [0, 1], got {self.recordings.red_start}")
            names = [s.prefix for s in self.recordings.sets]
            if len(set(names)) != len(names):
                raise GazeattnError(f"recordings.sets: prefixes must be unique, got {names}")
        if self.cil is not None:
            if self.cil.frames_per_file < 1 or self.cil.chunk_files < 1:
                raise GazeattnError("cil.frames_per_file and cil.chunk_files: must be >= 1")
            if not 0 < self.cil.route_m[0] <= self.cil.route_m[1]:
                raise GazeattnError(f"cil.route_m: expected 0 < min <= max, got {self.cil.route_m}")
            if self.cil.noise_rate < 0:
                raise GazeattnError(f"cil.noise_rate: must be >= 0, got {self.cil.noise_rate}")
