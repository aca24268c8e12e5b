"""Gaze models: shapes, non-negativity, overfitting one batch, the intention routing, checkpoints, bad input."""

from __future__ import annotations

import math

import pytest
import torch
from saliency_helpers import DEMO, make_batch

from gazeattn.checkpoints import model_class_name
from gazeattn.errors import DataError
from gazeattn.metrics.functional import kld
from gazeattn.models.c3d import Coarse
from gazeattn.models.deepgaze import DeepGaze, gaussian_blur
from gazeattn.models.dreyeve import IntentionBranched, MultiBranch, SaliencyBranch
from gazeattn.models.mean_map import MeanMap
from gazeattn.models.mlnet import MLNet
from gazeattn.models.rmdn import RMDN, mixture_log_density

SIZES = {k: DEMO[k] for k in ("frames", "coarse_size", "full_size", "width")}


def _models() -> dict[str, torch.nn.Module]:
    return {
        "rgb_branch": SaliencyBranch("rgb", **DEMO),
        "flow_branch": SaliencyBranch("flow", **DEMO),
        "multi": MultiBranch(**DEMO),
        "intention": IntentionBranched(**DEMO),
        "mlnet": MLNet(full_size=64, width=0.125, objective="mlnet"),
        "mlnet_kld": MLNet(full_size=64, width=0.125),
        "rmdn": RMDN(**SIZES, hidden=16),
        "deepgaze": DeepGaze(full_size=64, width=0.125),
        "mean_map": MeanMap(full_size=64),
    }


@pytest.mark.parametrize("name", list(_models()))
def test_outputs_are_non_negative_finite_maps(name):
    torch.manual_seed(0)
    model = _models()[name]
    out = model(make_batch(5))
    assert out["full"].shape == (5, 64, 64)
    for value in out.values():
        assert torch.isfinite(value).all()
    assert (out["full"] >= 0).all()
    if name.endswith("branch") or name in ("multi", "intention"):
        assert out["crop"].shape == (5, 32, 32) and (out["crop"] >= 0).all()


def _train(model, batch, lr, steps, loss_fn):
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    first = None
    for _ in range(steps):
        loss = loss_fn(model(batch))
        first = float(loss.detach()) if first is None else first
        opt.zero_grad()
        loss.backward()
        opt.step()
    return first, float(loss_fn(model(batch)).detach())


def _dreyeve_loss(batch):
    return lambda out: (
        kld(out["full"], batch["target"]).mean() + kld(out["crop"], batch["target_crop"]).mean()
    )


@pytest.mark.parametrize("domain", ["rgb", "flow"])
def test_saliency_branch_overfits_one_batch(domain):
    torch.manual_seed(0)
    batch = make_batch(4, seed=1)
    first, last = _train(SaliencyBranch(domain, **DEMO), batch, 3e-3, 30, _dreyeve_loss(batch))
    assert last < 0.5 * first


@pytest.mark.parametrize(
    ("name", "lr"), [("mlnet", 3e-3), ("mlnet_kld", 3e-3), ("rmdn", 3e-3), ("deepgaze", 1e-3)]
)  # fmt: skip
def test_baselines_overfit_one_batch_with_their_own_loss(name, lr):
    torch.manual_seed(0)
    batch = make_batch(4, seed=1)
    model = _models()[name]
    kld0 = float(kld(model(batch)["full"], batch["target"]).mean().detach())
    first, last = _train(model, batch, lr, 60, lambda out: model.loss(out, batch))
    assert last < first
    if name == "mlnet":  # its loss compares max-scaled maps; only the loss itself is asked to halve
        assert last < 0.5 * first
    else:  # KL, NLL or cross-entropy: compare the KL they minimise (up to a constant)
        assert float(kld(model(batch)["full"], batch["target"]).mean()) < 0.5 * kld0


