"""A gaze model trained on one real data set's fixture (DReyeVR) and tested on its own and the others' (BDD-A,
DADA-2000): one row per test data set in the checkpoint's run, the fixation-based metrics n/a where a data set has
no fixation points and measured where it has them, and Table I with the data-set column."""

import csv
import json

import pytest
import yaml
from dataset_fixtures import write_bdda, write_dada_clip, write_dada_split, write_dreyevr

from gazeattn.cli import main
from gazeattn.runs import read_test_scores

SIZES = ["--full_size", "32", "--coarse_size", "16", "--sigma", "2.0", "--window", "1", "--compression", "null"]
FIXATION_METRICS = ("nss", "ig", "auc")


def _prepare(tmp_path):
    caches = {name: tmp_path / f"cache_{name}" for name in ("dreyevr", "bdda", "dada")}
    for rec, seed in (("rec1", 0), ("rec2", 1)):
        write_dreyevr(tmp_path / "dreyevr", rec, n=8, seed=seed)
    splits = json.dumps({"train": ["*"], "test": ["*rec2"]})
    assert main(["prepare", "--root", str(tmp_path / "dreyevr"), "--cache", str(caches["dreyevr"]), "--reader",
                 "dreyevr", "--splits", splits, *SIZES]) == 0  # fmt: skip
    write_bdda(tmp_path / "bdda", "training", 2, seconds=0.3)
    write_bdda(tmp_path / "bdda", "test", 5, seconds=0.3)
    assert main(["prepare", "--root", str(tmp_path / "bdda"), "--cache", str(caches["bdda"]), "--reader", "bdda",
                 *SIZES]) == 0  # fmt: skip
    for clip in (1, 2):
        write_dada_clip(tmp_path / "dada" / "1" / f"{clip:03d}", n=8, seed=clip)
    write_dada_split(tmp_path / "dada", train=[(1, 1)], val=[], test=[(1, 2)])
    assert main(["prepare", "--root", str(tmp_path / "dada"), "--cache", str(caches["dada"]), "--reader", "dada",
                 *SIZES]) == 0  # fmt: skip
    return caches


def _config(tmp_path, cache, version):
    config = {
        "seed_everything": 0,
        "trainer": {
            "max_steps": 2, "limit_val_batches": 1, "num_sanity_val_steps": 0, "enable_progress_bar": False,
            "enable_model_summary": False,
            "logger": {"class_path": "lightning.pytorch.loggers.TensorBoardLogger",
                       "init_args": {"save_dir": str(tmp_path / "logs"), "name": "gaze", "version": version}},
            "callbacks": [{"class_path": "lightning.pytorch.callbacks.ModelCheckpoint", "init_args": {"save_last": True}}],
        },
        "model": {"class_path": "gazeattn.tasks.saliency.SaliencyTask", "init_args": {"lr": 1e-3, "model": {
            "class_path": "gazeattn.models.dreyeve.SaliencyBranch",
            "init_args": {"domain": "rgb", "frames": 4, "coarse_size": 16, "full_size": 32, "crop_size": 16,
                          "width": 0.125}}}},
        "data": {"class_path": "gazeattn.data.gaze_datamodule.GazeDataModule",
                 "init_args": {"cache": str(cache), "clip_length": 4, "batch_size": 2, "domains": "rgb"}},
    }  # fmt: skip
    path = tmp_path / f"{version}.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


def _row(path):
    with open(path, newline="") as f:
        (row,) = list(csv.DictReader(f))
    return row


def test_trained_on_dreyevr_tested_on_bdda_and_dada(tmp_path, capsys):
    caches = _prepare(tmp_path)
    assert main(["fit", "--config", str(_config(tmp_path, caches["dreyevr"], "train_dreyevr"))]) == 0
    run = tmp_path / "logs" / "gaze" / "train_dreyevr"
    ckpt = run / "checkpoints" / "last.ckpt"
    for name in ("dreyevr", "bdda", "dada"):  # one checkpoint, tested on each data set's test split
        config = _config(tmp_path, caches[name], f"test_on_{name}")  # the test's own log folder ...
        assert main(["test", "--config", str(config), "--ckpt_path", str(ckpt)]) == 0
    # ... its rows in the checkpoint's run: the training data set's as table1_row.csv, one file per other one
    assert sorted(p.name for p in run.glob("table1_row*")) == [
        "table1_row.bdda.csv", "table1_row.bdda.md", "table1_row.csv", "table1_row.dada.csv", "table1_row.dada.md",
        "table1_row.md"]
    rows = {"dreyevr": _row(run / "table1_row.csv"), **{n: _row(run / f"table1_row.{n}.csv") for n in ("bdda", "dada")}}
    assert {n: r["dataset"] for n, r in rows.items()} == {"dreyevr": "dreyevr", "bdda": "bdda", "dada": "dada"}
    scores = {"dreyevr": read_test_scores(run), **{n: read_test_scores(run, n) for n in ("bdda", "dada")}}
    for name, row in rows.items():  # each row's frames beside it: their mean is the row
        assert len(scores[name]["kld"]) == int(row["frames"]) > 0
        assert scores[name]["kld"].mean() == pytest.approx(float(row["kld"]), rel=1e-5)
    assert scores["bdda"]["episodes"].tolist() == ["bdda_5"]  # the test split of the BDD-A fixture
    # BDD-A ships no fixation points: NSS, IG and AUC-Judd are not computed (n/a), KLD and CC are
    assert all(rows["bdda"][m] == "nan" for m in FIXATION_METRICS)
    assert float(rows["bdda"]["kld"]) > 0 and (run / "table1_row.bdda.md").read_text().count("n/a") >= 6
    # DADA-2000's fixation files give them
    assert all(rows["dada"][m] not in ("", "nan") for m in FIXATION_METRICS)
    assert 0 <= float(rows["dada"]["auc"]) <= 1

    # Table I of the run: a row per test data set, the data set in its column
    out = tmp_path / "table1.md"
    capsys.readouterr()
    assert main(["table1", "--runs", f"[{run}]", "--out", str(out)]) == 0
    lines = [line for line in out.read_text().splitlines() if line.startswith("| SaliencyBranch | ")]
    assert [line.split("|")[-2].strip() for line in lines[:3]] == ["dreyevr", "bdda", "dada"]
    assert out.read_text().splitlines()[2].endswith("| test data |")
    with open(out.with_suffix(".csv"), newline="") as f:
        assert [r["dataset"] for r in csv.DictReader(f)] == ["dreyevr", "bdda", "dada"]
