"""DrivingDataModule: batch contract, the paper's mask equations on real sidecars, workers, bad sidecars."""

from __future__ import annotations

from types import SimpleNamespace

import h5py
import numpy as np
import pytest
import torch
from driving_helpers import write_attention, write_cil_root, write_mean_map

from gazeattn import masks
from gazeattn.data import driving_datamodule
from gazeattn.data.driving_batch import ModelBatchCollate, to_model_batch
from gazeattn.data.driving_datamodule import DrivingDataModule
from gazeattn.data.photometric import Photometric
from gazeattn.errors import DataError


@pytest.fixture()
def root(tmp_path):
    root = write_cil_root(tmp_path / "cil", train_files=2, val_files=1, rows=12)
    write_attention(root, "SeqTrain")
    write_attention(root, "SeqVal")
    write_mean_map(root)
    return root


def _first_batch(root, input, split="val", batch_size=4, loader_batch=False, **kw):
    """The first batch of a loader, as the agents see it (after `on_after_batch_transfer`) or as the loader
    delivers it to a device (uint8)."""
    kw = {"convert_on": "device", **kw} if loader_batch else kw
    dm = DrivingDataModule(str(root), input=input, batch_size=batch_size, num_workers=0, **kw)
    dm.setup("fit")
    batch = next(iter(dm.val_dataloader() if split == "val" else dm.train_dataloader()))
    return batch if loader_batch else dm.on_after_batch_transfer(batch, 0)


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
    assert "image_masked" not in batch and "attention" not in batch
    assert batch["image"].is_contiguous(memory_format=torch.channels_last)


@pytest.mark.parametrize("input", ["raw", "hard", "soft", "baseline", "dual"])
def test_loader_batches_hold_the_stored_bytes(root, input):
    """The loaders deliver uint8 frames (and the maps where the input masks with them); masks come after."""
    batch = _first_batch(root, input, loader_batch=True)
    rgb, _, att = _source(root)
    assert batch["image"].dtype == torch.uint8 and batch["image"].shape == (4, 3, 88, 200)
    assert batch["image"].is_contiguous(memory_format=torch.channels_last)
    assert torch.equal(batch["image"], torch.from_numpy(rgb.astype(np.uint8)).permute(0, 3, 1, 2))
    if input in ("hard", "soft", "dual"):
        assert batch["attention"].dtype == torch.uint8 and torch.equal(batch["attention"].double(), torch.from_numpy(att))
    else:
        assert "attention" not in batch
    with pytest.raises(ValueError, match="image: expected the loader's uint8 frames"):
        to_model_batch({**batch, "image": batch["image"].float()}, input, mean_map=torch.ones(88, 200))


def test_model_batch_needs_its_maps(root):
    batch = _first_batch(root, "raw", loader_batch=True)
    with pytest.raises(ValueError, match="'hard' needs the batch's attention maps"):
        to_model_batch(batch, "hard")
    with pytest.raises(ValueError, match="'baseline' needs the mean fixation map"):
        to_model_batch(batch, "baseline")
    with pytest.raises(ValueError, match="input: expected one of raw, hard"):
        to_model_batch(batch, "masked")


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


def test_conversion_runs_in_the_loader_on_a_cpu_and_on_the_device_else(root, monkeypatch):
    dm = DrivingDataModule(str(root), input="dual", batch_size=4, num_workers=0)
    dm.setup("fit")
    assert dm.converts_in_loader()  # no trainer: the loaders deliver the agents' batches
    assert next(iter(dm.val_dataloader()))["image_masked"].dtype == torch.float32
    threads = torch.get_num_threads()
    try:
        for device, cores, in_loader in (("cpu", 1, True), ("cpu", 2, False), ("cuda", 1, False), ("mps", 1, False)):
            torch.set_num_threads(cores)  # on a CPU: in the loader while the training leaves the workers a core
            monkeypatch.setattr(driving_datamodule, "available_cores", lambda: 2)
            dm.trainer = SimpleNamespace(strategy=SimpleNamespace(root_device=torch.device(device)))
            assert dm.converts_in_loader() is in_loader, (device, cores)
    finally:
        torch.set_num_threads(threads)
    assert next(iter(dm.val_dataloader()))["image"].dtype == torch.uint8  # for a cuda trainer
    dm.hparams.convert_on = "loader"
    assert dm.converts_in_loader()
    dm.trainer = None
    dm.hparams.convert_on = "device"
    assert not dm.converts_in_loader()
    with pytest.raises(ValueError, match="convert_on"):
        DrivingDataModule(str(root), convert_on="gpu")


