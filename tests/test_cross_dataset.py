"""A gaze model trained on one real data set's fixture (DReyeVR) and tested on the others' (BDD-A, DADA-2000):
the fixation-based metrics are n/a where a data set has no fixation points, and measured where it has them."""

import csv
import json
import shutil

import yaml
from dataset_fixtures import write_bdda, write_dada_clip, write_dada_split, write_dreyevr

from gazeattn.cli import main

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


def test_trained_on_dreyevr_tested_on_bdda_and_dada(tmp_path):
    caches = _prepare(tmp_path)
    assert main(["fit", "--config", str(_config(tmp_path, caches["dreyevr"], "train_dreyevr"))]) == 0
    ckpt = tmp_path / "logs" / "gaze" / "train_dreyevr" / "checkpoints" / "last.ckpt"
    rows = {}
    for name in ("bdda", "dada"):
        # results go to the tested checkpoint's run folder: one copy of the checkpoint per test data set
        run = tmp_path / "logs" / "gaze" / f"test_{name}"
        (run / "checkpoints").mkdir(parents=True)
        shutil.copy(ckpt, run / "checkpoints" / "last.ckpt")
        config = _config(tmp_path, caches[name], f"test_{name}")
        assert main(["test", "--config", str(config), "--ckpt_path", str(run / "checkpoints" / "last.ckpt")]) == 0
        with open(run / "table1_row.csv", newline="") as f:
            (rows[name],) = list(csv.DictReader(f))
        rows[name]["md"] = (run / "table1_row.md").read_text()
    # BDD-A ships no fixation points: NSS, IG and AUC-Judd are not computed (n/a), KLD and CC are
    assert all(rows["bdda"][m] == "nan" for m in FIXATION_METRICS)
    assert float(rows["bdda"]["kld"]) > 0 and rows["bdda"]["md"].count("n/a") >= 6
    # DADA-2000's fixation files give them
    assert all(rows["dada"][m] not in ("", "nan") for m in FIXATION_METRICS)
    assert 0 <= float(rows["dada"]["auc"]) <= 1
