"""Where the agents look: an attribution map of each trained agent's steering output on the test frames, compared
with the gaze model's map of the same frame.

The attribution is captum's IntegratedGradients of the steer output (of the frame's command head) with respect
to the agent's image inputs, from a black frame (the baseline) to the input in `steps` steps; the map of a frame
is |attribution| summed over the colour channels and, for the two-stack agents (dual, dual_raw), over both
stacks' inputs (they are the same pixels). The input is what the agent saw: for hard, soft and baseline the
masked frame, so a hard agent's map is zero where its mask is (it cannot look there); raw and dual_raw see the
whole frame, and whether their maps follow the gaze model's is the question. The gaze map is the sidecar the
masked agents trained with (the intention-branched model's map of that frame, `gazeattn predict`).

The frames are `frames` rows of the run's test split spaced evenly over it (the same rows for every run of the
same data). Per run: CC and KLD (gazeattn.metrics.functional; KLD of the gaze map from the attribution) of each
frame; per agent: the mean over seeds with a 95% interval (two-level: seeds, then frames), and against raw the
difference of CC with its interval and verdict ("above": looks more where the gaze model does than raw).
`gazeattn attribution` writes attribution.md, attribution.csv and fig_attribution.png (examples: the frame, the
gaze map, each agent's first seed's map, drawn over the frame).
"""

from __future__ import annotations

import csv
import glob
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from gazeattn import ownership
from gazeattn.data.driving_batch import collate, to_model_batch
from gazeattn.data.driving_datamodule import DrivingDataModule
from gazeattn.driving.checkpoint_agent import AGENT_MODELS
from gazeattn.driving.loading import RunConfig, load_run_model
from gazeattn.errors import DataError, GazeattnError
from gazeattn.io import atomic_path
from gazeattn.metrics.functional import cc, kld
from gazeattn.reports.table2 import in_agent_order
from gazeattn.stats import Comparison, compare, group_mean_interval

__all__ = ["RunAttribution", "attribute_run", "summarise", "markdown", "write_attribution", "attribution"]

TWO_STACKS = ("dual", "dual_raw")
STEER = 0  # the output attributed: steer (of steer, throttle, brake, speed)
# (name, label, higher is better, the claim against raw: looks more where the gaze model does than raw)
METRICS = (("cc", "CC", True, "above"), ("kld", "KLD", False, "below"))


@dataclass
class RunAttribution:
    """One run's attribution on its test frames: per-frame CC and KLD against the gaze maps, and the maps."""

    run: str
    agent: str
    seed: int | None
    cc: np.ndarray  # (N,)
    kld: np.ndarray  # (N,)
    frames: np.ndarray  # (N, 88, 200, 3) uint8, what the camera gave
    gaze: np.ndarray  # (N, 88, 200) float32, the gaze model's map
    maps: np.ndarray  # (N, 88, 200) float32, the agent's attribution


def _test_batch(cfg: RunConfig, frames: int) -> tuple[dict[str, torch.Tensor], DrivingDataModule]:
    """The loader batch of `frames` evenly spaced test rows of the run's data, with the gaze maps of every row."""
    args = cfg.data_args
    root = cfg.resolve(args.get("root"))
    if root is None:
        raise DataError(cfg.path, "data.init_args.root: missing (not an agent run)")
    attention_root = cfg.resolve(args.get("attention_root"))
    data = DrivingDataModule(root=str(root), input="dual", lam=float(args.get("lam", 0.5)),
                             attention_root=str(attention_root) if attention_root else None,
                             test_split=str(args.get("test_split", "SeqVal")),
                             speed_factor=float(args.get("speed_factor", 25.0)), towns=args.get("towns"))
    dataset = data.dataset(data.hparams.test_split)
    if len(dataset) == 0:
        raise DataError(root / data.hparams.test_split, "no test frames")
    rows = np.unique(np.linspace(0, len(dataset) - 1, min(frames, len(dataset))).round().astype(np.int64))
    return collate(dataset.__getitems__(rows)), data