@pytest.mark.parametrize("input, augment, convert_on", [("raw", True, "loader"), ("dual", False, "loader"),
                                                        ("raw", False, "device"), ("soft", True, "device")])
def test_workers_give_the_same_batches(root, input, augment, convert_on):
    kw = {"input": input, "batch_size": 5, "augment": augment, "convert_on": convert_on}
    dm0 = DrivingDataModule(str(root), num_workers=0, **kw)
    dm2 = DrivingDataModule(str(root), num_workers=2, **kw)
    dm0.setup("fit")
    dm2.setup("fit")
    for a, b in zip(dm0.train_dataloader(), dm2.train_dataloader(), strict=True):  # same order, values, draws
        assert list(a) == list(b)
        for key in a:
            assert b[key].dtype == a[key].dtype and b[key].stride() == a[key].stride(), key
            assert torch.equal(a[key], b[key]), key
        assert b["image"].is_shared()  # the workers' batches reach this process in shared memory
        if convert_on == "device":  # one shared file per batch, every key a view of it
            assert len({t.untyped_storage().data_ptr() for t in b.values()}) == 1
            assert all(t.data_ptr() % 64 == 0 for t in b.values())


@pytest.mark.parametrize("convert_on", ["loader", "device"])
def test_workers_under_the_file_system_sharing_strategy(root, convert_on):
    """Batches built in workers also travel when torch shares tensors by file name (no memfd storages then)."""
    before = torch.multiprocessing.get_sharing_strategy()
    torch.multiprocessing.set_sharing_strategy("file_system")
    try:
        dm0 = DrivingDataModule(str(root), input="dual", batch_size=5, num_workers=0, convert_on=convert_on)
        dm2 = DrivingDataModule(str(root), input="dual", batch_size=5, num_workers=2, convert_on=convert_on)
        dm0.setup("fit")
        dm2.setup("fit")
        for a, b in zip(dm0.train_dataloader(), dm2.train_dataloader(), strict=True):
            assert all(torch.equal(a[key], b[key]) for key in a)
    finally:
        torch.multiprocessing.set_sharing_strategy(before)


@pytest.mark.parametrize("convert_on", ["loader", "device"])
def test_workers_without_memfd(root, convert_on, monkeypatch):
    """Where os.memfd_create is missing (not Linux), worker batches go through torch's shared memory instead."""
    monkeypatch.delattr("os.memfd_create")  # the forked workers inherit the patch
    kw = {"input": "dual", "batch_size": 5, "convert_on": convert_on}
    dm0, dm2 = DrivingDataModule(str(root), num_workers=0, **kw), DrivingDataModule(str(root), num_workers=2, **kw)
    dm0.setup("fit")
    dm2.setup("fit")
    for a, b in zip(dm0.train_dataloader(), dm2.train_dataloader(), strict=True):
        assert list(a) == list(b) and all(torch.equal(a[key], b[key]) for key in a)
        assert b["image"].is_shared()


@pytest.fixture()
def mixed_root(tmp_path):
    """3 train files of 10 rows: NaN targets in rows 9 (file 0) and 10, 14 (file 1); varied maps, one all zero,
    float16 maps in file 2 (what `AttentionWriter(dtype: float16)` writes)."""
    root = write_cil_root(tmp_path / "cil", train_files=3, val_files=1, rows=10)
    for name, rows in (("data_00000.h5", [9]), ("data_00001.h5", [0, 4])):
        with h5py.File(root / "SeqTrain" / name, "r+") as f:
            t = f["targets"][()]
            t[rows, 2] = np.nan
            f["targets"][...] = t

    def maps(path, n):
        m = np.random.default_rng(int(path.stem[-1])).integers(0, 256, (n, 88, 200)).astype(np.uint8)
        m[5] = 0
        return (m / 255).astype(np.float16) if path.name == "data_00002.h5" else m

    write_attention(root, "SeqTrain", maps_for=maps)
    write_attention(root, "SeqVal")
    write_mean_map(root)
    return root


