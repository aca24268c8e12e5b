"""The gaze-guided agents (gazeattn.models.gaze_agents): each formula on hand-made tensors, each net's shapes and
inputs, train-only nets on raw batches, the gaze loss through AgentTask and the CLI, the `gaze` batch, and a
train-only agent in the loop with no gaze model."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
import yaml
from config_helpers import ROOT, fit_configs
from driving_helpers import write_attention, write_cil_root
from lightning.pytorch import Trainer
from torch import nn
from torch.utils.data import DataLoader

from gazeattn.cli import main
from gazeattn.data.driving_batch import ModelBatchCollate, to_model_batch
from gazeattn.data.driving_datamodule import DrivingDataModule
from gazeattn.driving.checkpoint_agent import CheckpointAgent, loop_input
from gazeattn.driving.loading import RunConfig
from gazeattn.errors import GazeattnError
from gazeattn.metrics.control import task_weighted_mse
from gazeattn.models import gaze_losses as L
from gazeattn.models.cil import CIL, ConvStack
from gazeattn.models.gaze_agents import AGILCIL, CGLCIL, GABRILCIL, GMDCIL, GRILCIL, ViSaRLCIL, run_stack
from gazeattn.tasks.agent import AgentTask

WIDTH = 0.0625
TRAIN_ONLY = (CGLCIL, GABRILCIL, GRILCIL)
ALL = (GMDCIL, AGILCIL, ViSaRLCIL, *TRAIN_ONLY)


def _batch(b: int = 4, seed: int = 0, attention: bool = True) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    batch = {"image": torch.rand(b, 3, 88, 200, generator=g), "image_masked": torch.rand(b, 3, 88, 200, generator=g),
             "speed": torch.rand(b, 1, generator=g), "command": torch.arange(b) % 5,
             "target": torch.rand(b, 4, generator=g)}
    if attention:
        yy, xx = torch.meshgrid(torch.arange(88.0), torch.arange(200.0), indexing="ij")
        centres = torch.rand(b, 2, generator=g) * torch.tensor([88.0, 200.0])
        maps = torch.exp(-((yy - centres[:, :1, None]) ** 2 + (xx - centres[:, 1:, None]) ** 2) / 200.0)
        batch["attention"] = (maps / maps.flatten(1).amax(1)[:, None, None])[:, None]
    return batch


def _one_hot(size: tuple[int, int], at: tuple[int, int], b: int = 1) -> torch.Tensor:
    m = torch.zeros(b, 1, *size)
    m[:, 0, at[0], at[1]] = 1.0
    return m


# GMD

def test_gmd_keep_probability_is_one_at_the_peak_and_0_3_elsewhere():
    keep = L.gmd_keep_probability(_one_hot((4, 5), (2, 3)), (4, 5), p=0.7)  # already the feature map's size
    want = torch.full((1, 1, 4, 5), 0.3)
    want[0, 0, 2, 3] = 1.0
    torch.testing.assert_close(keep, want, rtol=0, atol=1e-7)
    torch.testing.assert_close(L.gmd_keep_probability(torch.full((1, 1, 4, 5), 0.4), (4, 5)), torch.ones(1, 1, 4, 5))
    p = L.gmd_keep_probability(_batch(3)["attention"], (17, 45))  # resized from 88 x 200: still [0.3, 1] per sample
    assert p.shape == (3, 1, 17, 45)
    torch.testing.assert_close(p.flatten(1).amin(1), torch.full((3,), 0.3))
    torch.testing.assert_close(p.flatten(1).amax(1), torch.ones(3))


def test_gmd_normalises_each_sample_alone():
    """Per-sample min-max: a frame's keep probabilities do not depend on the other frames of its batch."""
    a = torch.zeros(1, 1, 4, 5)
    a[0, 0, 1, 1], a[0, 0, 2, 2] = 0.5, 0.25  # min 0, max 0.5: g = 1 and 0.5 there
    b = torch.full((1, 1, 4, 5), 0.8)
    b[0, 0, 0, 0] = 1.0
    keep = L.gmd_keep_probability(torch.cat([a, b]), (4, 5))
    assert keep[0, 0, 1, 1] == pytest.approx(1.0) and keep[0, 0, 2, 2] == pytest.approx(0.7 * 0.5 + 0.3)
    assert keep[0, 0, 0, 0] == pytest.approx(0.3) and keep[1, 0, 0, 0] == pytest.approx(1.0)
    assert keep[1, 0, 3, 4] == pytest.approx(0.3)
    torch.testing.assert_close(keep[1:], L.gmd_keep_probability(b, (4, 5)))


