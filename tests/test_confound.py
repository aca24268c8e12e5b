"""The confounded world: the cue's pixels, its patch, the recorded and closed-loop previous action, the random
arm's independence, the observer kept off the patch, patch_mass, and the arms' configs."""

import csv
import hashlib
from pathlib import Path

import cv2
import gymnasium
import h5py
import numpy as np
import pytest
import yaml

import gazeattn.synthetic  # noqa: F401  (registers gazeattn/Drive-v0)
from gazeattn.driving.drive import read_synth
from gazeattn.errors import DataError, GazeattnError
from gazeattn.geometry import carla_transform, intrinsics, project
from gazeattn.synthetic import (
    CilSet,
    CilSpec,
    Mount,
    Population,
    RecordingSet,
    RecordingSpec,
    SynthConfig,
    episodes,
    generate,
)
from gazeattn.synthetic.confound import (
    NEUTRAL,
    Confound,
    Cue,
    area_share,
    cue_of,
    draw_cue,
    patch_box,
    patch_mask,
    patch_mass,
)
from gazeattn.synthetic.episodes import record_episode

pytestmark = pytest.mark.xdist_group("confound")

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
GREY = 120
PANEL, ON, OFF, WHITE = (24, 24, 24), (255, 30, 30), (70, 16, 16), (240, 240, 240)


def drawn(cue: Cue, height: int = 88, width: int = 200, strength: float = 1.0) -> np.ndarray:
    return draw_cue(np.full((height, width, 3), GREY, np.uint8), cue, strength)


def patch_of(image: np.ndarray) -> np.ndarray:
    r0, r1, c0, c1 = patch_box(*image.shape[:2])
    return image[r0:r1, c0:c1]


# --- the cue's pixels ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("brake", [False, True])
@pytest.mark.parametrize("steer", [-1, 0, 1])
def test_the_cue_is_the_hand_drawn_lamp_and_arrow(brake, steer):
    img = drawn(Cue(brake, steer))
    outside = ~patch_mask(88, 200)
    assert (img[outside] == GREY).all()  # nothing drawn outside rows 76-87, columns 0-27
    assert tuple(img[76, 0]) == PANEL and tuple(img[87, 27]) == PANEL and tuple(img[76, 28]) == (GREY,) * 3
    lamp = img[78:86, 2:10].reshape(-1, 3)  # 8 x 8 lamp at patch rows 2-9, columns 2-9
    assert (lamp == (ON if brake else OFF)).all()
    assert tuple(img[77, 2]) == PANEL and tuple(img[78, 10]) == PANEL  # its border
    arrow = img[78:86, 12:26]
    white = (arrow == WHITE).all(axis=2)
    assert white.sum() == (0 if steer == 0 else 1 + 2 + 13 + 14 + 14 + 13 + 2 + 1)  # the glyph's 60 pixels
    if steer == -1:  # tip at the left (patch row 5, column 12), barbs near it, the shaft reaches column 25
        assert white[3, 0] and white[4, 0] and white[0, 3] and white[7, 3] and white[3, 13]
        assert not white[2, 0] and not white[0, 10]
    if steer == 1:  # the mirror image: tip at column 25
        assert white[3, 13] and white[4, 13] and white[0, 10] and white[7, 10] and white[3, 0]
        assert not white[2, 13] and not white[0, 3]
    np.testing.assert_array_equal(arrow[~white], np.tile(PANEL, ((~white).sum(), 1)))


def test_strength_is_the_patch_opacity():
    np.testing.assert_array_equal(drawn(Cue(True, 0), strength=0.0), drawn(NEUTRAL, strength=0.0))
    faint = drawn(Cue(True, -1), strength=0.2)
    assert tuple(faint[80, 5]) == (147, 102, 102)  # 0.8 * 120 + 0.2 * (255, 30, 30) = 147, 102, 102
    assert tuple(faint[76, 0]) == (101, 101, 101)  # 96 + 0.2 * 24 = 100.8
    assert tuple(faint[81, 12]) == (144, 144, 144)  # the arrow's tip: 96 + 0.2 * 240
    assert (faint[~patch_mask(88, 200)] == GREY).all()


def test_cue_states_follow_the_thresholds():
    assert cue_of(0.0, 0.0) == NEUTRAL == Cue(False, 0)
    assert cue_of(-0.3, 0.5) == Cue(True, -1) and cue_of(0.3, 0.105) == Cue(True, 1)
    assert cue_of(0.05, 0.1) == Cue(False, 0) and cue_of(-0.0501, 0.0) == Cue(False, -1)