def test_paper_size_branch_runs_one_clip():
    torch.manual_seed(0)
    model = SaliencyBranch("rgb", frames=16, coarse_size=112, full_size=448, crop_size=112, width=1.0).eval()
    shapes = {}
    model.coarse.trunk.register_forward_hook(lambda m, i, o: shapes.update(c3d=tuple(o.shape)))
    batch = {
        "rgb_coarse": torch.rand(1, 3, 16, 112, 112),
        "rgb_crop": torch.rand(1, 3, 16, 112, 112),
        "rgb_last": torch.rand(1, 3, 448, 448),
    }
    with torch.no_grad():
        out = model(batch)
    assert shapes["c3d"] == (
        1,
        512,
        4,
        14,
        14,
    )  # conv4b of C3D for a 16 x 112 x 112 clip, before time pooling
    assert out["full"].shape == (1, 448, 448) and out["crop"].shape == (1, 112, 112)
    assert torch.isfinite(out["full"]).all() and (out["full"] >= 0).all()


@pytest.mark.parametrize("frames", [0, 2, 6, 15])
def test_clip_length_not_divisible_by_four_is_refused(frames):
    with pytest.raises(ValueError, match="frames"):
        Coarse(3, frames=frames)
    with pytest.raises(ValueError, match="frames"):
        IntentionBranched(**{**DEMO, "frames": frames})


def test_wrong_sizes_and_domain_are_refused():
    model = SaliencyBranch("rgb", **DEMO)
    batch = make_batch(2, coarse_size=40)
    with pytest.raises(ValueError, match="rgb_coarse"):
        model(batch)
    with pytest.raises(ValueError, match="domain"):
        SaliencyBranch("depth", **DEMO)
    with pytest.raises(ValueError, match="full_size"):
        SaliencyBranch("rgb", **{**DEMO, "full_size": 60})
    with pytest.raises(ValueError, match="objective"):
        MLNet(full_size=64, objective="mse")


def test_width_scales_channels():
    assert Coarse(3, 4, width=1.0).trunk.out_channels == 512
    assert Coarse(3, 4, width=0.125).trunk.out_channels == 64
    narrow = sum(p.numel() for p in SaliencyBranch("rgb", **DEMO).parameters())
    wide = sum(p.numel() for p in SaliencyBranch("rgb", **{**DEMO, "width": 0.25}).parameters())
    assert 3.5 < wide / narrow < 4.1  # conv weights grow with the square of the width


def _perturb(model: torch.nn.Module, seed: int) -> None:
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.05 * torch.randn(p.shape, generator=g))


def test_intention_branches_route_each_sample_and_run_once():
    torch.manual_seed(0)
    model = IntentionBranched(**DEMO).eval()
    for i, branch in enumerate(model.intentions):
        _perturb(branch, i)
    calls = [0] * 4
    for i, branch in enumerate(model.intentions):
        branch.register_forward_pre_hook(lambda m, a, i=i: calls.__setitem__(i, calls[i] + 1))
    batch = make_batch(6, command=[1, 4, 0, 2, 1, 3])
    with torch.no_grad():
        out = model(batch)
        assert calls == [1, 1, 1, 1]
        for j, cmd in enumerate([1, 4, 0, 2, 1, 3]):
            single = {k: v[j : j + 1] for k, v in batch.items()}
            ref = model.intentions[0 if cmd == 4 else cmd](single)
            torch.testing.assert_close(out["full"][j], ref["full"][0])
            torch.testing.assert_close(out["crop"][j], ref["crop"][0])


def test_intention_uniform_batch_equals_its_branch():
    torch.manual_seed(0)
    model = IntentionBranched(domains=["rgb"], **DEMO).eval()
    _perturb(model.intentions[2], 7)
    batch = make_batch(3, command=[2, 2, 2])
    with torch.no_grad():
        torch.testing.assert_close(model(batch)["full"], model.intentions[2](batch)["full"])
        assert not torch.allclose(model(batch)["full"], model.intentions[0](batch)["full"])


@pytest.mark.parametrize("command", [[0, 5], [-1, 0], [7, 7]])
def test_command_out_of_range_is_refused(command):
    model = IntentionBranched(domains=["rgb"], **DEMO)
    with pytest.raises(ValueError, match="command"):
        model(make_batch(2, command=command))


def _save_branch(tmp_path, domain: str, name: str = "branch.ckpt", model_class: str | None = None):
    torch.manual_seed(3)
    branch = SaliencyBranch(domain, **DEMO)
    _perturb(branch, 11)
    ckpt = {
        "state_dict": {f"model.{k}": v for k, v in branch.state_dict().items()},
        "model_class": model_class or model_class_name(branch),
    }
    path = tmp_path / name
    torch.save(ckpt, path)
    return branch, path


