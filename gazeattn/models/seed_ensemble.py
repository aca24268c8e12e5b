"""Seed ensembles: N independent copies of a CIL or dual-branch agent (gazeattn.models.cil) run as one model.

Every copy keeps its own weights, batch norm statistics and batch ((N, B, ...) inputs, copy i on batch i).
Every parameter and buffer is stored stacked, (N, *its lone shape), under the lone net's state-dict key, so
`seed_state_dict(i)` is seed i's lone state dict (it loads into a plain CIL with strict=True), and a
`SeedEnsemble(nets)` of lone nets and `load_seed_state_dict` go the other way. Adam is elementwise (and the
agents train without weight decay), so one Adam over the stacked weights is N lone Adams. `build` gives each
seed the initialisation a lone run of that seed gets (`torch.manual_seed(seed)`, then the net, as
`gazeattn fit --seed_everything seed` does: tests/test_seed_ensemble.py checks it against the command).

Two ways to run the copies (`kernels`):
- `lone` (the default): each seed's layers on its own batch with the lone net's kernels, the seeds' conv stacks on
  `threads` threads at once (forward and backward: their graphs are independent). The values are a lone net's,
  bit for bit (gradients included; Adam's fused kernel then rounds a few weights 1 ulp apart).
- `batched`: one grouped convolution per layer (groups=N) over the seeds' frames stacked along the channels,
  (B, N * 3, H, W), so seed i's channels only meet seed i's kernels, batch norm over the N * C channels (each
  seed's channel normalised over its own batch: the lone statistics), batched matrix products (`torch.baddbmm`)
  for the linear layers. The same values to float rounding.
On a 2-core AMD EPYC (Zen 3, AVX2, fp32, 2026-12-23; benchmarks/bench_seed_ensemble.py) at the study's size
(width 1/8, batch 64) the convolutions are ~70% of a step and oneDNN's grouped ones cost 2-4x the lone ones per
seed: a 10-seed step took 3.3 s of CPU batched, 3.7 s under torch.func's vmap (which batches convs the same way),
0.9 s with the lone kernels, against 0.09-0.11 s for a lone net. So a seed costs what it costs alone; what an
ensemble saves is the processes (start-up, loader workers, contention between them), not compute.

Dropout: the study trains without it (dropout 0), where an ensemble equals its lone runs. With dropout > 0
each seed draws masks of its own, but not the lone run's masks (a lone run draws them from the global RNG,
reseeded per step).
"""

from __future__ import annotations

import functools
from collections import OrderedDict
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Literal, get_args

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from gazeattn.models.cil import CIL, DualBranchCIL
from gazeattn.vocab import COMMANDS

Agent = CIL | DualBranchCIL
Kernels = Literal["lone", "batched"]
IMAGE_STACKS = {CIL: (("convs", "image"),),
                DualBranchCIL: (("convs_raw", "image"), ("convs_masked", "image_masked"))}


def _mangle(key: str) -> str:
    return key.replace(".", "__")  # module attribute names cannot hold dots


def build(cls: type[Agent], seeds: Sequence[int], kernels: Kernels = "lone", threads: int = 1,
          contiguous_norm_below: int = 0, **kwargs: object) -> SeedEnsemble:
    """An ensemble of `cls(**kwargs)` nets, seed i's initialised after `torch.manual_seed(seeds[i])` as a lone run
    is (`SeedEnsemble` says what the other arguments do); torch's global RNG is left as the last seed's
    construction left it."""
    nets = []
    for seed in seeds:
        torch.manual_seed(seed)
        nets.append(cls(**kwargs))
    return SeedEnsemble(nets, kernels, threads, contiguous_norm_below)


@functools.cache
def _pool(threads: int) -> ThreadPoolExecutor:
    """A thread pool kept for the process (torch's kernels release the GIL: the threads compute at once)."""
    return ThreadPoolExecutor(threads, thread_name_prefix="seed-convs")