@pytest.mark.parametrize("input", ["raw", "hard", "soft", "baseline", "dual", "dual_raw"])
def test_batched_fetch_gives_the_per_item_batches(mixed_root, input):
    dm = DrivingDataModule(str(mixed_root), input=input, lam=0.3, batch_size=8, num_workers=0)
    with pytest.warns(UserWarning, match="3 frames with NaN targets skipped"):
        dm.setup("fit")
    ds = dm.datasets["train"]
    assert len(ds) == 27 and 9 not in ds.items and 10 not in ds.items and 14 not in ds.items
    ks = [20, 3, 8, 9, 26, 12, 0, 8, 17]  # across the three files and the skipped rows, unsorted, a repeat
    fetched = ds.__getitems__(ks)
    singles = [ds[k] for k in ks]
    assert len(fetched) == len(ks)
    for a, b in zip(fetched, singles, strict=True):  # still a sequence of the per-item samples
        assert list(a) == list(b)
        for key in a:
            assert np.asarray(a[key]).dtype == np.asarray(b[key]).dtype or key == "attention", key
            np.testing.assert_array_equal(a[key], b[key])
    batched, per_item = ds.collate(fetched), ds.collate(singles)
    assert list(batched) == list(per_item)
    for key, value in per_item.items():
        assert batched[key].dtype == value.dtype and batched[key].stride() == value.stride(), key
        assert torch.equal(batched[key], value), key
    assert torch.isfinite(batched["target"]).all()
    batched = dm.on_after_batch_transfer(batched, 0)
    in_loader = ModelBatchCollate(input, 0.3, dm.mean_map() if input == "baseline" else None)(fetched)
    assert list(in_loader) == list(batched)  # converted in the loader: the same values, dtypes, strides
    for key, value in batched.items():
        assert in_loader[key].dtype == value.dtype and in_loader[key].stride() == value.stride(), key
        assert torch.equal(in_loader[key], value), key
    # the frames and masks frame by frame, as the loader computed them before batching: bit for bit
    frames = [s["image"].astype(np.float32) * np.float32(1 / 255) for s in singles]
    masked = {"raw": lambda f, s: f, "hard": lambda f, s: masks.hard(f, s["attention"]),
              "soft": lambda f, s: masks.soft(f, s["attention"], 0.3), "dual": lambda f, s: f, "dual_raw": lambda f, s: f,
              "baseline": lambda f, s: masks.baseline(f, dm.mean_map())}[input]
    want = np.stack([masked(f, s) for f, s in zip(frames, singles, strict=True)])
    assert torch.equal(batched["image"], torch.from_numpy(want).permute(0, 3, 1, 2))
    if input == "dual":
        want = np.stack([masks.hard(f, s["attention"]) for f, s in zip(frames, singles, strict=True)])
        assert torch.equal(batched["image_masked"], torch.from_numpy(want).permute(0, 3, 1, 2))
    if input == "dual_raw":  # the capacity control: the raw frames on both stacks, no attention read
        assert "attention" not in fetched.arrays
        assert torch.equal(batched["image_masked"], batched["image"])
        assert torch.equal(in_loader["image_masked"], in_loader["image"])


def test_loaders_use_the_batched_fetch_in_their_order(mixed_root, monkeypatch):
    dm = DrivingDataModule(str(mixed_root), input="dual", batch_size=8, num_workers=0)
    with pytest.warns(UserWarning):
        dm.setup("fit")
    ds = dm.datasets["train"]
    calls = []
    fetch = ds.__getitems__
    monkeypatch.setattr(ds, "__getitems__", lambda ks: calls.append(list(ks)) or fetch(ks))
    loader = dm.train_dataloader()
    order = list(loader.sampler)
    for b, batch in enumerate(loader):
        want = dm.on_after_batch_transfer(ds.collate([ds[k] for k in order[8 * b : 8 * (b + 1)]]), 0)
        assert list(batch) == list(want)
        for key in want:
            assert torch.equal(batch[key], want[key]), (b, key)
    assert b == 3 and calls == [order[i : i + 8] for i in range(0, 27, 8)]  # one call per batch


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


def test_train_files_takes_the_training_splits_first_files_and_leaves_the_others_whole(tmp_path):
    """train_files N: the first N files of SeqTrain in their sorted order (a smaller set inside every larger one),
    with their attention maps; the val and test splits whole; more files than the split holds: one line naming it."""
    root = write_cil_root(tmp_path / "cil", train_files=4, val_files=2, rows=6)
    (root / "SeqTrain" / "data_00003.h5").rename(root / "SeqTrain" / "data_00010.h5")  # numeric, not by name
    write_attention(root, "SeqTrain")
    write_attention(root, "SeqVal")
    targets = {}
    for n in (1, 3, None):
        dm = DrivingDataModule(str(root), input="dual", train_files=n, batch_size=4, num_workers=0)
        dm.setup("fit")
        dm.setup("test")
        train = dm.datasets["train"]
        assert [p.name for p in train.index.files] == ["data_00000.h5", "data_00001.h5", "data_00002.h5",
                                                      "data_00010.h5"][: n or 4]
        assert dm.train_frames() == len(train) == 6 * (n or 4)
        assert len(dm.datasets["val"]) == len(dm.datasets["test"]) == 12
        assert train.attention.batch(np.arange(len(train))).shape == (6 * (n or 4), 88, 200)
        targets[n] = train.index.target
    np.testing.assert_array_equal(targets[3][:6], targets[1])  # nested: the smaller set is the larger's start
    np.testing.assert_array_equal(targets[None][:18], targets[3])
    assert DrivingDataModule(str(root), batch_size=4, num_workers=0).train_frames() is None  # before setup
    with pytest.raises(DataError, match=r"^\S*SeqTrain: train_files: the first 5 files asked for, but the split "
                                        r"holds only 4 data_\*\.h5 files$"):
        DrivingDataModule(str(root), train_files=5, num_workers=0).setup("fit")
    DrivingDataModule(str(root), train_files=5, num_workers=0).setup("test")  # the test split is whole
    with pytest.raises(ValueError, match="train_files: expected >= 1 or null"):
        DrivingDataModule(str(root), train_files=0)