def test_multibranch_loads_branch_checkpoints_and_starts_as_their_sum(tmp_path):
    rgb, rgb_path = _save_branch(tmp_path, "rgb", "rgb.ckpt")
    flow, flow_path = _save_branch(tmp_path, "flow", "flow.ckpt")
    torch.save(flow.state_dict(), tmp_path / "flow_plain.pt")  # a plain state dict works too
    for flow_ckpt in (flow_path, tmp_path / "flow_plain.pt"):
        model = MultiBranch(checkpoints={"rgb": str(rgb_path), "flow": str(flow_ckpt)}, **DEMO).eval()
        batch = make_batch(3)
        with torch.no_grad():
            out, a, b = model(batch), rgb.eval()(batch), flow.eval()(batch)
        torch.testing.assert_close(model.weights(), torch.ones(2, 2))
        torch.testing.assert_close(out["full"], a["full"] + b["full"])
        torch.testing.assert_close(out["crop"], a["crop"] + b["crop"])


def test_intention_branches_start_from_the_branch_checkpoints(tmp_path):
    rgb, rgb_path = _save_branch(tmp_path, "rgb")
    model = IntentionBranched(domains=["rgb"], checkpoints={"rgb": str(rgb_path)}, **DEMO)
    for branch in model.intentions:
        for key, value in rgb.state_dict().items():
            torch.testing.assert_close(branch.branches["rgb"].state_dict()[key], value)


def test_fusion_weights_stay_non_negative():
    model = MultiBranch(**DEMO)
    with torch.no_grad():
        model.fusion.fill_(-30.0)
    assert (model.weights() >= 0).all()
    assert (model(make_batch(2))["full"] >= 0).all()


def test_bad_branch_checkpoints_are_refused(tmp_path):
    _, rgb_path = _save_branch(tmp_path, "rgb", "rgb.ckpt")
    _, other = _save_branch(tmp_path, "rgb", "mlnet.ckpt", model_class="gazeattn.models.mlnet.MLNet")
    (tmp_path / "junk.ckpt").write_text("not a checkpoint")
    missing = tmp_path / "nope.ckpt"
    cases = [
        ({"rgb": str(missing)}, "nope.ckpt: checkpoint not found"),
        ({"rgb": str(other)}, "mlnet.ckpt: model_class is gazeattn.models.mlnet.MLNet"),
        ({"flow": str(rgb_path)}, r"rgb.ckpt: weights do not fit .*SaliencyBranch \(.*has shape"),
        ({"rgb": str(tmp_path / "junk.ckpt")}, "junk.ckpt: not a readable torch checkpoint"),
    ]
    for checkpoints, message in cases:
        with pytest.raises(DataError, match=message):
            MultiBranch(checkpoints=checkpoints, **DEMO)
    with pytest.raises(ValueError, match="checkpoints"):
        MultiBranch(domains=["rgb"], checkpoints={"flow": str(rgb_path)}, **DEMO)


def test_mixture_density_matches_the_bivariate_normal_and_integrates_to_one():
    mu = torch.tensor([[[0.4, 0.6]]])
    sigma = torch.tensor([[[0.1, 0.05]]])
    rho = torch.tensor([[0.5]])
    logd = mixture_log_density(torch.zeros(1, 1), mu, sigma, rho, 200, 100)
    assert float(logd.exp().sum() / (200 * 100)) == pytest.approx(1.0, abs=1e-3)
    # pixel (row 120, col 50) has its centre at x = 50.5/100, y = 120.5/200
    x, y = 0.505, 120.5 / 200
    dx, dy = (x - 0.4) / 0.1, (y - 0.6) / 0.05
    quad = (dx * dx + dy * dy - 2 * 0.5 * dx * dy) / (1 - 0.25)
    expected = math.exp(-quad / 2) / (2 * math.pi * 0.1 * 0.05 * math.sqrt(1 - 0.25))
    assert float(logd[0, 120, 50].exp()) == pytest.approx(expected, rel=1e-4)
    # two equal-weight components: the mixture is the mean of the two densities
    two = mixture_log_density(
        torch.zeros(1, 2),
        torch.tensor([[[0.4, 0.6], [0.7, 0.2]]]),
        sigma.repeat(1, 2, 1),
        rho.repeat(1, 2),
        200,
        100,
    )
    second = mixture_log_density(torch.zeros(1, 1), torch.tensor([[[0.7, 0.2]]]), sigma, rho, 200, 100)
    torch.testing.assert_close(two.exp(), (logd.exp() + second.exp()) / 2)


