"""CoRL2017 CIL HDF5 reader: index, speed scaling, commands, episodes across files, lazy handles, bad input."""

from __future__ import annotations

import pickle

import h5py
import numpy as np
import pytest
from driving_helpers import write_cil_split

from gazeattn.data.cil_hdf5 import CILFrames, episode_starts, index_split, row_offsets
from gazeattn.errors import DataError


def test_index_columns_speed_and_commands(tmp_path):
    paths = write_cil_split(tmp_path, n_files=3, rows=20, episode_rows=30)
    index = index_split(tmp_path, speed_factor=25.0)
    assert len(index) == 60 and list(index.rows) == [20, 20, 20]
    with h5py.File(paths[1], "r") as f:
        t = f["targets"][()]
    i = 20 + 7  # file 1, row 7
    assert index.file[i] == 1 and index.row[i] == 7
    np.testing.assert_allclose(index.speed[i], t[7, 10] / 3.6 / 25.0, rtol=1e-6)
    np.testing.assert_allclose(index.target[i], [t[7, 0], t[7, 1], t[7, 2], t[7, 10] / 90.0], rtol=1e-6)
    expected = {2.0: 0, 3.0: 1, 4.0: 2, 5.0: 3, 0.0: 4}[float(t[7, 24])]
    assert index.command[i] == expected
    assert set(index.command.tolist()) <= {0, 1, 2, 3, 4}


def test_speed_factor_divides(tmp_path):
    write_cil_split(tmp_path, n_files=1)
    a, b = index_split(tmp_path, speed_factor=10.0), index_split(tmp_path, speed_factor=40.0)
    np.testing.assert_allclose(a.speed, 4 * b.speed, rtol=1e-6)


