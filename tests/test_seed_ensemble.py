"""SeedEnsemble: N seeds of an agent as one model are N lone nets (forward, gradients, Adam steps, state dicts);
the seed loader gives each seed its lone run's batches."""

import csv
import shutil

import pytest
import torch
from config_helpers import fit_configs
from driving_helpers import write_cil_root, write_cil_split
from lightning.pytorch import Trainer
from torch.utils.data import DataLoader

from gazeattn.cli import main
from gazeattn.data.driving_batch import ModelBatchCollate
from gazeattn.data.driving_datamodule import DrivingDataModule
from gazeattn.data.resumable import EpochSampler
from gazeattn.data.seed_batches import seed_loader
from gazeattn.errors import GazeattnError
from gazeattn.metrics.control import task_weighted_mse
from gazeattn.models.cil import CIL, DualBranchCIL
from gazeattn.models.seed_ensemble import SeedEnsemble, build, grouped_frames
from gazeattn.runs import CONFIG, CURVE, TABLE2_ROW
from gazeattn.tasks.agent import AgentTask
from gazeattn.tasks.seed_ensemble_task import SeedEnsembleAgentTask, SeedEnsembleDataModule

WIDTH, B, SEEDS = 0.125, 4, (3, 7, 11)
LR = 2e-3


def lone_nets(cls, seeds=SEEDS) -> list:
    """Each seed's net as a lone `gazeattn fit --seed_everything seed` builds it."""
    nets = []
    for seed in seeds:
        torch.manual_seed(seed)
        nets.append(cls(WIDTH, dropout=0.0))
    return nets


def seed_batches(n: int, seed: int) -> dict[str, torch.Tensor]:
    """Batches of n seeds, (N, B, ...): frames, masked frames, speed, command, target, all different per seed."""
    g = torch.Generator().manual_seed(seed)
    image = torch.rand(n, B, 3, 88, 200, generator=g)
    return {"image": image, "image_masked": image * torch.rand(n, B, 1, 88, 200, generator=g),
            "speed": torch.rand(n, B, 1, generator=g), "command": torch.randint(0, 5, (n, B), generator=g),
            "target": torch.rand(n, B, 4, generator=g)}


def one(batch: dict[str, torch.Tensor], i: int) -> dict[str, torch.Tensor]:
    return {k: v[i] for k, v in batch.items()}


def ensemble_loss(ensemble: SeedEnsemble, batch: dict[str, torch.Tensor]) -> torch.Tensor:
    """The sum over seeds of each seed's task-weighted MSE on its batch: seed i's gradient is its lone loss's."""
    preds = ensemble(batch)
    return sum(task_weighted_mse(preds[i], batch["target"][i]) for i in range(ensemble.n))