class _ParallelConvs(torch.autograd.Function):
    """Every seed's conv stack on a thread pool, forward and backward: (ensemble, prefix, frames (N, B, 3, H, W),
    the stack's stacked parameters...) -> (N, B, F). Each seed's graph is built on detached leaves of its slices
    of the parameters; the backward differentiates each seed's graph on its thread and stacks the gradients."""

    @staticmethod
    def forward(ctx, ensemble: SeedEnsemble, prefix: str, frames: Tensor, *params: Tensor) -> Tensor:
        keys = ensemble.conv_keys(prefix)

        def run(i: int) -> tuple[list[Tensor], Tensor]:
            with torch.enable_grad():  # grad mode is per thread, and off inside a Function's forward
                leaves = {k: p[i].detach().requires_grad_() for k, p in zip(keys, params, strict=True)}
                return list(leaves.values()), ensemble.seed_convs(prefix, frames[i], i, leaves)

        ctx.graphs = list(_pool(ensemble.threads).map(run, range(ensemble.n)))
        ctx.threads = ensemble.threads
        return torch.stack([out.detach() for _, out in ctx.graphs])

    @staticmethod
    def backward(ctx, grad: Tensor) -> tuple[Tensor | None, ...]:
        graphs, ctx.graphs = ctx.graphs, None

        def run(i: int) -> tuple[Tensor, ...]:
            leaves, out = graphs[i]
            return torch.autograd.grad(out, leaves, grad[i])

        grads = list(_pool(ctx.threads).map(run, range(len(graphs))))
        return (None, None, None, *(torch.stack(g) for g in zip(*grads, strict=True)))


def grouped_frames(frames: Tensor) -> Tensor:
    """(N, B, 3, H, W) frames of N seeds -> (B, N * 3, H, W), the grouped convs' input: a view where the memory
    is laid out (B, H, W, N, 3) or (B, N, 3, H, W), else a copy (`gazeattn.data.seed_batches` delivers each
    seed's lone batch, (N, B, H, W, 3), which the `lone` kernels take as it is)."""
    n, b, c, h, w = frames.shape
    return frames.transpose(0, 1).reshape(b, n * c, h, w)