@pytest.mark.parametrize("size", [(88, 200), (112, 256), (48, 96), (224, 448)])
def test_the_patch_is_at_most_two_percent_and_is_what_is_drawn(size):
    h, w = size
    mask = patch_mask(h, w)
    assert mask.mean() <= 0.02 and mask.mean() == area_share(h, w)
    assert mask[-1, 0] and not mask[0, 0] and not mask[-1, -1]  # the bottom-left corner
    rng = np.random.default_rng(0)
    scene = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    changed = (draw_cue(scene.copy(), Cue(True, 1)) != scene).any(axis=2)
    assert not changed[~mask].any() and changed[mask].mean() > 0.9
    if size == (88, 200):
        assert mask.sum() == 336 and mask[76:88, 0:28].all()


def test_the_hires_patch_is_the_base_patch_scaled():
    hi = patch_of(drawn(Cue(True, -1), 112, 256))  # rows 97-111, columns 0-35: 15 x 36
    assert hi.shape == (15, 36, 3)
    assert (hi[3:12, 3:12] == ON).all()  # the lamp, 1.25x the base's
    white = (hi == WHITE).all(axis=2)
    assert 60 * 1.25**2 * 0.9 < white.sum() < 60 * 1.25**2 * 1.1
    assert white[:, 16:21].sum() > white[:, 29:34].sum()  # base columns 12-15 (the head) vs 22-25 (the shaft)


# --- patch_mass ------------------------------------------------------------------------------------------------

def test_patch_mass_of_hand_made_maps():
    mask = patch_mask(88, 200)
    inside = np.zeros((88, 200))
    inside[80, 5] = 2.0
    uniform = np.ones((88, 200))
    mixed = np.zeros((88, 200))
    mixed[80:83, 5] = 1.0  # 3 inside
    mixed[10, 100] = 1.0  # 1 outside
    mass = patch_mass(np.stack([inside, uniform, mixed, np.zeros((88, 200))]), mask)
    np.testing.assert_allclose(mass[:3], [1.0, 336 / 17600, 0.75])
    assert np.isnan(mass[3]) and area_share(88, 200) == 336 / 17600
    with pytest.raises(GazeattnError, match="patch_mass"):
        patch_mass(uniform, mask)


# --- recorded data ---------------------------------------------------------------------------------------------

def tiny(out: Path, cue: str | None) -> SynthConfig:
    kw = {} if cue is None else {"confound": Confound(cue)}
    return SynthConfig(out=str(out), seed=3, population=Population((2, 3), (3, 5)),
                       recordings=RecordingSpec(width=64, height=48, frames=12,
                                                sets=[RecordingSet("Town01_s01", "Town01", "s01", 1)]),
                       cil=CilSpec(hires_width=96, hires_height=48, chunk_files=1, route_m=(40.0, 60.0), balance_turns=True,
                                   frames_per_file=140, train=[CilSet("Town01", 1)], val=[]), **kw)  # fmt: skip


def digest(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}  # fmt: skip


@pytest.fixture(scope="module")
def arms(tmp_path_factory):
    root = tmp_path_factory.mktemp("arms")
    for name, cue in (("block", None), ("none", "none"), ("previous", "previous"), ("random", "random")):
        generate(tiny(root / name, cue), progress=False)
    return root


def read_cil(root: Path):
    with h5py.File(root / "corl2017" / "SeqTrain" / "data_00000.h5", "r") as f:
        return f["rgb"][:], f["rgb_hires"][:], f["targets"][:]


def test_cue_none_writes_the_bytes_of_a_config_without_the_block(arms):
    a, b = digest(arms / "block"), digest(arms / "none")
    assert len(a) == 12 + 2 + 1 + 1 and a == b  # 12 frames, gaze.csv and meta.json, 1 h5, the folder's marker
    assert digest(arms / "previous") != a


def test_recorded_frames_show_the_experts_previous_action(arms):
    rgb, hires, t = read_cil(arms / "previous")
    clean_rgb, clean_hires, clean_t = read_cil(arms / "none")
    np.testing.assert_array_equal(t, clean_t)  # the cue changes no target
    outside = ~patch_mask(88, 200)
    np.testing.assert_array_equal(rgb[:, outside], clean_rgb[:, outside])  # nor any pixel outside the patch
    hi_out = ~patch_mask(48, 96)
    np.testing.assert_array_equal(hires[:, hi_out], clean_hires[:, hi_out])
    first = np.r_[True, np.diff(t[:, 20]) <= 0]  # game time restarts at 0 with each episode
    assert first.sum() >= 2  # the file holds several episodes
    shown = set()
    for k in range(len(t)):
        cue = NEUTRAL if first[k] else cue_of(float(t[k - 1, 0]), float(t[k - 1, 2]))  # steer, brake at t-1
        shown.add(cue)
        np.testing.assert_array_equal(patch_of(rgb[k]), patch_of(drawn(cue)), err_msg=f"frame {k}")
        np.testing.assert_array_equal(patch_of(hires[k]), patch_of(drawn(cue, 48, 96)), err_msg=f"frame {k}")
    assert Cue(True, 0) in shown and any(c.steer for c in shown)  # the lamp and an arrow both appear