def attribute_run(run: str | Path, frames: int = 32, steps: int = 32) -> RunAttribution:
    """The attribution of one trained agent run on `frames` of its test split (see the module docstring)."""
    from captum.attr import IntegratedGradients

    if frames < 1 or steps < 2:
        raise GazeattnError(f"frames >= 1 and steps >= 2 expected, got {frames}, {steps}")
    model, cfg = load_run_model(run, AGENT_MODELS)
    input = str(cfg.data_args.get("input", "raw"))
    loader, data = _test_batch(cfg, frames)
    gaze = loader["attention"].float()
    mean_map = torch.from_numpy(data.mean_map()) if input == "baseline" else None
    batch = to_model_batch(loader, input, float(cfg.data_args.get("lam", 0.5)), mean_map)  # uses a copy
    keys = ("image", "image_masked") if input in TWO_STACKS else ("image",)
    images = tuple(batch[k].contiguous().clone() for k in keys)

    def steer(*args: torch.Tensor) -> torch.Tensor:
        *ims, speed, command = args
        fixed = {"attention": batch["attention"]} if "attention" in batch else {}  # GMD, ViSaRL: the map, held fixed
        return model({**dict(zip(keys, ims, strict=True)), **fixed, "speed": speed, "command": command})[:, STEER]

    ig = IntegratedGradients(steer)
    with torch.enable_grad():
        attributions = ig.attribute(images, baselines=tuple(torch.zeros_like(x) for x in images),
                                    additional_forward_args=(batch["speed"], batch["command"]), n_steps=steps,
                                    internal_batch_size=max(len(images[0]), 1) * 4)
    maps = sum(a.detach().abs().sum(dim=1) for a in attributions).float()
    frames_np = loader["image"].permute(0, 2, 3, 1).contiguous().numpy()
    agent = str(cfg.task_args.get("agent") or input)
    return RunAttribution(str(run), agent, cfg.seed, cc(maps, gaze).numpy(), kld(maps, gaze).numpy(), frames_np,
                          gaze.numpy(), maps.numpy())


def summarise(results: Sequence[RunAttribution]) -> dict[str, dict[str, object]]:
    """Per agent: seeds, frames, and per metric its Estimate (mean over seeds, two-level interval) and, for CC
    and KLD, the Comparison against raw (None for raw itself or without raw)."""
    by_agent: dict[str, list[RunAttribution]] = {}
    for r in results:
        by_agent.setdefault(r.agent, []).append(r)
    out: dict[str, dict[str, object]] = {}
    for agent in in_agent_order(by_agent):
        runs = by_agent[agent]
        row: dict[str, object] = {"seeds": len(runs), "frames": len(runs[0].cc)}
        for name, label, higher, claim in METRICS:
            values = [getattr(r, name) for r in runs]
            row[name] = group_mean_interval(values)
            raw = [getattr(r, name) for r in by_agent.get("raw", [])]
            row[f"{name}_vs_raw"] = (compare(f"{agent} {label} vs raw", values, raw, claim=claim,
                                             higher_is_better=higher, items="test frames")
                                     if raw and agent != "raw" else None)
        out[agent] = row
    return out


def _versus(c: Comparison | None) -> str:
    return "—" if c is None else f"{c.cell(relative=False, decimals=3)}, {c.verdict}"


NOTE = (
    "Where the agents look: IntegratedGradients (captum) of each agent's steer output on its test frames, "
    "|attribution| summed over channels (and over both stacks for dual and dual_raw), against the gaze model's map "
    "of the same frame; CC (higher: more alike) and KLD (lower) with 95% intervals (two-level: seeds, then frames), "
    "and each agent against raw (difference, interval, verdict on \"looks more where the gaze model does than "
    "raw\"). hard, soft and baseline are attributed on the masked frames they saw."
)