class SeedEnsemble(nn.Module):
    """N copies of a CIL / DualBranchCIL: {image (and image_masked) (N, B, 3, 88, 200), speed (N, B, 1),
    command (N, B)} -> (N, B, 4), copy i on batch i. Built from N lone nets of one architecture."""

    def __init__(self, nets: Sequence[Agent], kernels: Kernels = "lone", threads: int = 1,
                 contiguous_norm_below: int = 0) -> None:
        """kernels: `lone` runs every layer of every seed on its own batch with the lone net's kernels (the lone
        net's values, bit for bit), `batched` one grouped convolution per layer over the seeds' channel-stacked
        frames and batched matrix products (the same values to float rounding; slower on the CPUs measured:
        benchmarks/bench_seed_ensemble.py); threads: with `lone`, the seeds' conv stacks run on this many threads
        at once, forward and backward (their graphs are independent; give torch one intra-op thread each);
        contiguous_norm_below: batch norm over fewer channels per seed runs on contiguous activations
        (`gazeattn.precision.Choice.contiguous_batch_norm_below`)."""
        super().__init__()
        if kernels not in get_args(Kernels):
            raise ValueError(f"kernels: expected one of {get_args(Kernels)}, got {kernels!r}")
        if threads < 1:
            raise ValueError(f"threads: expected >= 1, got {threads}")
        self.kernels, self.threads, self.contiguous_norm_below = kernels, threads, contiguous_norm_below
        if not nets:
            raise ValueError("nets: an ensemble needs at least one net")
        kind = type(nets[0])
        if kind not in IMAGE_STACKS or any(type(net) is not kind for net in nets):
            raise ValueError(f"nets: expected N nets of one of {[c.__name__ for c in IMAGE_STACKS]}, got "
                             f"{sorted({type(net).__name__ for net in nets})}")
        states = [net.state_dict() for net in nets]
        shapes = {k: v.shape for k, v in states[0].items()}
        for i, state in enumerate(states[1:], 1):
            if {k: v.shape for k, v in state.items()} != shapes:
                raise ValueError(f"nets: net {i} has other layer sizes than net 0 (another width?)")
        self.kind, self.n = kind, len(nets)
        self.keys = list(states[0])
        names = dict(nets[0].named_parameters())
        for key in self.keys:
            stacked = torch.stack([state[key] for state in states]).clone()
            if key in names:
                self.register_parameter(_mangle(key), nn.Parameter(stacked, requires_grad=names[key].requires_grad))
            else:
                self.register_buffer(_mangle(key), stacked)
        modules = dict(nets[0].named_modules())
        self.strides = {prefix: [m.stride for m in modules[prefix] if isinstance(m, nn.Conv2d)]
                        for prefix, _ in IMAGE_STACKS[kind]}
        norms = [m for m in nets[0].modules() if isinstance(m, nn.BatchNorm2d)]
        self.momentum, self.eps = norms[0].momentum, norms[0].eps
        self.dropout = {name: m.p for name, m in modules.items() if isinstance(m, nn.Dropout)}
        self.train(nets[0].training)

    def stacked(self, key: str) -> Tensor:
        """The (N, *lone shape) tensor of a lone state-dict key."""
        return getattr(self, _mangle(key))

    def seed_state_dict(self, i: int) -> OrderedDict[str, Tensor]:
        """Copy i's weights and buffers as a lone net's state dict (its keys, order and shapes), detached copies."""
        if not 0 <= i < self.n:
            raise IndexError(f"seed index {i} outside 0..{self.n - 1}")
        return OrderedDict((key, self.stacked(key)[i].detach().clone()) for key in self.keys)

    @torch.no_grad()
    def load_seed_state_dict(self, i: int, state: dict[str, Tensor]) -> None:
        """Copy i's weights and buffers from a lone net's state dict (every key, exact shapes)."""
        if set(state) != set(self.keys):
            missing, extra = sorted(set(self.keys) - set(state)), sorted(set(state) - set(self.keys))
            raise KeyError(f"state dict of another architecture: missing {missing[:3]}, unexpected {extra[:3]}")
        for key in self.keys:
            self.stacked(key)[i].copy_(state[key])

    # --- the layers, batched over the seeds ----------------------------------------------------------------------
    def conv_keys(self, prefix: str) -> list[str]:
        """The lone keys of the conv stack `prefix`'s parameters (its convs' and batch norms' weights and biases)."""
        names = {_mangle(k) for k, p in self.named_parameters()}
        return [k for k in self.keys if k.startswith(prefix + ".") and _mangle(k) in names]

    def _conv_layer(self, prefix: str, j: int, x: Tensor, seed: int | None, given: dict[str, Tensor] | None) -> Tensor:
        """Conv, batch norm and ReLU `j` of the stack `prefix`: of seed `seed` on its (B, 3 or C, H, W) batch (with
        its parameters from `given` where given), or of every seed (None) on the grouped (B, N * C, H, W) ones."""
        conv, norm = f"{prefix}.{3 * j}", f"{prefix}.{3 * j + 1}"

        def get(key: str) -> Tensor:
            if given is not None and key in given:
                return given[key]
            t = self.stacked(key)
            return t.flatten(0, 1) if seed is None else t[seed]

        x = F.conv2d(x, get(f"{conv}.weight"), get(f"{conv}.bias"), stride=self.strides[prefix][j],
                     groups=self.n if seed is None else 1)
        if self.training:
            tracked = self.stacked(f"{norm}.num_batches_tracked")
            (tracked if seed is None else tracked[seed]).add_(1)
        if x.shape[1] < self.contiguous_norm_below * (self.n if seed is None else 1):
            x = x.contiguous()  # as gazeattn.precision.contiguous_batch_norm has the lone net do
        x = F.batch_norm(x, get(f"{norm}.running_mean"), get(f"{norm}.running_var"), get(f"{norm}.weight"),
                         get(f"{norm}.bias"), self.training, self.momentum, self.eps)
        return F.relu(x, inplace=True)

    def seed_convs(self, prefix: str, frames: Tensor, seed: int, given: dict[str, Tensor] | None = None) -> Tensor:
        """Seed `seed`'s conv stack `prefix` on its (B, 3, H, W) frames -> (B, F) (parameters from `given`, where
        given: {lone key: tensor of the lone shape})."""
        x = frames
        for j in range(len(self.strides[prefix])):
            x = self._conv_layer(prefix, j, x, seed, given)
        return x.flatten(1)

    def _convs(self, prefix: str, frames: Tensor) -> Tensor:
        """(N, B, 3, H, W) frames (or grouped (B, N * 3, H, W) ones) through the stack `prefix` -> (N, B, F)."""
        if self.kernels == "batched" or frames.ndim == 4:
            x = grouped_frames(frames) if frames.ndim == 5 else frames
            for j in range(len(self.strides[prefix])):
                x = self._conv_layer(prefix, j, x, None, None)
            return x.reshape(x.shape[0], self.n, -1).transpose(0, 1)
        if self.threads > 1 and torch.is_grad_enabled():
            keys = self.conv_keys(prefix)
            return _ParallelConvs.apply(self, prefix, frames, *(self.stacked(k) for k in keys))
        if self.threads > 1:
            inference = torch.is_inference_mode_enabled()  # grad and inference modes are per thread

            def run(i: int) -> Tensor:
                with torch.inference_mode(inference), torch.no_grad():
                    return self.seed_convs(prefix, frames[i], i)

            return torch.stack(list(_pool(self.threads).map(run, range(self.n))))
        return torch.stack([self.seed_convs(prefix, frames[i], i) for i in range(self.n)])

    def _linear(self, layer: str, x: Tensor) -> Tensor:
        """(N, B, F_in) -> (N, B, F_out) through each seed's own linear layer `layer`."""
        weight, bias = self.stacked(f"{layer}.weight"), self.stacked(f"{layer}.bias")
        if self.kernels == "lone":
            return torch.stack([F.linear(x[i], weight[i], bias[i]) for i in range(self.n)])
        return torch.baddbmm(bias.unsqueeze(1), x, weight.transpose(1, 2))

    def _fc(self, block: str, x: Tensor) -> Tensor:
        """A CIL FC block (linear, dropout, ReLU) of every seed: (N, B, F_in) -> (N, B, F_out)."""
        x = self._linear(f"{block}.0", x)
        p = self.dropout[f"{block}.1"]
        if p > 0:
            x = F.dropout(x, p, self.training)
        return F.relu(x, inplace=True)

    def _heads(self, joint: Tensor, command: Tensor) -> Tensor:
        """(N, B, F) joint features, (N, B) commands -> (N, B, 4): every seed's five heads, then each sample's
        command's head. `batched`: one product per layer over the N * 5 heads."""
        n, b, _ = joint.shape
        heads = len(COMMANDS)
        if self.kernels == "lone":
            x = joint.unsqueeze(1).expand(n, heads, b, joint.shape[2])
            block = [self._fc(f"control.heads.{h}.0", x[:, h]) for h in range(heads)]
            block = [self._fc(f"control.heads.{h}.1", y) for h, y in enumerate(block)]
            outputs = torch.stack([self._linear(f"control.heads.{h}.2", y) for h, y in enumerate(block)], dim=1)
        else:
            x = joint.unsqueeze(1).expand(n, heads, b, joint.shape[2]).reshape(n * heads, b, -1)
            for layer, relu in (("0.0", True), ("1.0", True), ("2", False)):
                weight = torch.stack([self.stacked(f"control.heads.{h}.{layer}.weight") for h in range(heads)], 1)
                bias = torch.stack([self.stacked(f"control.heads.{h}.{layer}.bias") for h in range(heads)], 1)
                x = torch.baddbmm(bias.flatten(0, 1).unsqueeze(1), x, weight.flatten(0, 1).transpose(1, 2))
                if relu:
                    p = self.dropout[f"control.heads.0.{layer[0]}.1"]
                    if p > 0:
                        x = F.dropout(x, p, self.training)
                    x = F.relu(x, inplace=True)
            outputs = x.reshape(n, heads, b, -1)  # (N, 5, B, 4)
        index = command.reshape(n, 1, b, 1).expand(n, 1, b, outputs.shape[3])
        return outputs.gather(1, index).squeeze(1)

    def forward(self, batch: dict[str, Tensor]) -> Tensor:
        """Steer, throttle, brake, speed (N, B, 4): copy i's controls on batch i. `image` (and `image_masked`):
        (N, B, 3, H, W), or already grouped (B, N * 3, H, W) (`grouped_frames`)."""
        features = [self._convs(prefix, batch[key]) for prefix, key in IMAGE_STACKS[self.kind]]
        x = self._fc("image_fc.1", self._fc("image_fc.0", torch.cat(features, dim=2)))
        speed = self._fc("control.speed.1", self._fc("control.speed.0", batch["speed"]))
        joint = self._fc("control.joint", torch.cat([x, speed], dim=2))
        return self._heads(joint, batch["command"])
