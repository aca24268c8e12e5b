"""DrivingDataModule: batch contract, the paper's mask equations on real sidecars, workers, bad sidecars."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
import torch
from driving_helpers import write_attention, write_cil_root, write_mean_map

from gazeattn.data.driving_datamodule import DrivingDataModule, Photometric
from gazeattn.errors import DataError


@pytest.fixture()
def root(tmp_path):
    root = write_cil_root(tmp_path / "cil", train_files=2, val_files=1, rows=12)
    write_attention(root, "SeqTrain")
    write_attention(root, "SeqVal")
    write_mean_map(root)
    return root


def _first_batch(root, input, split="val", batch_size=4, **kw):
    dm = DrivingDataModule(str(root), input=input, batch_size=batch_size, num_workers=0, **kw)
    dm.setup("fit")
    loader = dm.val_dataloader() if split == "val" else dm.train_dataloader()
    return next(iter(loader))


def _source(root, split="SeqVal", n=4):
    with h5py.File(root / split / "data_00000.h5", "r") as f:
        rgb, targets = f["rgb"][:n].astype(np.float64), f["targets"][:n]
    with h5py.File(root / "attention" / split / "data_00000.h5", "r") as f:
        att = f["attention"][:n].astype(np.float64)
    return rgb, targets, att


def _chw(x):
    return torch.from_numpy(x.transpose(0, 3, 1, 2)).float()


def test_raw_batch_contract(root):
    batch = _first_batch(root, "raw")
    rgb, targets, _ = _source(root)
    assert batch["image"].dtype == torch.float32 and batch["image"].shape == (4, 3, 88, 200)
    torch.testing.assert_close(batch["image"], _chw(rgb / 255.0))
    torch.testing.assert_close(batch["speed"], torch.tensor(targets[:, 10:11] / 3.6 / 25.0, dtype=torch.float32))
    expected = np.stack([targets[:, 0], targets[:, 1], targets[:, 2], targets[:, 10] / 90.0], axis=1)
    torch.testing.assert_close(batch["target"], torch.tensor(expected, dtype=torch.float32))
    codes = {2.0: 0, 3.0: 1, 4.0: 2, 5.0: 3}
    assert batch["command"].tolist() == [codes.get(float(c), 4) for c in targets[:, 24]]
    assert "image_masked" not in batch


@pytest.mark.parametrize("input", ["hard", "soft", "baseline", "dual"])
def test_masks_follow_the_paper(root, input):
    batch = _first_batch(root, input, lam=0.3)
    rgb, _, att = _source(root)
    f = (att / att.reshape(4, -1).max(axis=1)[:, None, None])[..., None]  # maps rescaled by their maximum
    g = np.tile(np.linspace(0, 1, 200), (88, 1))[None, ..., None]
    expected = {
        "hard": rgb * f,
        "soft": 0.3 * rgb + 0.7 * rgb * f,
        "baseline": rgb * g,
        "dual": rgb * f,
    }[input]
    key = "image_masked" if input == "dual" else "image"
    torch.testing.assert_close(batch[key], _chw(expected / 255.0), atol=1 / 255 + 1e-6, rtol=0)
    if input == "dual":
        torch.testing.assert_close(batch["image"], _chw(rgb / 255.0))


def test_workers_give_the_same_batches(root):
    dm0 = DrivingDataModule(str(root), input="dual", batch_size=5, num_workers=0)
    dm2 = DrivingDataModule(str(root), input="dual", batch_size=5, num_workers=2)
    dm0.setup("test")
    dm2.setup("test")
    for a, b in zip(dm0.test_dataloader(), dm2.test_dataloader(), strict=True):
        for key in a:
            torch.testing.assert_close(a[key], b[key])


def test_nan_rows_are_not_sampled(tmp_path):
    root = write_cil_root(tmp_path / "cil", train_files=1, val_files=1, rows=10)
    with h5py.File(root / "SeqVal" / "data_00000.h5", "r+") as f:
        t = f["targets"][()]
        t[[1, 4], 0] = np.nan
        f["targets"][...] = t
    dm = DrivingDataModule(str(root), batch_size=16, num_workers=0)
    with pytest.warns(UserWarning, match="2 frames with NaN targets skipped"):
        dm.setup("test")
    batch = next(iter(dm.test_dataloader()))
    assert len(batch["target"]) == 8 and torch.isfinite(batch["target"]).all()


def test_augmentation_off_by_default_and_changes_frames_when_on(root):
    plain = _first_batch(root, "raw", split="val")
    dm = DrivingDataModule(str(root), batch_size=4, num_workers=0, augment=True)
    dm.setup("fit")
    assert dm.datasets["val"].augment is None and dm.datasets["train"].augment is not None
    torch.testing.assert_close(plain["image"], _first_batch(root, "raw", split="val")["image"])
    frame = np.full((88, 200, 3), 120, np.uint8)
    aug = Photometric(p=1.0)
    out = aug(frame)
    assert out.shape == frame.shape and out.dtype == np.uint8 and not np.array_equal(out, frame)


def test_missing_and_wrong_sidecars(tmp_path):
    root = write_cil_root(tmp_path / "cil", train_files=2, val_files=1, rows=8)
    write_attention(root, "SeqTrain")
    (root / "attention" / "SeqTrain" / "data_00001.h5").unlink()
    with pytest.raises(DataError, match=r"SeqTrain/data_00001\.h5: attention maps missing for 1 of 2 files"):
        DrivingDataModule(str(root), input="hard").setup("fit")
    write_attention(root, "SeqTrain", maps_for=lambda path, n: np.zeros((n, 44, 100), np.uint8))
    with pytest.raises(DataError, match=r"data_00000\.h5: 'attention' must be \(8, 88, 200\), got \(8, 44, 100\)"):
        DrivingDataModule(str(root), input="soft").setup("fit")
    with pytest.raises(DataError, match=r"mean_map\.h5: mean fixation map missing"):
        DrivingDataModule(str(root), input="baseline").setup("fit")
    DrivingDataModule(str(root), input="raw").setup("fit")  # raw needs no sidecar


def test_bad_options():
    with pytest.raises(ValueError, match="input"):
        DrivingDataModule("x", input="masked")
    with pytest.raises(ValueError, match="lam"):
        DrivingDataModule("x", input="soft", lam=2.0)