def test_gaze_dropout_draws_one_mask_per_location_without_rescaling():
    torch.manual_seed(0)
    h = torch.rand(2, 6, 50, 60) + 0.5
    keep = torch.full((2, 1, 50, 60), 0.3)
    keep[:, :, :10] = 1.0
    keep[:, :, 10:20] = 0.0
    out = L.gaze_dropout(h, keep, training=True)
    mask = out / h
    assert torch.all((mask == 0) | (mask == 1))  # kept features unscaled (no 1 / P)
    assert torch.equal(mask, mask[:, :1].expand_as(mask))  # one draw per location, shared by the channels
    assert torch.all(mask[:, :, :10] == 1) and torch.all(mask[:, :, 10:20] == 0)
    assert mask[:, 0, 20:].mean().item() == pytest.approx(0.3, abs=0.02)  # 4,800 draws of P = 0.3
    torch.testing.assert_close(L.gaze_dropout(h, keep, training=False), h * keep)  # the expected mask at test


# CGL

def test_coverage_loss_is_kl_of_gaze_to_agent():
    n = 12
    uniform = torch.full((1, 1, 3, 4), 1.0 / n)
    one_hot = _one_hot((3, 4), (1, 2))
    assert L.coverage_loss(uniform, one_hot).item() == pytest.approx(math.log(n), rel=1e-6)
    assert L.coverage_loss(one_hot, one_hot).item() == 0.0
    assert L.coverage_loss(uniform, uniform).item() == pytest.approx(0.0, abs=1e-6)
    # coverage: missing gazed cells costs a lot, attending elsewhere little
    half, first = torch.tensor([0.5, 0.5]).view(1, 1, 1, 2), torch.tensor([1.0, 0.0]).view(1, 1, 1, 2)
    assert L.coverage_loss(half, first).item() == pytest.approx(math.log(2), rel=1e-6)
    missed = 0.5 * math.log(0.5 / 1.0) + 0.5 * math.log(0.5 / L.CGL_EPS)  # A = 0 clipped to eps
    assert L.coverage_loss(first, half).item() == pytest.approx(missed, rel=1e-5)


def test_coverage_target_and_the_agents_softmax():
    m = torch.tensor([[1.0, 1, 0, 0], [1, 1, 0, 2]]).view(1, 1, 2, 4)  # cell means 1 and 0.5
    torch.testing.assert_close(L.coverage_target(m, (1, 2)), torch.tensor([2 / 3, 1 / 3]).view(1, 1, 1, 2))
    assert torch.equal(L.coverage_target(torch.zeros(1, 1, 2, 4), (1, 2)), torch.zeros(1, 1, 1, 2))
    logits = torch.tensor([0.0, math.log(3)]).view(1, 1, 1, 2)
    torch.testing.assert_close(L.spatial_softmax(logits), torch.tensor([0.25, 0.75]).view(1, 1, 1, 2))


# GABRIL

def test_activation_saliency_by_hand():
    """a = sum_k |z_k| = 50 log(1, 2, 5) over 3 cells: softmax(a / 50) = (1, 2, 5) / 8, min-max (0, 0.25, 1)."""
    a = 50.0 * torch.log(torch.tensor([1.0, 2.0, 5.0]))
    z = torch.stack([a / 2, -a / 2]).view(1, 2, 1, 3)  # signs cancel in a sum, not in a sum of |z|
    s = L.activation_saliency(z, (1, 3), beta=50.0)  # upsampling to the same size changes nothing
    torch.testing.assert_close(s, torch.tensor([0.0, 0.25, 1.0]).view(1, 1, 1, 3))
    assert L.activation_saliency(torch.ones(2, 3, 4, 5), (8, 10)).abs().max() == 0  # flat: no saliency


