"""SaliencyTask: metrics on all and driving frames, Table I rows, the CLI fit/test path, image logging, configs."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
import torch
import yaml
from gaze_data_helpers import write_dreyeve
from lightning.pytorch import LightningDataModule, Trainer
from saliency_helpers import DEMO, TinyGazeDataModule, make_batch

from gazeattn.callbacks.saliency_images import grid
from gazeattn.cli import main
from gazeattn.data.gaze_datamodule import GazeDataModule
from gazeattn.data.prepare import prepare
from gazeattn.metrics.functional import cc, kld
from gazeattn.models.dreyeve import MultiBranch, SaliencyBranch
from gazeattn.models.gaze_model import GazeModel
from gazeattn.models.mean_map import MeanMap
from gazeattn.models.mlnet import MLNet
from gazeattn.overlays import blend as overlay
from gazeattn.runs import read_test_scores
from gazeattn.tasks.saliency import SaliencyTask

ROOT = Path(__file__).resolve().parents[1]


class DrivingOracle(GazeModel):
    """Predicts the target on driving frames and a uniform map on the others."""

    def __init__(self):
        super().__init__()
        self.scale = torch.nn.Parameter(torch.ones(()))

    def forward(self, batch):
        uniform = torch.full_like(batch["target"], 1.0 / batch["target"][0].numel())
        keep = batch["driving"][:, None, None]
        return {"full": self.scale * torch.where(keep, batch["target"], uniform)}


def _trainer(tmp_path, **kwargs) -> Trainer:
    return Trainer(
        default_root_dir=tmp_path,
        logger=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        **kwargs,
    )


def test_test_metrics_split_all_and_driving_frames_and_write_the_row(tmp_path):
    data = TinyGazeDataModule(samples=8, batch_size=3)
    task = SaliencyTask(DrivingOracle(), name="oracle")
    (result,) = _trainer(tmp_path).test(task, data)
    target = data.data["target"]
    pred = DrivingOracle()(data.data)["full"].detach()
    driving = data.data["driving"]
    assert result["test_driving/kld"] == pytest.approx(float(kld(pred, target)[driving].mean()), abs=1e-5)
    assert result["test_driving/kld"] < 1e-5 and result["test_driving/cc"] == pytest.approx(1.0, abs=1e-5)
    assert result["test/kld"] == pytest.approx(float(kld(pred, target).mean()), rel=1e-5)
    assert result["test/cc"] == pytest.approx(float(cc(pred, target).mean()), rel=1e-5)
    assert result["test/kld"] > 0.5  # the uniform half is far from the targets
    with open(tmp_path / "table1_row.csv") as f:
        (row,) = list(csv.DictReader(f))
    assert row["model"] == "oracle" and row["frames"] == "8" and row["driving_frames"] == "4"
    assert float(row["kld"]) == pytest.approx(result["test/kld"], rel=1e-6)
    assert float(row["cc_driving"]) == pytest.approx(result["test_driving/cc"], rel=1e-6)
    assert float(row["auc"]) == pytest.approx(result["test/auc"], rel=1e-6)
    assert "| oracle |" in (tmp_path / "table1_row.md").read_text()
    scores = read_test_scores(tmp_path)  # each test frame, in the loader's order: the row is their means
    assert scores["kld"].tolist() == pytest.approx(kld(pred, target).tolist(), abs=1e-6)
    assert scores["driving"].tolist() == driving.tolist() and scores["command"].tolist() == [0, 1, 2, 3, 4, 0, 1, 2]
    assert scores["kld"].mean() == pytest.approx(float(row["kld"]), rel=1e-6)
    assert scores["cc"][scores["driving"]].mean() == pytest.approx(float(row["cc_driving"]), rel=1e-6)
    assert scores["episode"].tolist() == [-1] * 8 and len(scores["episodes"]) == 0  # the DataModule names none


def test_test_scores_name_each_frame_of_a_gaze_cache(tmp_path):
    """On a prepared cache the test frames carry their episode and frame index (what pairs two models' frames)."""
    write_dreyeve(tmp_path / "dr", 1, n=4)  # training: the mean map
    write_dreyeve(tmp_path / "dr", 40, n=6)
    write_dreyeve(tmp_path / "dr", 41, n=5, empty=(3,))
    cache = tmp_path / "cache"
    prepare(root=str(tmp_path / "dr"), cache=str(cache), reader="dreyeve", full_size=32, coarse_size=16, sigma=2.0,
            flow_scale=2.0)
    data = GazeDataModule(str(cache), clip_length=2, batch_size=3, test=["dreyeve_4*"])
    _trainer(tmp_path).test(SaliencyTask(MeanMap(full_size=32)), data)
    scores = read_test_scores(tmp_path)
    assert list(scores["episodes"]) == ["dreyeve_40", "dreyeve_41"]
    # t >= clip_length - 1 and not empty: 1..5 of episode 40, 1, 2, 4 of 41
    assert list(zip(scores["episode"].tolist(), scores["frame"].tolist(), strict=True)) == [
        (0, 1), (0, 2), (0, 3), (0, 4), (0, 5), (1, 1), (1, 2), (1, 4)]


def test_mean_map_has_no_training_and_zero_information_gain(tmp_path):
    data = TinyGazeDataModule(samples=8, batch_size=4)
    task = SaliencyTask(MeanMap(full_size=64))
    trainer = _trainer(tmp_path, max_steps=2)
    trainer.fit(task, data)  # nothing to optimise: the steps are skipped, a checkpoint is still written
    torch.testing.assert_close(task.model.mean, data.mean_map())
    (result,) = trainer.test(task, data)
    mean = data.mean_map().expand(8, -1, -1)
    assert result["test/kld"] == pytest.approx(float(kld(mean, data.data["target"]).mean()), rel=1e-5)
    assert result["test/ig"] == 0.0
    assert task.configure_optimizers() is None


def test_the_task_uses_the_models_own_loss_or_the_dreyeve_kl():
    batch = make_batch(2)
    mlnet = MLNet(full_size=64, width=0.125)
    task = SaliencyTask(mlnet)
    out = task(batch)
    assert float(task.loss(out, batch)) == pytest.approx(float(mlnet.loss(out, batch)))
    branch = SaliencyTask(SaliencyBranch("rgb", **DEMO))
    out = branch(batch)
    expected = kld(out["full"], batch["target"]).mean() + kld(out["crop"], batch["target_crop"]).mean()
    assert float(branch.loss(out, batch)) == pytest.approx(float(expected), rel=1e-6)


def test_plateau_scheduler_on_val_kld():
    conf = SaliencyTask(MLNet(full_size=64, width=0.125), lr=3e-4, plateau_patience=2).configure_optimizers()
    assert conf["optimizer"].param_groups[0]["lr"] == 3e-4
    scheduler = conf["lr_scheduler"]["scheduler"]
    assert conf["lr_scheduler"]["monitor"] == "val/kld"
    assert isinstance(scheduler, torch.optim.lr_scheduler.ReduceLROnPlateau)
    assert scheduler.factor == 0.5 and scheduler.patience == 2 and scheduler.min_lrs == [1e-6]


class _NoMeanMap(LightningDataModule):
    def test_dataloader(self):
        return TinyGazeDataModule().test_dataloader()


def test_a_datamodule_without_mean_map_is_refused(tmp_path):
    with pytest.raises(ValueError, match="mean_map"):
        _trainer(tmp_path).test(SaliencyTask(MeanMap(64)), _NoMeanMap())


def test_overlays_blend_frames_with_jet_maps():
    frames = torch.zeros(2, 3, 4, 5)
    maps = torch.zeros(2, 4, 5)
    maps[:, 1, 2] = 3.0
    out = overlay(frames, maps)
    torch.testing.assert_close(out[0, :, 1, 2], torch.tensor([0.25, 0.0, 0.0]))  # 0.5 * jet(1) = dark red
    torch.testing.assert_close(out[1, :, 0, 0], torch.tensor([0.0, 0.0, 0.25]))  # 0.5 * jet(0) = dark blue
    image = grid(frames, maps, maps, pad=2)
    assert image.shape == (3, 2 * 6, 2 * 7)
    torch.testing.assert_close(image[:, :4, :5], out[0])
    torch.testing.assert_close(image[:, 6:10, 7:12], out[1])


def _config(tmp_path: Path, model: dict, name: str, steps: int = 3) -> Path:
    config = {
        "seed_everything": 0,
        "trainer": {
            "max_steps": steps,
            "enable_progress_bar": False,
            "enable_model_summary": False,
            "logger": {
                "class_path": "lightning.pytorch.loggers.TensorBoardLogger",
                "init_args": {"save_dir": str(tmp_path / "logs"), "name": "gaze", "version": name},
            },
            "callbacks": [
                {
                    "class_path": "gazeattn.callbacks.saliency_images.SaliencyImages",
                    "init_args": {"num_images": 2},
                },
                {
                    "class_path": "lightning.pytorch.callbacks.ModelCheckpoint",
                    "init_args": {"save_last": True},
                },
            ],
        },
        "model": {
            "class_path": "gazeattn.tasks.saliency.SaliencyTask",
            "init_args": {"lr": 1e-3, "model": model},
        },
        "data": {
            "class_path": "saliency_helpers.TinyGazeDataModule",
            "init_args": {"samples": 8, "batch_size": 4},
        },
    }
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


def test_cli_fit_test_table1_and_fusion_from_the_checkpoints(tmp_path, capsys):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    runs = {}
    for domain in ("rgb", "flow"):
        branch = {
            "class_path": "gazeattn.models.dreyeve.SaliencyBranch",
            "init_args": {"domain": domain, **DEMO},
        }
        config = _config(tmp_path, branch, domain)
        assert main(["fit", "--config", str(config)]) == 0
        runs[domain] = tmp_path / "logs" / "gaze" / domain
        last = runs[domain] / "checkpoints" / "last.ckpt"
        assert last.is_file()
        assert main(["test", "--config", str(config), "--ckpt_path", str(last)]) == 0
        assert (runs[domain] / "table1_row.csv").is_file()
    events = EventAccumulator(str(runs["rgb"]), size_guidance={"images": 0})
    events.Reload()
    assert "val/overlays" in events.Tags()["images"] and "val/kld" in events.Tags()["scalars"]

    ckpts = {d: str(runs[d] / "checkpoints" / "last.ckpt") for d in runs}
    fusion = MultiBranch(checkpoints=ckpts, **DEMO)  # Lightning checkpoints load with weights_only=True
    state = torch.load(ckpts["flow"], weights_only=True)["state_dict"]
    torch.testing.assert_close(
        fusion.branches["flow"].refine.net[0].weight, state["model.refine.net.0.weight"]
    )
    fused = {"class_path": "gazeattn.models.dreyeve.MultiBranch", "init_args": {"checkpoints": ckpts, **DEMO}}
    assert main(["fit", "--config", str(_config(tmp_path, fused, "fusion", steps=2))]) == 0

    out = tmp_path / "table1.md"
    assert main(["table1", "--runs", f"[{runs['rgb']},{runs['flow']}]", "--out", str(out)]) == 0
    lines = out.read_text().splitlines()
    assert lines[2].startswith("| Network | D_KL all") and lines[6] == ""
    assert lines[4].startswith("| SaliencyBranch | ") and lines[5].startswith("| SaliencyBranch | ")
    # no intention-branched run to compare the others with; each run's driving against its traffic frames
    assert "(ref − it)" not in out.read_text()
    assert sum(line.startswith("| SaliencyBranch | 4 | 4 | ") for line in lines) == 2
    with open(out.with_suffix(".csv")) as f:
        rows = list(csv.DictReader(f))
    assert [r["frames"] for r in rows] == ["8.0", "8.0"]

    capsys.readouterr()
    assert main(["table1", "--runs", f"[{tmp_path / 'missing'}]", "--out", str(out)]) == 2
    assert "missing: no such run folder" in capsys.readouterr().err
    bad = {
        "class_path": "gazeattn.models.dreyeve.MultiBranch",
        "init_args": {"checkpoints": {"rgb": ckpts["flow"]}, **DEMO},
    }
    assert "weights do not fit" in _cli_error(["fit", "--config", str(_config(tmp_path, bad, "bad"))], capsys)


def _cli_error(argv: list[str], capsys) -> str:
    """The one-line error of a failing command (exit 2), also when jsonargparse wrapped it while building the model."""
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("gazeattn: error: "), err
    return err