def read_curve(path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def assert_states_equal(state: dict, lone: dict, rtol: float = 0.0, atol: float = 0.0) -> None:
    """The same keys in the same order, shapes, dtypes and values (bit for bit unless a tolerance is given)."""
    assert list(state) == list(lone)
    for key in lone:
        assert state[key].shape == lone[key].shape and state[key].dtype == lone[key].dtype, key
        torch.testing.assert_close(state[key], lone[key], rtol=rtol, atol=atol, msg=key)


@pytest.mark.parametrize("cls", [CIL, DualBranchCIL])
@pytest.mark.parametrize("kernels", ["lone", "batched"])
def test_forward_equals_each_lone_net_on_its_batch(cls, kernels):
    nets = lone_nets(cls)
    ensemble = build(cls, SEEDS, kernels=kernels, width=WIDTH, dropout=0.0)
    batch = seed_batches(len(SEEDS), 0)
    exact = kernels == "lone"
    out = ensemble(batch)  # train mode: batch statistics, and the running ones updated
    assert out.shape == (len(SEEDS), B, 4)
    for i, net in enumerate(nets):
        lone = net(one(batch, i))
        if exact:
            assert torch.equal(out[i], lone)
        else:
            torch.testing.assert_close(out[i], lone, rtol=1e-5, atol=1e-5)
        state = ensemble.seed_state_dict(i)
        assert int(state["control.joint.0.weight"].shape[0]) == 64
        for key in (k for k in state if "running" in k or "tracked" in k):
            torch.testing.assert_close(state[key], net.state_dict()[key], rtol=0 if exact else 1e-5,
                                       atol=0 if exact else 1e-6, msg=key)
    assert not torch.allclose(out[0], out[1])  # the seeds are different nets
    ensemble.eval()
    with torch.no_grad():
        out = ensemble(batch)
        for i, net in enumerate(nets):
            lone = net.eval()(one(batch, i))
            if exact:
                assert torch.equal(out[i], lone)
            else:
                torch.testing.assert_close(out[i], lone, rtol=1e-5, atol=1e-5)


def test_grouped_frames_is_a_view_of_seed_interleaved_memory():
    memory = torch.arange(3 * 5 * 4 * 2 * 3, dtype=torch.float32).reshape(3, 5, 4, 2, 3)  # (B, H, W, N, 3)
    frames = memory.permute(3, 0, 4, 1, 2)  # (N, B, 3, H, W)
    grouped = grouped_frames(frames)
    assert grouped.shape == (3, 6, 5, 4) and grouped.data_ptr() == memory.data_ptr()
    assert torch.equal(grouped[:, 3:], frames[1])  # seed 1's channels are 3..5
    assert torch.equal(grouped[2, 4, 1, 3], memory[2, 1, 3, 1, 1])


@pytest.mark.parametrize(("cls", "threads", "fused"), [(CIL, 1, True), (DualBranchCIL, 2, True), (CIL, 2, False),
                                                      (DualBranchCIL, 1, False)])
def test_training_steps_equal_lone_runs(cls, threads, fused):
    """One step: each seed's gradients and Adam's updated weights; then two more: the lone runs' state dicts, bit for
    bit with torch's default Adam; fused, to float rounding (its vector loop splits a stacked tensor elsewhere
    than the lone ones: a few weights 1 ulp apart after 3 steps)."""
    nets = lone_nets(cls)
    ensemble = build(cls, SEEDS, threads=threads, width=WIDTH, dropout=0.0)
    adam = {"fused": True} if fused else {}  # fused: what gazeattn.precision chooses for fp32 agents on a CPU
    opt = torch.optim.Adam(ensemble.parameters(), lr=LR, **adam)
    lone_opts = [torch.optim.Adam(net.parameters(), lr=LR, **adam) for net in nets]
    first = "convs.0.weight" if cls is CIL else "convs_raw.0.weight"
    start = ensemble.seed_state_dict(0)[first]
    for step in range(3):
        batch = seed_batches(len(SEEDS), 10 + step)
        opt.zero_grad()
        ensemble_loss(ensemble, batch).backward()
        for i, (net, lone_opt) in enumerate(zip(nets, lone_opts, strict=True)):
            lone_opt.zero_grad()
            task_weighted_mse(net(one(batch, i)), batch["target"][i]).backward()
            if step == 0:
                for key, p in net.named_parameters():
                    assert torch.equal(ensemble.stacked(key).grad[i], p.grad), key
        opt.step()
        for lone_opt in lone_opts:
            lone_opt.step()
        if step == 0:  # Adam's first step moves every weight by lr * g / |g|
            moved = ensemble.seed_state_dict(0)[first] - start
            assert moved.abs().max() == pytest.approx(LR, rel=1e-3)
    for i, net in enumerate(nets):
        assert_states_equal(ensemble.seed_state_dict(i), net.state_dict(), *((1e-6, 1e-8) if fused else (0, 0)))
    if not fused:  # the trained nets evaluated as Lightning validates, under inference mode
        with torch.inference_mode():
            out = ensemble.eval()(batch)
            for i, net in enumerate(nets):
                assert torch.equal(out[i], net.eval()(one(batch, i)))


def test_batched_kernels_give_the_lone_gradients_to_float_rounding():
    nets = lone_nets(CIL)
    ensemble = build(CIL, SEEDS, kernels="batched", width=WIDTH, dropout=0.0)
    batch = seed_batches(len(SEEDS), 5)
    ensemble_loss(ensemble, batch).backward()
    for i, net in enumerate(nets):
        task_weighted_mse(net(one(batch, i)), batch["target"][i]).backward()
        for key, p in net.named_parameters():
            grad = ensemble.stacked(key).grad[i]
            if key.startswith("convs.") and key.endswith("bias") and int(key.split(".")[1]) % 3 == 0:
                # a conv bias before batch norm has gradient 0: both are float noise, far below the weights'
                assert grad.abs().max() < 1e-5 and p.grad.abs().max() < 1e-5, key
                continue
            assert (grad - p.grad).norm() <= 1e-5 * p.grad.norm(), key


def test_lone_state_dicts_round_trip_exactly():
    for cls in (CIL, DualBranchCIL):
        nets = lone_nets(cls)
        ensemble = SeedEnsemble(nets)
        for i, net in enumerate(nets):
            state = ensemble.seed_state_dict(i)
            assert_states_equal(state, net.state_dict())
            fresh = cls(WIDTH, dropout=0.0)
            fresh.load_state_dict(state, strict=True)
            assert_states_equal(fresh.state_dict(), net.state_dict())
        assert_states_equal(build(cls, SEEDS, width=WIDTH, dropout=0.0).seed_state_dict(2), nets[2].state_dict())
        ensemble.load_seed_state_dict(0, nets[1].state_dict())  # seed 0's slot now holds net 1
        assert_states_equal(ensemble.seed_state_dict(0), nets[1].state_dict())
        assert_states_equal(ensemble.seed_state_dict(1), nets[1].state_dict())
        assert not torch.equal(ensemble.seed_state_dict(2)["image_fc.0.0.weight"], nets[1].state_dict()["image_fc.0.0.weight"])


def test_refuses_mixed_nets_and_foreign_state_dicts():
    with pytest.raises(ValueError, match="one of"):
        SeedEnsemble([CIL(WIDTH), DualBranchCIL(WIDTH)])
    with pytest.raises(ValueError, match="other layer sizes"):
        SeedEnsemble([CIL(WIDTH), CIL(0.25)])
    with pytest.raises(ValueError, match="kernels"):
        SeedEnsemble([CIL(WIDTH)], kernels="vmap")
    ensemble = SeedEnsemble(lone_nets(CIL, (0, 1)))
    with pytest.raises(KeyError, match="missing"):
        ensemble.load_seed_state_dict(0, DualBranchCIL(WIDTH).state_dict())
    with pytest.raises(IndexError):
        ensemble.seed_state_dict(2)


def test_seed_loader_gives_each_seed_its_lone_stream(tmp_path):
    """Steps of 2 seeds over 1.5 epochs (the last batch of an epoch short): seed i's slice is its lone loader's batch."""
    write_cil_split(tmp_path / "SeqTrain", 2, rows=10)
    data = DrivingDataModule(str(tmp_path), batch_size=6, num_workers=0)
    dataset = data.dataset("SeqTrain", train=True)
    epoch = [0]
    seeds = (3, 7)
    loader = seed_loader(dataset, seeds, 6, ModelBatchCollate("raw"), num_workers=0, epochs=lambda: epoch[0])
    assert len(loader) == 4  # 20 frames in batches of 6, 6, 6, 2
    lone = [DataLoader(dataset, batch_size=6, sampler=EpochSampler(len(dataset), seed=s, keys=True,
                                                                   epochs=lambda: epoch[0]),
                       collate_fn=ModelBatchCollate("raw")) for s in seeds]
    for epoch[0] in (0, 1):
        steps = list(loader)
        alone = [list(one_seed) for one_seed in lone]
        assert [len(b["target"][0]) for b in steps] == [6, 6, 6, 2]
        for step, batch in enumerate(steps):
            assert batch["image"].shape == (2, len(batch["target"][0]), 3, 88, 200)
            for i in range(len(seeds)):
                for key, value in alone[i][step].items():
                    assert torch.equal(batch[key][i], value), (epoch[0], step, key)
        assert not torch.equal(steps[0]["target"][0], steps[0]["target"][1])  # two orders, not one
    first = torch.cat([b["target"][0] for b in steps])
    assert torch.equal(first.sort(0).values, torch.from_numpy(dataset.index.target[dataset.items]).sort(0).values)


def test_seed_loader_refuses_an_augmenting_dataset(tmp_path):
    write_cil_split(tmp_path / "SeqTrain", 1, rows=4)
    dataset = DrivingDataModule(str(tmp_path), augment=True).dataset("SeqTrain", train=True)
    with pytest.raises(ValueError, match="augments"):
        seed_loader(dataset, (0, 1), 2, ModelBatchCollate("raw"), num_workers=0)


def test_an_ensemble_fit_writes_the_checkpoints_of_lone_fits(tmp_path):
    """Two seeds, 3 steps: each seed's checkpoint and validation point are those of `gazeattn fit --seed_everything s`."""
    root = write_cil_root(tmp_path / "cil", train_files=2, val_files=1, rows=12)
    logs, seeds = tmp_path / "logs", (1, 2)
    lone_args = [*fit_configs("agents/raw/seed1"), "--data.init_args.root", str(root),
                 "--data.init_args.batch_size", "4", "--data.init_args.num_workers", "0",
                 "--data.init_args.val_files", "0",  # two SeqTrain files: SeqVal validates, as the ensemble's
                 "--model.init_args.model.init_args.width", "0.0625", "--trainer.max_steps", "3",
                 "--trainer.val_check_interval", "3", "--trainer.logger.init_args.save_dir", str(logs),
                 "--trainer.precision", "32-true", "--trainer.enable_progress_bar", "false",
                 "--trainer.enable_model_summary", "false"]
    for seed in seeds:
        assert main(["fit", *lone_args, "--seed_everything", str(seed)]) == 0
    data = SeedEnsembleDataModule(str(root), batch_size=4, num_workers=0, seeds=seeds)
    task = SeedEnsembleAgentTask(seeds, width=0.0625, dropout=0.0, lr=2e-3, runs=str(tmp_path / "ensemble"))
    Trainer(max_steps=3, val_check_interval=3, logger=False, enable_checkpointing=False, enable_progress_bar=False,
            enable_model_summary=False, precision="32-true", accelerator="cpu", devices=1).fit(task, data)
    states = []
    for seed in seeds:
        lone_run, run = logs / "demo" / "agents" / "raw" / f"seed{seed}", tmp_path / "ensemble" / f"seed{seed}"
        lone = torch.load(lone_run / "checkpoints" / "last.ckpt", weights_only=True)
        ours = torch.load(run / "checkpoints" / "last.ckpt", weights_only=True)
        assert ours["global_step"] == lone["global_step"] == 3
        assert (ours["seed"], ours["train_frames"]) == (lone["seed"], lone["train_frames"]) == (seed, 24)
        assert_states_equal(ours["state_dict"], lone["state_dict"], 1e-6, 1e-8)  # fused Adam: see above
        AgentTask(CIL(0.0625, dropout=0.0)).load_state_dict(ours["state_dict"], strict=True)
        (point,) = read_curve(run / CURVE)
        (lone_point,) = read_curve(lone_run / CURVE)
        assert point["step"] == lone_point["step"] == "3"
        assert float(point["mae"]) == pytest.approx(float(lone_point["mae"]), rel=1e-5)
        states.append(ours["state_dict"])
    # a lone run folder's config.yaml (the command line's to write): then `gazeattn test` tests it as the lone one
    shutil.copy(lone_run / CONFIG, run / CONFIG)
    for folder in (run, lone_run):
        assert main(["test", "--ckpt_path", str(folder / "checkpoints" / "last.ckpt")]) == 0
    (row,), (lone_row,) = read_curve(run / TABLE2_ROW), read_curve(lone_run / TABLE2_ROW)
    assert (row["seed"], row["step"]) == (lone_row["seed"], lone_row["step"]) == ("2", "3")
    assert float(row["mae"]) == pytest.approx(float(lone_row["mae"]), rel=1e-5)
    assert not torch.equal(states[0]["model.image_fc.0.0.weight"], states[1]["model.image_fc.0.0.weight"])


def test_an_ensemble_fit_refuses_a_runs_folder_inside_its_data(tmp_path):
    root = write_cil_root(tmp_path / "cil", train_files=1, val_files=1, rows=8)
    task = SeedEnsembleAgentTask((1, 2), width=0.0625, dropout=0.0, runs=str(root / "runs"))
    trainer = Trainer(max_steps=1, logger=False, enable_checkpointing=False, enable_progress_bar=False,
                      enable_model_summary=False, accelerator="cpu", devices=1)
    with pytest.raises(GazeattnError, match="runs"):
        trainer.fit(task, SeedEnsembleDataModule(str(root), batch_size=4, num_workers=0, seeds=(1, 2)))
    assert not (root / "runs").exists()