def test_gabril_loss_is_zero_when_the_saliency_is_the_target():
    target = _batch(2)["attention"]  # max 1, min ~0 per sample
    target = L.min_max(target, flat=0.0)  # min exactly 0: the min-max saliency can equal it
    z = 50.0 * torch.log1p(target)  # softmax(z / 50) is proportional to target + 1
    saliency = L.activation_saliency(z, (88, 200))
    torch.testing.assert_close(saliency, target, rtol=0, atol=1e-5)
    assert L.gabril_regression(saliency, target).abs().max().item() < 1e-9
    # by hand: target (0, 2) peak-normalised (0, 1) against s = (0.5, 0.5): mean of 0.25 and 0.25
    two = torch.tensor([0.0, 2.0]).view(1, 1, 1, 2)
    assert L.gabril_regression(torch.full((1, 1, 1, 2), 0.5), two).item() == pytest.approx(0.25)


# GRIL

def test_gaze_location_is_the_maps_centre_of_mass():
    loc = L.gaze_location(_one_hot((88, 200), (10, 150)))
    torch.testing.assert_close(loc, torch.tensor([[150.5 / 200, 10.5 / 88]]))
    two = _one_hot((88, 200), (0, 0)) + 3 * _one_hot((88, 200), (87, 199))  # weights 1 and 3
    torch.testing.assert_close(L.gaze_location(two), torch.tensor([[(0.5 + 3 * 199.5) / 800, (0.5 + 3 * 87.5) / 352]]))
    torch.testing.assert_close(L.gaze_location(torch.zeros(1, 88, 200)), torch.tensor([[0.5, 0.5]]))
    assert L.location_error(torch.tensor([[0.1, 0.2]]), torch.tensor([[0.4, 0.6]])).item() == pytest.approx(0.125)


def test_samples_without_gaze_are_left_out():
    maps = torch.zeros(3, 1, 2, 2)
    maps[0, 0, 0, 0], maps[2, 0, 1, 1] = 1.0, 0.5
    keep = L.has_gaze(maps)
    assert keep.tolist() == [True, False, True]
    assert L.masked_mean(torch.tensor([1.0, 100.0, 3.0]), keep).item() == 2.0
    none = L.masked_mean(torch.ones(2, requires_grad=True), torch.zeros(2, dtype=torch.bool))
    assert none.item() == 0.0 and none.requires_grad


# the nets

@pytest.mark.parametrize("cls", ALL)
def test_each_net_gives_controls_and_train_only_nets_need_no_map_at_test(cls):
    torch.manual_seed(0)
    model = cls(WIDTH).eval()
    batch = _batch()
    out = model(batch)
    assert out.shape == (4, 4) and torch.isfinite(out).all()
    if cls in TRAIN_ONLY:
        assert cls.gaze_at_test is False
        raw = {k: v for k, v in batch.items() if k not in ("attention", "image_masked")}
        torch.testing.assert_close(model(raw), out, rtol=0, atol=0)
        controls, loss = model.forward_with_loss(batch)  # the same forward gives the controls and the loss
        torch.testing.assert_close(controls, out, rtol=0, atol=0)
        assert loss.shape == () and torch.isfinite(loss) and loss > 0
    else:
        assert cls.gaze_at_test is True
        key = "image_masked" if cls is AGILCIL else "attention"
        other = model({**batch, key: batch[key].flip(0)})
        assert not torch.allclose(other, out)  # the map (AGIL: the masked frame) changes the controls


def test_cil_layers_and_keys_are_kept():
    """The gaze nets keep CIL's names (and CIL keeps its own): a CIL state dict loads into their CIL part."""
    cil = CIL(WIDTH)
    assert ConvStack(WIDTH).state_dict().keys() == cil.convs.state_dict().keys()
    for cls in ALL:
        own = cls(WIDTH).state_dict()
        shared = {k for k in cil.state_dict() if not (cls is ViSaRLCIL and k == "convs.0.weight")}
        assert shared <= own.keys(), cls.__name__
    assert ViSaRLCIL(WIDTH).convs[0].in_channels == 4
    assert AGILCIL(WIDTH).image_fc[0][0].in_features == ConvStack(WIDTH).out_features  # averaged, not concatenated