def test_random_arm_recordings_carry_cues_unrelated_to_the_targets(arms):
    rgb, _, t = read_cil(arms / "random")
    clean_rgb, _, clean_t = read_cil(arms / "none")
    np.testing.assert_array_equal(t, clean_t)
    outside = ~patch_mask(88, 200)
    np.testing.assert_array_equal(rgb[:, outside], clean_rgb[:, outside])
    states = [Cue(b, s) for b in (False, True) for s in (-1, 0, 1)]
    pictures = [patch_of(drawn(c)) for c in states]
    seen = [next(i for i, p in enumerate(pictures) if np.array_equal(patch_of(img), p)) for img in rgb]
    counts = np.bincount(seen, minlength=6)
    assert (counts > 0).all()  # 140 uniform draws over 6 states: each appears (P(miss) < 1e-10)
    previous = [states.index(cue_of(float(t[k - 1, 0]), float(t[k - 1, 2]))) for k in range(1, len(t))]
    assert np.mean(np.array(seen[1:]) == np.array(previous)) < 0.4  # chance 1/6, not the previous action


def test_recordings_carry_the_patch_and_their_gaze_rows_stay_off_it(arms):
    folder, clean = (arms / arm / "recordings" / "Town01_s01_e00" for arm in ("previous", "none"))
    mask = patch_mask(48, 64)
    for k in range(12):
        img, ref = (cv2.cvtColor(cv2.imread(str(f / "frames" / f"{k:06d}.png")), cv2.COLOR_BGR2RGB)
                    for f in (folder, clean))
        np.testing.assert_array_equal(img[~mask], ref[~mask])
        if k == 0:  # no action before the first frame
            np.testing.assert_array_equal(patch_of(img), patch_of(drawn(NEUTRAL, 48, 64)))
    with open(folder / "gaze.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    gaze = np.array([[float(r[c]) if r[c] else np.nan for c in ("gaze_x", "gaze_y", "gaze_z")] for r in rows])
    loc = np.array([[float(r[c]) for c in ("cam_x", "cam_y", "cam_z")] for r in rows])
    rot = np.array([[float(r[c]) for c in ("cam_pitch", "cam_yaw", "cam_roll")] for r in rows])
    for g, lo, ro in zip(gaze, loc, rot, strict=True):
        uv, ok = project(g[None], carla_transform(lo, ro), intrinsics(64, 48, 90.0), 64, 48)
        assert not (ok[0] and mask[int(uv[0, 1]), int(uv[0, 0])])


def _gaze_pixels(frames, w, h):
    out = []
    for rf in frames:
        uv, ok = project(rf.glance.point[None], carla_transform(rf.location, rf.rotation), intrinsics(w, h, 90.0), w, h)
        if ok[0]:
            out.append(uv[0])
    return np.array(out)


def test_the_observer_never_fixates_the_patch(monkeypatch):
    w, h = 128, 64
    spec = RecordingSpec(width=w, height=h, frames=150)
    pop = Population((8, 12), (25, 35))
    px = _gaze_pixels(record_episode("c_e0", "Town01", "ClearNoon", spec, Mount(), pop, 7,
                                     confound=Confound("previous")), w, h)
    mask = patch_mask(h, w)
    assert len(px) > 120 and not mask[px[:, 1].astype(int), px[:, 0].astype(int)].any()
    # the mechanism where a driver does look: kept off columns 0-59 (the road's far point is often there), no
    # gaze lands there; without, a quarter does
    left = np.zeros((h, w), dtype=bool)
    left[:, :60] = True
    clean = _gaze_pixels(record_episode("c_e0", "Town01", "ClearNoon", spec, Mount(), pop, 7), w, h)
    assert (clean[:, 0] < 60).mean() > 0.15
    monkeypatch.setattr(episodes, "avoid_mask", lambda hh, ww: left)
    kept = _gaze_pixels(record_episode("c_e0", "Town01", "ClearNoon", spec, Mount(), pop, 7,
                                       confound=Confound("previous")), w, h)
    assert len(kept) > 120 and (kept[:, 0] >= 60).all()


# --- the closed loop -------------------------------------------------------------------------------------------

def make(**kw):
    return gymnasium.make("gazeattn/Drive-v0", **{"town": "Town02", "task": "straight", **kw}).unwrapped


def test_the_env_shows_the_agents_previous_action():
    env, clean = make(confound=Confound("previous")), make()
    obs, _ = env.reset(seed=5)
    ref, _ = clean.reset(seed=5)
    np.testing.assert_array_equal(patch_of(obs["rgb"]), patch_of(drawn(NEUTRAL)))  # reset: no action
    outside, hi_out = ~patch_mask(88, 200), ~patch_mask(112, 256)
    for action, cue in (((-0.5, 0.2, 0.8), Cue(True, -1)), ((0.3, 0.6, 0.0), Cue(False, 1)),
                        ((0.02, 0.5, 0.05), Cue(False, 0)), ((0.0, 0.0, 1.0), Cue(True, 0))):
        obs, *_ = env.step(np.array(action, np.float32))
        ref, *_ = clean.step(np.array(action, np.float32))
        assert env.cue == cue
        np.testing.assert_array_equal(patch_of(obs["rgb"]), patch_of(drawn(cue)))
        np.testing.assert_array_equal(patch_of(obs["rgb_hires"]), patch_of(drawn(cue, 112, 256)))
        np.testing.assert_array_equal(obs["rgb"][outside], ref["rgb"][outside])  # the same world around it
        np.testing.assert_array_equal(obs["rgb_hires"][hi_out], ref["rgb_hires"][hi_out])
    env.reset(seed=6)
    assert env.cue == NEUTRAL


def test_the_random_arm_ignores_the_actions():
    def cues(seed, actions):
        env = make(confound=Confound("random"), images=False)
        env.reset(seed=seed)
        out = [env.cue]
        for a in actions:
            env.step(a)
            out.append(env.cue)
        return out

    rng = np.random.default_rng(1)
    a1 = rng.uniform([-1, 0, 0], [1, 1, 1], (20, 3)).astype(np.float32)
    a2 = np.tile(np.float32([0.0, 0.0, 1.0]), (20, 1))
    c1, c2 = cues(9, a1), cues(9, a2)
    assert c1 == c2 and len(set(c1)) >= 4  # the same draws whatever the agent does, and they vary
    assert cues(10, a1) != c1
    env = make(confound=Confound("random"))
    obs, _ = env.reset(seed=9)
    np.testing.assert_array_equal(patch_of(obs["rgb"]), patch_of(drawn(c1[0])))  # and images draw the same cue


def test_the_vector_env_draws_each_slots_cue():
    venv = gymnasium.make_vec("gazeattn/Drive-v0", num_envs=2, town="Town02", task="straight",
                              confound=Confound("previous"))
    venv.reset(seed=3)
    obs, *_ = venv.step(np.array([[-0.4, 0.3, 0.0], [0.4, 0.0, 0.9]], np.float32))
    np.testing.assert_array_equal(patch_of(obs["rgb"][0]), patch_of(drawn(Cue(False, -1))))
    np.testing.assert_array_equal(patch_of(obs["rgb"][1]), patch_of(drawn(Cue(True, 1))))


# --- configs and bad input -------------------------------------------------------------------------------------

@pytest.mark.parametrize("arm,cue", [("clean", "none"), ("previous", "previous"), ("random", "random")])
def test_each_arm_is_the_demo_world_with_its_cue_and_drive_reads_it(arm, cue):
    path = CONFIGS / "confound" / f"synth_{arm}.yaml"
    demo = yaml.safe_load((CONFIGS / "demo" / "synth.yaml").read_text())
    conf = yaml.safe_load(path.read_text())
    assert conf.pop("out") == f"data/confound/{arm}" and conf.pop("confound") == {"cue": cue, "strength": 1.0}
    demo.pop("out")
    assert conf == demo
    world = read_synth(path)
    assert world.confound == Confound(cue, 1.0) and world.seed == 0 and world.camera.width == 200
    drive = yaml.safe_load((CONFIGS / "confound" / f"drive_{arm}.yaml").read_text())
    assert drive["synth"] == f"configs/confound/synth_{arm}.yaml"
    assert read_synth(CONFIGS / "demo" / "synth.yaml").confound == Confound()


@pytest.mark.parametrize("block,field", [({"cue": "prev"}, "confound.cue"), ({"strength": 1.5}, "confound.strength"),
                                         ({"opacity": 1.0}, "opacity")])
def test_a_bad_switch_is_one_line_naming_the_field(block, field, tmp_path):
    path = tmp_path / "synth.yaml"
    path.write_text(yaml.safe_dump({"seed": 0, "confound": block}))
    with pytest.raises(DataError, match=field) as err:
        read_synth(path)
    assert str(path) in str(err.value) and "\n" not in str(err.value)
    if "opacity" not in block:
        with pytest.raises(GazeattnError, match=field):
            SynthConfig(confound=Confound(**block)).check()
        with pytest.raises(GazeattnError, match=field):
            make(confound=Confound(**block))