def markdown(summary: Mapping[str, Mapping[str, object]]) -> str:
    """The attribution table, one row per agent."""
    head = ["Agent", "seeds", "frames", "CC", "KLD", "CC vs raw", "KLD vs raw"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for agent, row in summary.items():
        lines.append("| " + " | ".join([agent, str(row["seeds"]), str(row["frames"]), row["cc"].cell(3),
                                        row["kld"].cell(3), _versus(row["cc_vs_raw"]),
                                        _versus(row["kld_vs_raw"])]) + " |")
    return "\n".join(lines) + "\n"


def _figure(results: Sequence[RunAttribution], path: Path, examples: int = 3) -> None:
    """Examples: per frame, the frame, the gaze map and each agent's (first seed's) map over it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gazeattn.overlays import overlay

    first: dict[str, RunAttribution] = {}
    for r in sorted(results, key=lambda r: (r.seed is None, r.seed or 0)):
        first.setdefault(r.agent, r)
    agents = in_agent_order(first)
    ref = first[agents[0]]
    rows = np.unique(np.linspace(0, len(ref.cc) - 1, min(examples, len(ref.cc))).round().astype(int))
    fig, axes = plt.subplots(len(rows), 2 + len(agents), figsize=(2.2 * (2 + len(agents)), 1.3 * len(rows)),
                             squeeze=False)
    for i, k in enumerate(rows):
        panels = [("frame", ref.frames[k]), ("gaze model", overlay(ref.frames[k], ref.gaze[k]))]
        panels += [(a, overlay(ref.frames[k], first[a].maps[k])) for a in agents]
        for ax, (title, image) in zip(axes[i], panels, strict=True):
            ax.imshow(image)
            ax.set_axis_off()
            if i == 0:
                ax.set_title(title, fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    plt.close(fig)


def write_attribution(results: Sequence[RunAttribution], out: str | Path) -> str:
    """attribution.md (note and table), attribution.csv and fig_attribution.png into folder `out`; the Markdown."""
    if not results:
        raise GazeattnError("runs: no agent runs to attribute")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary = summarise(results)
    text = NOTE + "\n\n" + markdown(summary) + "\n![examples](fig_attribution.png)\n"
    with atomic_path(out / "attribution.md") as tmp:
        tmp.write_text(text)
    fields = ["agent", "seeds", "frames"]
    for name, *_ in METRICS:
        fields += [name, f"{name}_low", f"{name}_high", f"{name}_vs_raw", f"{name}_vs_raw_low",
                   f"{name}_vs_raw_high", f"{name}_verdict_vs_raw"]
    with atomic_path(out / "attribution.csv") as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        for agent, row in summary.items():
            line: dict[str, object] = {"agent": agent, "seeds": row["seeds"], "frames": row["frames"]}
            for name, *_ in METRICS:
                e, c = row[name], row[f"{name}_vs_raw"]
                line.update({name: e.value, f"{name}_low": e.low, f"{name}_high": e.high})
                line.update({f"{name}_vs_raw": c.diff if c else "", f"{name}_vs_raw_low": c.low if c else "",
                             f"{name}_vs_raw_high": c.high if c else "",
                             f"{name}_verdict_vs_raw": c.verdict if c else ""})
            writer.writerow(line)
    _figure(results, out / "fig_attribution.png")
    return text


def attribution(runs: list[str] | None = None, out: Path = Path("reports/attribution"), frames: int = 32, steps: int = 32) -> str:
    """Where the agents look: attribution maps of trained agent runs against the gaze model's maps (see the module
    docstring); writes attribution.md, attribution.csv and fig_attribution.png into `out`.

    Args:
        runs: agent run folders or glob patterns (e.g. lightning_logs/demo/agents/*/seed*).
        out: the folder to write into.
        frames: test frames per run (evenly spaced over the test split).
        steps: IntegratedGradients steps from the black frame to the input.
    """
    ownership.claim(out, "gazeattn attribution")
    if not runs:
        raise GazeattnError("runs: give at least one agent run folder or pattern")
    found = sorted({p for pattern in runs for p in (glob.glob(pattern) or [pattern])})
    missing = [p for p in found if not Path(p, "config.yaml").is_file()]
    if missing:
        raise DataError(missing[0], "not a trained run folder (no config.yaml)")
    results = []
    for k, run in enumerate(found, 1):
        results.append(attribute_run(run, frames, steps))
        print(f"attribution: {k}/{len(found)} {run}", flush=True)
    text = write_attribution(results, out)
    print(text, end="")
    return text