def test_gmd_with_a_flat_map_is_the_plain_net_and_agil_averages_its_stacks():
    torch.manual_seed(0)
    gmd = GMDCIL(WIDTH, blocks=(1, 2)).eval()
    batch = {**_batch(), "attention": torch.full((4, 1, 88, 200), 0.5)}  # no location: every feature kept
    plain = gmd.controls(run_stack(gmd.convs, batch["image"])[0], batch)
    torch.testing.assert_close(gmd(batch), plain, rtol=0, atol=0)
    gmd.train()
    torch.manual_seed(1)
    a = gmd(_batch())
    torch.manual_seed(2)
    assert not torch.equal(a, gmd(_batch()))  # masks drawn in training
    agil = AGILCIL(WIDTH).eval()
    agil.convs_masked.load_state_dict(agil.convs.state_dict())
    same = {**batch, "image_masked": batch["image"]}
    torch.testing.assert_close(agil(same), agil.controls(agil.convs(batch["image"]), batch))  # (f + f) / 2 = f


def test_run_stack_taps_the_block_after_its_relu():
    convs = ConvStack(WIDTH).eval()
    image = torch.rand(2, 3, 88, 200)
    features, maps = run_stack(convs, image, (2, 4))
    torch.testing.assert_close(features, convs(image), rtol=0, atol=0)
    assert maps[2].shape[-2:] == (40, 96) and maps[4].shape[-2:] == (17, 45) and maps[4].min() >= 0
    with pytest.raises(ValueError, match="block: a conv block of the CIL stack, 1..8, got 9"):
        run_stack(convs, image, (9,))


@pytest.mark.parametrize("cls", TRAIN_ONLY)
def test_the_gaze_loss_reaches_the_encoder(cls):
    torch.manual_seed(0)
    model = cls(WIDTH, dropout=0.0)
    _, loss = model.forward_with_loss(_batch())
    loss.backward()
    assert model.convs[0].weight.grad.abs().sum() > 0  # the first conv learns from the gaze loss alone
    assert all(p.grad is None or p.grad.abs().sum() == 0 for p in model.control.heads.parameters())


def test_a_batch_without_any_gaze_gives_a_zero_loss():
    batch = {**_batch(), "attention": torch.zeros(4, 1, 88, 200)}
    for cls in TRAIN_ONLY:
        _, loss = cls(WIDTH).forward_with_loss(batch)
        assert loss.item() == 0.0, cls.__name__


def test_bad_hyperparameters():
    with pytest.raises(ValueError, match="alpha"):
        CGLCIL(WIDTH, alpha=1.0)
    with pytest.raises(ValueError, match="beta"):
        GABRILCIL(WIDTH, beta=0.0)
    with pytest.raises(ValueError, match="gaze_weight"):
        GRILCIL(WIDTH, gaze_weight=-1.0)
    with pytest.raises(ValueError, match="p: the largest drop probability"):
        GMDCIL(WIDTH, p=1.5)
    with pytest.raises(ValueError, match="block"):
        GMDCIL(WIDTH, blocks=(0,))


# AgentTask

class Known(nn.Module):
    """Predicts zeros and reports a gaze loss of 2 (hand-computed totals)."""

    loss_weights = (0.5, 0.25)

    def __init__(self) -> None:
        super().__init__()
        self.bias = nn.Parameter(torch.zeros(4))

    def forward(self, batch):
        return self.bias.expand(len(batch["target"]), 4)

    def forward_with_loss(self, batch):
        return self(batch), torch.tensor(2.0) + 0 * self.bias.sum()


def test_the_task_weights_the_gaze_loss():
    batch = {"target": torch.ones(3, 4), "command": torch.zeros(3, dtype=torch.long)}
    loss = AgentTask(Known()).training_step(batch, 0)
    assert loss.item() == pytest.approx(0.5 * 1.0 + 0.25 * 2.0)  # the task-weighted MSE of 1 is 1
    cgl = CGLCIL(WIDTH, alpha=0.2)
    assert cgl.loss_weights == (0.8, 0.2)