def test_episodes_reconstructed_across_files(tmp_path):
    write_cil_split(tmp_path, n_files=4, rows=20, episode_rows=30)  # episodes 0..29, 30..59, 60..79
    index = index_split(tmp_path)
    assert index.episode.tolist() == (np.arange(80) // 30).tolist()
    assert index.episode_start[45] == 30 and index.episode_start[29] == 0 and index.episode_start[79] == 60


def test_episode_starts_time_and_position_rules():
    t = np.array([0, 100, 200, 300, 5000, 5100, 0, 100, 200], float)
    pos = np.zeros((9, 2))
    pos[8] = [50, 0]  # a teleport without a time jump
    starts = episode_starts(t, pos, gap_factor=3.0, max_jump=10.0)
    assert np.flatnonzero(starts).tolist() == [0, 4, 6, 8]
    # time not recorded (all zero): only positions decide
    assert np.flatnonzero(episode_starts(np.zeros(9), pos, 3.0, 10.0)).tolist() == [0, 8]


def test_lazy_handles_read_rows_and_pickle(tmp_path):
    paths = write_cil_split(tmp_path, n_files=2, rows=10, hires=(64, 96))
    index = index_split(tmp_path)
    frames = CILFrames(index)
    assert index.has_hires
    with h5py.File(paths[1], "r") as f:
        np.testing.assert_array_equal(frames.rgb(13), f["rgb"][3])
        np.testing.assert_array_equal(frames.hires(13), f["rgb_hires"][3])
    clone = pickle.loads(pickle.dumps(frames))
    assert clone.handles._files == {}  # handles never travel to another process
    np.testing.assert_array_equal(clone.rgb(0), frames.rgb(0))


def test_nan_rows_are_counted_and_skipped(tmp_path):
    paths = write_cil_split(tmp_path, n_files=2, rows=10)
    with h5py.File(paths[1], "r+") as f:
        t = f["targets"][()]
        t[[2, 5], 1] = np.nan
        t[7, 24] = np.nan
        f["targets"][...] = t
    with pytest.warns(UserWarning, match="3 frames with NaN targets skipped, in 1 files"):
        index = index_split(tmp_path)
    assert np.flatnonzero(~index.valid).tolist() == [12, 15, 17]


def test_bad_files_name_the_file(tmp_path):
    paths = write_cil_split(tmp_path / "trunc", n_files=2, rows=10)
    data = paths[1].read_bytes()
    paths[1].write_bytes(data[: len(data) // 3])
    with pytest.raises(DataError, match=r"data_00001\.h5: not a readable HDF5 file"):
        index_split(tmp_path / "trunc")

    paths = write_cil_split(tmp_path / "cols", n_files=1, rows=10)
    with h5py.File(paths[0], "r+") as f:
        del f["targets"]
        f["targets"] = np.zeros((10, 20), np.float32)
    with pytest.raises(DataError, match=r"data_00000\.h5: 'targets' must be \(N, >= 25\) columns"):
        index_split(tmp_path / "cols")

    paths = write_cil_split(tmp_path / "rgb", n_files=1, rows=10)
    with h5py.File(paths[0], "r+") as f:
        del f["rgb"]
        f["rgb"] = np.zeros((10, 88, 100, 3), np.uint8)
    with pytest.raises(DataError, match=r"data_00000\.h5: 'rgb' must be uint8 \(N, 88, 200, 3\)"):
        index_split(tmp_path / "rgb")

    with pytest.raises(DataError, match="no data_"):
        (tmp_path / "empty").mkdir()
        index_split(tmp_path / "empty")


@pytest.mark.parametrize("layout", ["contiguous", "chunk per row", "gzip chunks"])
def test_batch_reads_equal_row_reads_in_every_layout(tmp_path, layout):
    paths = write_cil_split(tmp_path, n_files=3, rows=10)
    if layout != "contiguous":  # rewrite rgb as the synthetic world and the attention writer store frames
        for path in paths:
            with h5py.File(path, "r+") as f:
                rgb = f["rgb"][()]
                del f["rgb"]
                f.create_dataset("rgb", data=rgb, chunks=(1, 88, 200, 3),
                                 compression="gzip" if layout == "gzip chunks" else None)
    index = index_split(tmp_path)
    frames = CILFrames(index)
    with h5py.File(paths[0], "r") as f:
        offsets = row_offsets(f["rgb"], np.uint8)
    assert (offsets is None) == (layout == "gzip chunks")  # gzip: read through h5py
    order = np.array([25, 3, 12, 9, 10, 29, 0, 3])  # across file boundaries, unsorted, a repeat
    batch = frames.rgb_batch(order)
    assert batch.dtype == np.uint8 and batch.shape == (8, 88, 200, 3)
    for j, i in enumerate(order):
        np.testing.assert_array_equal(batch[j], frames.rgb(int(i)))
    clone = pickle.loads(pickle.dumps(frames))
    assert clone.handles._fds == {} and clone.handles._raw == {}  # descriptors never travel either
    np.testing.assert_array_equal(clone.rgb_batch(order), batch)


def test_row_offsets_refuses_other_dtypes_and_layouts(tmp_path):
    with h5py.File(tmp_path / "x.h5", "w") as f:
        f["u8"] = np.arange(24, dtype=np.uint8).reshape(4, 6)
        f.create_dataset("chunks2", data=np.zeros((4, 6), np.uint8), chunks=(2, 6))
        f.create_dataset("empty", shape=(4, 6), dtype=np.uint8, chunks=(1, 6))  # chunks never written
        f["big_endian"] = np.zeros((4, 6), ">f2")
    with h5py.File(tmp_path / "x.h5", "r") as f:
        assert row_offsets(f["u8"], np.uint8) is not None
        assert row_offsets(f["u8"], np.float32) is None
        assert row_offsets(f["chunks2"], np.uint8) is None
        assert row_offsets(f["empty"], np.uint8) is None
        assert row_offsets(f["big_endian"], np.dtype(">f2")) is None


def test_batch_read_of_a_truncated_file_names_it(tmp_path):
    paths = write_cil_split(tmp_path, n_files=2, rows=10)
    frames = CILFrames(index_split(tmp_path))
    frames.rgb_batch(np.array([1, 15]))  # handles and descriptors open
    data = paths[1].read_bytes()
    paths[1].write_bytes(data[: len(data) // 2])
    with pytest.raises(DataError, match=r"data_00001\.h5: 'rgb' row 9 unreadable"):
        frames.rgb_batch(np.array([1, 19]))
