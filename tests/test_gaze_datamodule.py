import h5py
import numpy as np
import pytest
import torch
from gaze_data_helpers import write_dreyeve

from gazeattn.data.cache import read_mean_map
from gazeattn.data.gaze_datamodule import GazeClips, GazeDataModule
from gazeattn.data.prepare import prepare
from gazeattn.flow import FLOW_QUANT

T = 3
KEYS = {
    "rgb_coarse", "rgb_crop", "rgb_last", "flow_coarse", "flow_crop", "flow_last",
    "target", "target_crop", "fixations", "command", "driving",
}  # fmt: skip


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    root = tmp_path_factory.mktemp("gaze")
    write_dreyeve(root / "dr", 1, n=7, empty=(4,))
    write_dreyeve(root / "dr", 2, n=6, unrolled=True)
    write_dreyeve(root / "dr", 40, n=6)
    cache = root / "cache"
    prepare(root=str(root / "dr"), cache=str(cache), reader="dreyeve", full_size=32, coarse_size=16, sigma=2.0,
            flow_scale=2.0)  # fmt: skip
    with h5py.File(cache / "episodes" / "dreyeve_01.h5", "r+") as h5:  # give it turns and traffic to flip
        h5["command"][...] = [0, 1, 2, 3, 4, 1, 2]
        h5["driving"][...] = [1, 1, 1, 0, 0, 1, 1]
    return cache


def _raw(cache, name):
    with h5py.File(cache / "episodes" / f"{name}.h5", "r") as h5:
        return {k: h5[k][()] for k in h5}


def test_sizes_and_splits(cache):
    dm = GazeDataModule(str(cache), clip_length=T, batch_size=2)
    assert (dm.clip_length, dm.full_size, dm.coarse_size, dm.crop_size, dm.flow_scale) == (
        T, (32, 32), (16, 16), (16, 16), 2.0,
    )  # fmt: skip
    assert dm.episodes("train") == ["dreyeve_01", "dreyeve_02"] and dm.episodes("test") == ["dreyeve_40"]
    assert dm.episodes("val") == []
    dm2 = GazeDataModule(str(cache), clip_length=T, train=["dreyeve_0[2-9]"], val=["dreyeve_01"], crop_size=8)
    assert dm2.episodes("train") == ["dreyeve_02"] and dm2.episodes("val") == ["dreyeve_01"]
    assert dm2.crop_size == (8, 8)
    with pytest.raises(ValueError, match="domains"):
        GazeDataModule(str(cache), domains="depth")
    with pytest.raises(ValueError, match="crop_size"):
        _ = GazeDataModule(str(cache), crop_size=40).crop_size


def test_empty_frames_are_never_targets(cache):
    ds = GazeClips(cache, ["dreyeve_01", "dreyeve_02"], T, 16, ("rgb",), train=False)
    # episode 01: t = 2..6 without the empty frame 4; episode 02: t = 2..5
    assert ds.samples[:, :2].tolist() == [[0, 2], [0, 3], [0, 5], [0, 6], [1, 2], [1, 3], [1, 4], [1, 5]]
    strided = GazeClips(cache, ["dreyeve_02"], T, 16, ("rgb",), train=False, stride=2)
    assert strided.samples[:, 1].tolist() == [2, 4]


def test_eval_clip_matches_the_cache_exactly(cache):
    ds = GazeClips(cache, ["dreyeve_01"], T, 16, ("rgb", "flow"), train=False)
    b = ds[3]  # t = 6
    assert set(b) == KEYS
    raw = _raw(cache, "dreyeve_01")
    assert b["rgb_coarse"].shape == (3, T, 16, 16) and b["rgb_coarse"].dtype == torch.float32
    np.testing.assert_allclose(
        b["rgb_coarse"].numpy(), raw["rgb_coarse"][4:7].transpose(3, 0, 1, 2) / 255.0, atol=1e-6
    )
    np.testing.assert_allclose(b["rgb_crop"].numpy(), raw["rgb_full"][4:7, 8:24, 8:24].transpose(3, 0, 1, 2) / 255.0, atol=1e-6)  # fmt: skip
    np.testing.assert_allclose(
        b["rgb_last"].numpy(), raw["rgb_full"][6].transpose(2, 0, 1) / 255.0, atol=1e-6
    )
    flow = raw["flow_coarse"][4:7].transpose(3, 0, 1, 2) / FLOW_QUANT / 2.0  # flow_scale 2
    np.testing.assert_allclose(b["flow_coarse"].numpy(), flow, atol=1e-6)
    assert b["flow_crop"].shape == (2, T, 16, 16) and b["flow_last"].shape == (2, 32, 32)
    np.testing.assert_allclose(b["target"].numpy(), raw["target"][6])
    assert float(b["target"].sum()) == pytest.approx(1.0, abs=1e-5)
    np.testing.assert_allclose(b["target_crop"].numpy(), raw["target"][6, 8:24, 8:24])
    assert b["fixations"].dtype == torch.bool and b["fixations"].shape == (32, 32)
    assert b["fixations"].sum() >= 1
    y, x = np.unravel_index(int(np.argmax(raw["target"][6])), (32, 32))
    assert b["fixations"][y, x]  # DR(eye)VE: the map's maximum is the fixation
    assert b["command"].dtype == torch.long and int(b["command"]) == 2 and bool(b["driving"]) is True