def test_tiny_fit_logs_a_finite_gaze_loss(tmp_path):
    torch.manual_seed(0)
    model = GABRILCIL(WIDTH, dropout=0.0, gaze_weight=10.0)
    batches = [_batch(4, seed=s) for s in range(2)]
    trainer = Trainer(logger=False, default_root_dir=tmp_path, accelerator="cpu", devices=1, max_steps=2,
                      enable_progress_bar=False, enable_model_summary=False, enable_checkpointing=False,
                      log_every_n_steps=1, limit_val_batches=0)
    trainer.fit(AgentTask(model), train_dataloaders=DataLoader(batches, batch_size=None))
    logged = trainer.logged_metrics
    gaze, bc, total = (float(logged[f"train/{k}"]) for k in ("gaze_loss", "bc_loss", "loss"))
    assert math.isfinite(gaze) and 0 < gaze < 1 and bc > 0
    assert total == pytest.approx(bc + 10.0 * gaze, rel=1e-5)
    model.eval()
    with torch.no_grad():
        _, again = model.forward_with_loss(batches[1])
        bc_now = task_weighted_mse(model(batches[1]), batches[1]["target"])
    assert math.isfinite(again.item()) and math.isfinite(bc_now.item())


# the gaze batch

@pytest.fixture(scope="module")
def root(tmp_path_factory):
    root = write_cil_root(tmp_path_factory.mktemp("gaze") / "cil", train_files=1, val_files=1, rows=8)

    def maps(path, n):
        m = np.random.default_rng(3).integers(0, 200, (n, 88, 200)).astype(np.uint8)
        m[2] = 0  # no gaze in one frame
        return m

    write_attention(root, "SeqTrain", maps_for=maps)
    write_attention(root, "SeqVal", maps_for=maps)
    return root


def test_the_gaze_batch_holds_the_raw_frame_and_the_unit_map(root):
    dm = DrivingDataModule(str(root), input="gaze", batch_size=4, num_workers=0, convert_on="device")
    dm.setup("fit")
    ds = dm.datasets["train"]
    samples = ds.__getitems__([0, 1, 2, 3])
    loader = ds.collate(samples)
    assert loader["attention"].dtype == torch.uint8  # the stored bytes travel; converted after the transfer
    batch = dm.on_after_batch_transfer(loader, 0)
    raw = to_model_batch(ds.collate(samples), "raw")
    assert torch.equal(batch["image"], raw["image"])
    stored = samples.arrays["attention"].astype(np.float64)
    peak = stored.reshape(4, -1).max(1)
    want = stored / np.where(peak > 0, peak, 1)[:, None, None]
    assert batch["attention"].shape == (4, 1, 88, 200) and batch["attention"].dtype == torch.float32
    np.testing.assert_allclose(batch["attention"][:, 0].numpy(), want, rtol=1e-6, atol=0)
    assert batch["attention"][2].max() == 0 and batch["attention"][0].max() == 1
    in_loader = ModelBatchCollate("gaze")(samples)
    assert list(in_loader) == list(batch)
    for key in batch:
        assert torch.equal(in_loader[key], batch[key]) and in_loader[key].dtype == batch[key].dtype, key