def test_mlnet_loss_by_hand():
    model = MLNet(full_size=64, width=0.125, objective="mlnet")
    target = torch.zeros(1, 2, 2)
    target[0, 0, 0] = 2.0  # y = [[1, 0], [0, 0]] after max scaling
    pred = torch.tensor([[[1.0, 1.0], [0.0, 0.5]]])  # p / max p = same
    # ((1-1)^2 / 0.1 + 1 / 1.1 + 0 / 1.1 + 0.25 / 1.1) / 4
    expected = (1 / 1.1 + 0.25 / 1.1) / 4
    assert float(model.loss({"full": pred}, {"target": target})) == pytest.approx(expected, rel=1e-5)


def test_deepgaze_is_a_distribution_and_its_centre_bias_is_the_mean_map():
    model = DeepGaze(full_size=64, width=0.125)
    mean = make_batch(8)["target"].mean(0)
    model.set_mean_map(mean)
    with torch.no_grad():
        model.readout[-1].weight.zero_()  # a constant readout leaves only the centre bias
        model.readout[-1].bias.zero_()
        out = model(make_batch(2))
    torch.testing.assert_close(out["full"].sum(dim=(1, 2)), torch.ones(2))
    torch.testing.assert_close(
        out["full"][0],
        (mean / mean.sum()).clamp_min(1e-6 * float(mean.max() / mean.sum())) / 1.0,
        rtol=1e-3,
        atol=1e-7,
    )


def test_gaussian_blur_keeps_constants_and_mass():
    flat = torch.full((1, 1, 20, 30), 3.0)
    torch.testing.assert_close(gaussian_blur(flat, 2.0), flat)
    spike = torch.zeros(1, 1, 41, 41)
    spike[0, 0, 20, 20] = 1.0
    out = gaussian_blur(spike, 2.0)
    assert float(out.sum()) == pytest.approx(1.0, abs=1e-5)
    assert float(out[0, 0, 20, 22] / out[0, 0, 20, 20]) == pytest.approx(math.exp(-4 / 8), rel=1e-4)


def test_mean_map_predicts_the_normalised_mean():
    model = MeanMap(full_size=64)
    mean = torch.rand(64, 64)
    model.set_mean_map(mean * 5)
    out = model(make_batch(3))["full"]
    torch.testing.assert_close(out, (mean / mean.sum()).expand(3, -1, -1))
    with pytest.raises(ValueError, match="mean_map"):
        model.set_mean_map(torch.rand(32, 32))
    with pytest.raises(ValueError, match="mean_map"):
        model.set_mean_map(-torch.rand(64, 64))


def test_prior_multiplies_the_full_map_by_the_mean_map_and_reaches_every_branch():
    torch.manual_seed(0)
    plain = SaliencyBranch("rgb", **DEMO).eval()
    with_prior = SaliencyBranch("rgb", **DEMO, prior=True).eval()
    with_prior.load_state_dict(plain.state_dict(), strict=False)  # same weights, prior still ones
    mean = torch.rand(64, 64) + 0.5
    mean[0, 0] = 0.0  # floored, never zero
    with_prior.set_mean_map(mean)
    batch = make_batch(2)
    with torch.no_grad():
        a, b = plain(batch), with_prior(batch)
    expected = (mean / mean.max()).clamp_min(1e-3)
    torch.testing.assert_close(b["full"], a["full"] * expected)
    torch.testing.assert_close(b["crop"], a["crop"])  # the crop stream has no prior
    plain.set_mean_map(mean)  # no prior: nothing changes
    assert not hasattr(plain, "prior_map")
    model = IntentionBranched(**DEMO, prior=True)
    model.set_mean_map(mean)
    maps = [b.prior_map for m in model.intentions for b in m.branches.values()]
    assert len(maps) == 8 and all(torch.equal(m, expected) for m in maps)
    with pytest.raises(ValueError, match="mean map"):
        with_prior.set_mean_map(torch.ones(8, 8))