def test_flip_mirrors_everything_and_swaps_turns(cache):
    plain = GazeClips(cache, ["dreyeve_01"], T, 16, ("rgb", "flow"), train=True, flip=0.0)
    flipped = GazeClips(cache, ["dreyeve_01"], T, 16, ("rgb", "flow"), train=True, flip=1.0)
    for i, swapped in (
        (0, 1),
        (1, 3),
        (2, 2),
        (3, 1),
    ):  # t = 2, 3, 5, 6: commands right, straight, left, right
        torch.manual_seed(i)
        a = plain[i]
        torch.manual_seed(i)
        b = flipped[i]
        for key in ("rgb_coarse", "rgb_crop", "rgb_last", "target", "target_crop", "fixations"):
            torch.testing.assert_close(b[key], a[key].flip(-1))
        for key in ("flow_coarse", "flow_crop", "flow_last"):
            torch.testing.assert_close(b[key][0], -a[key][0].flip(-1))
            torch.testing.assert_close(b[key][1], a[key][1].flip(-1))
        assert int(b["command"]) == swapped


def test_random_crops_vary_and_match_the_target_crop(cache):
    ds = GazeClips(cache, ["dreyeve_02"], T, 8, ("rgb",), train=True, flip=0.0)
    raw = _raw(cache, "dreyeve_02")
    seen = set()
    torch.manual_seed(0)
    for epoch in range(20):
        b = ds[epoch * len(ds)]  # t = 2; key epoch * len + 0 (EpochSampler keys): a crop drawn per key
        full = raw["rgb_full"][0:3].transpose(3, 0, 1, 2) / 255.0
        hits = [(y, x) for y in range(25) for x in range(25)
                if np.allclose(full[:, :, y : y + 8, x : x + 8], b["rgb_crop"].numpy(), atol=1e-6)]  # fmt: skip
        assert hits
        y, x = hits[0]
        np.testing.assert_allclose(b["target_crop"].numpy(), raw["target"][2, y : y + 8, x : x + 8])
        seen.add((y, x))
    assert len(seen) > 5


def test_loaders_with_workers_and_mean_map(cache):
    dm = GazeDataModule(str(cache), domains="rgb", clip_length=T, batch_size=4, num_workers=2)
    dm.setup("fit")
    batch = next(iter(dm.train_dataloader()))
    assert set(batch) == {
        "rgb_coarse",
        "rgb_crop",
        "rgb_last",
        "target",
        "target_crop",
        "fixations",
        "command",
        "driving",
    }
    assert batch["rgb_coarse"].shape == (4, 3, T, 16, 16) and batch["rgb_last"].shape == (4, 3, 32, 32)
    assert batch["command"].shape == (4,) and batch["driving"].dtype == torch.bool
    dm.setup("test")
    ref = GazeDataModule(str(cache), domains="rgb", clip_length=T, batch_size=4, num_workers=0)
    ref.setup("test")
    for a, b in zip(dm.test_dataloader(), ref.test_dataloader(), strict=True):
        for key in a:
            torch.testing.assert_close(a[key], b[key])
    g = dm.mean_map()
    assert g.shape == (32, 32) and float(g.sum()) == pytest.approx(1.0, abs=1e-5)
    np.testing.assert_array_equal(g, read_mean_map(cache))


def test_instantiable_from_a_lightning_cli_config(cache):
    from jsonargparse import ArgumentParser
    from lightning.pytorch import LightningDataModule

    parser = ArgumentParser()
    parser.add_subclass_arguments(LightningDataModule, "data")
    cfg = parser.parse_object(
        {
            "data": {
                "class_path": "gazeattn.data.gaze_datamodule.GazeDataModule",
                "init_args": {"cache": str(cache), "clip_length": 4, "domains": "flow"},
            }
        }  # fmt: skip
    )
    dm = parser.instantiate_classes(cfg).data
    assert isinstance(dm, GazeDataModule) and dm.domains == ("flow",) and dm.clip_length == 4


def test_end_to_end_on_the_synthetic_world(tmp_path):
    pytest.importorskip("gazeattn.synthetic.command")
    from gazeattn.cli import main

    cfg = tmp_path / "synth.yaml"
    cfg.write_text(
        f"out: {tmp_path / 'data'}\nseed: 0\nworkers: 1\ncil: null\n"
        "recordings: {fps: 25, width: 96, height: 48, fov: 90, frames: 24, sets: ["
        "{prefix: Town01_s01, town: Town01, subject: s01, episodes: 2}, "
        "{prefix: Town01_test_s02, town: Town01, subject: s02, episodes: 1}]}\n"
    )
    assert main(["synth", "--config", str(cfg)]) == 0
    cache = tmp_path / "cache"
    args = ["--config", "configs/demo/prepare.yaml", "--root", str(tmp_path / "data"), "--cache", str(cache)]
    assert main(["prepare", *args, "--workers", "1"]) == 0
    dm = GazeDataModule(str(cache), clip_length=4, batch_size=4)
    assert dm.episodes("train") == ["Town01_s01_e00", "Town01_s01_e01"]
    assert dm.episodes("test") == ["Town01_test_s02_e00"] and dm.full_size == (64, 64)
    dm.setup("test")
    batch = next(iter(dm.test_dataloader()))
    assert set(batch) == KEYS and batch["rgb_coarse"].shape == (4, 3, 4, 32, 32)
    torch.testing.assert_close(batch["target"].sum((1, 2)), torch.ones(4))
    # the projected gaze points sit where the ground-truth map is high
    for target, fix in zip(batch["target"], batch["fixations"], strict=True):
        assert fix.any() and target[fix].mean() > 5 * target.mean()
    assert float(dm.mean_map().sum()) == pytest.approx(1.0, abs=1e-5)