@pytest.mark.parametrize("agent", ["gmd", "agil", "visarl", "cgl", "gabril", "gril"])
def test_fit_through_the_cli_then_drive(root, tmp_path, agent):
    """configs/agents/<agent>.yaml fits two steps on its batches; a train-only run drives on the raw frame alone
    (loop_input raw, no gaze model), the others refuse to drive without their gaze model."""
    logs = tmp_path / "logs"
    configs = [str(ROOT / f"configs/agents/{agent}.yaml") if a.endswith("agents/raw.yaml") else a
               for a in fit_configs("agents/raw/seed1")]
    args = [*configs, "--data.init_args.root", str(root), "--data.init_args.batch_size", "4",
            "--data.init_args.num_workers", "0", "--data.init_args.val_files", "0",  # one SeqTrain file: SeqVal validates
            "--model.init_args.model.init_args.width", str(WIDTH), "--trainer.max_steps", "2", "--trainer.val_check_interval", "2", "--trainer.log_every_n_steps", "1",
            "--trainer.logger.init_args.save_dir", str(logs), "--trainer.enable_progress_bar", "false",
            "--trainer.enable_model_summary", "false"]
    assert main(["fit", *args]) == 0
    run = logs / "demo" / "agents" / agent / "seed1"
    trained = RunConfig(run).data_args["input"]
    if agent in ("gmd", "agil", "visarl"):
        assert loop_input(RunConfig(run)) == trained
        with pytest.raises(GazeattnError, match=f"gaze: the '{trained}' agent .*{agent}.* needs attention maps"):
            CheckpointAgent.from_run(run)
        return
    assert trained == "gaze" and loop_input(RunConfig(run)) == "raw"
    agent_ = CheckpointAgent.from_run(run)  # no gaze model
    assert (agent_.name, agent_.input) == (agent, "raw")
    obs = {"rgb": np.full((88, 200, 3), 90, np.uint8), "speed": np.array([3.0], np.float32), "command": 0}
    assert "attention" not in agent_.batch(obs)
    action = agent_.act(obs, {})
    assert action.shape == (3,) and np.isfinite(action).all()


def test_the_six_configs_parse_with_their_nets_inputs_and_weights(capsys):
    """Each configs/agents/<name>.yaml composes with the trainer, data and demo configs as raw.yaml does."""
    want = {"gmd": ("GMDCIL", "gaze", {"p": 0.7, "blocks": [4]}), "agil": ("AGILCIL", "dual", {}),
            "visarl": ("ViSaRLCIL", "gaze", {}), "cgl": ("CGLCIL", "gaze", {"block": 4, "alpha": 0.01}),
            "gabril": ("GABRILCIL", "gaze", {"block": 5, "beta": 50.0, "gaze_weight": 10.0}),
            "gril": ("GRILCIL", "gaze", {"gaze_weight": 10.0})}
    for name, (cls, input, args) in want.items():
        configs = [str(ROOT / f"configs/agents/{name}.yaml") if a.endswith("agents/raw.yaml") else a
                   for a in fit_configs("agents/raw/seed1")]
        capsys.readouterr()
        with pytest.raises(SystemExit) as done:
            main(["fit", *configs, "--print_config"])
        assert done.value.code == 0, capsys.readouterr().err
        config = yaml.safe_load(capsys.readouterr().out)
        task = config["model"]["init_args"]
        assert task["agent"] == name and task["model"]["class_path"] == f"gazeattn.models.gaze_agents.{cls}"
        assert {k: task["model"]["init_args"][k] for k in args} == args, name
        assert config["data"]["init_args"]["input"] == input
        assert config["trainer"]["logger"]["init_args"]["version"] == f"agents/{name}/seed{{seed}}"


class FixedGaze:
    """A gaze model in the loop that gives one stored map (uint8) for every frame."""

    def __init__(self, m: np.ndarray) -> None:
        self.m = m

    def reset(self, slot: int = 0) -> None:
        pass

    def step_batch(self, frames, commands, slots):
        return np.stack([self.m for _ in slots])


@pytest.mark.parametrize("cls", [GMDCIL, ViSaRLCIL])
def test_agents_with_gaze_at_test_get_the_loops_map_as_the_data_module_gives_it(cls):
    m = np.zeros((88, 200), np.uint8)
    m[40:50, 90:110] = 200
    agent = CheckpointAgent(cls(WIDTH), "gaze", cls.__name__, attention=FixedGaze(m))
    obs = {"rgb": np.full((88, 200, 3), 90, np.uint8), "rgb_hires": np.zeros((32, 64, 3), np.uint8),
           "speed": np.array([3.0], np.float32), "command": 1}
    batch = agent.batch(obs)
    sample = {"image": obs["rgb"], "speed": np.array([3.0], np.float32) / np.float32(25.0), "command": np.int64(1),
              "attention": m}
    expected = ModelBatchCollate("gaze")([sample])
    assert list(batch) == list(expected)
    for key in expected:
        assert torch.equal(batch[key], expected[key]), key
    assert batch["attention"].max() == 1 and batch["attention"][0, 0, 45, 100] == 1
    action = agent.act(obs, {})
    assert action.shape == (3,) and np.isfinite(action).all()