def test_val_files_hold_the_training_splits_last_files_out_for_validation(tmp_path):
    """val_files K: validation is SeqTrain's last K files (with their attention maps), never trained on whatever
    train_files says; the test split stays SeqVal; too many files held out or asked for: one line naming them."""
    root = write_cil_root(tmp_path / "cil", train_files=5, val_files=2, rows=6)
    write_attention(root, "SeqTrain")
    write_attention(root, "SeqVal")
    for n in (2, None):
        dm = DrivingDataModule(str(root), input="hard", train_files=n, val_files=2, batch_size=4, num_workers=0)
        dm.setup("fit")
        dm.setup("test")
        train, val = dm.datasets["train"], dm.datasets["val"]
        assert [p.name for p in train.index.files] == ["data_00000.h5", "data_00001.h5", "data_00002.h5"][: n or 3]
        assert [p.name for p in val.index.files] == ["data_00003.h5", "data_00004.h5"]
        assert dm.train_frames() == 6 * (n or 3) and len(val) == 12
        assert [p.parent.name for p in dm.datasets["test"].index.files] == ["SeqVal", "SeqVal"]
        assert val.attention.batch(np.arange(len(val))).shape == (12, 88, 200)
        assert len(next(iter(dm.val_dataloader()))["target"]) == 4
    with pytest.raises(DataError, match=r"train_files: the first 4 files .* only 3 .*besides the 2 held out"):
        DrivingDataModule(str(root), train_files=4, val_files=2, num_workers=0).setup("fit")
    with pytest.raises(DataError, match=r"SeqTrain.*val_files: 5 files to hold out .* holds 5"):
        DrivingDataModule(str(root), val_files=5, num_workers=0).setup("fit")
    with pytest.raises(ValueError, match="val_files"):
        DrivingDataModule(str(root), val_files=-1)



def test_augmentation_off_by_default_and_changes_frames_when_on(root):
    plain = _first_batch(root, "raw", split="val")
    dm = DrivingDataModule(str(root), batch_size=4, num_workers=0, augment=True)
    dm.setup("fit")
    assert dm.datasets["val"].augment is None and dm.datasets["train"].augment is not None
    torch.testing.assert_close(plain["image"], _first_batch(root, "raw", split="val")["image"])
    frame = np.full((88, 200, 3), 120, np.uint8)
    aug = Photometric(p=1.0)
    out = aug(frame, 7)
    assert out.shape == frame.shape and out.dtype == np.uint8 and not np.array_equal(out, frame)
    np.testing.assert_array_equal(aug(frame, 7), out)  # a function of (seed, key), not of what ran before
    assert not np.array_equal(aug(frame, 8), out) and not np.array_equal(Photometric(p=1.0, seed=1)(frame, 7), out)


def test_augmented_samples_follow_their_keys(root):
    dm = DrivingDataModule(str(root), input="dual", batch_size=4, num_workers=0, augment=True)
    dm.setup("fit")
    ds, n = dm.datasets["train"], len(dm.datasets["train"])
    keys = list(dm.train_dataloader().sampler)
    assert sorted(k % n for k in keys) == list(range(n))
    ks = [3, n + 3, 2 * n + 5, 5]  # one sample in epochs 0, 1, 2: the same row, other draws
    batched, single = ds.collate(ds.__getitems__(ks)), ds.collate([ds[k] for k in ks])
    for key in single:
        assert torch.equal(batched[key], single[key]), key
    assert torch.equal(batched["target"][0], batched["target"][1])
    assert not torch.equal(batched["image"][0], batched["image"][1])
    again = ds.collate(ds.__getitems__(ks[::-1]))  # another order, another process: the same frames
    assert torch.equal(again["image"].flip(0), batched["image"])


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
