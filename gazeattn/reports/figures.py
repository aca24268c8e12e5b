"""The report's figures: attention overlays (Figure 5), masks (Figure 4), test error curves (Figure 7), closed-loop
success and driving score (Table III's), and the study's differences against training-set size."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from gazeattn.io import atomic_path
from gazeattn.overlays import overlay


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: str | Path) -> Path:
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=path.suffix.lstrip(".") or "png", dpi=120, bbox_inches="tight")
    _pyplot().close(fig)
    return path


def figure_masks(image: np.ndarray, attention: np.ndarray, mean_map: np.ndarray, lam: float,
                 path: str | Path) -> Path:
    """Figure 4: raw, soft, hard and baseline masking of one frame (H, W, 3) uint8, side by side."""
    from gazeattn import masks

    panels = {
        "Raw": image,
        f"Soft (lambda={lam:g})": masks.soft(image, attention, lam),
        "Hard": masks.hard(image, attention),
        "Baseline (mean map)": masks.baseline(image, mean_map),
    }
    plt = _pyplot()
    fig, axes = plt.subplots(1, 4, figsize=(16, 2.4))
    for ax, (title, panel) in zip(axes, panels.items(), strict=True):
        ax.imshow(panel)
        ax.set_title(title)
        ax.axis("off")
    return _save(fig, path)


def figure_predictions(frames: Sequence[np.ndarray], predicted: Sequence[np.ndarray],
                       ground_truth: Sequence[np.ndarray], path: str | Path,
                       titles: Sequence[str] | None = None) -> Path:
    """Figure 5: per test frame, the ground-truth fixation map (top) and the predicted map (bottom) over the frame."""
    n = len(frames)
    if not (len(predicted) == len(ground_truth) == n and n > 0):
        raise ValueError(f"frames, predicted, ground_truth: expected equal non-zero lengths, got "
                         f"{n}, {len(predicted)}, {len(ground_truth)}")
    plt = _pyplot()
    fig, axes = plt.subplots(2, n, figsize=(3.2 * n, 6.0), squeeze=False)
    for i in range(n):
        for row, (name, maps) in enumerate((("ground truth", ground_truth), ("predicted", predicted))):
            ax = axes[row, i]
            ax.imshow(overlay(frames[i], maps[i]))
            ax.set_title(f"{titles[i]}: {name}" if titles else name, fontsize=9)
            ax.axis("off")
    return _save(fig, path)


def figure_curves(curves: Mapping[str, Sequence[Sequence[tuple[int, float]]]], path: str | Path,
                  ylabel: str, title: str = "", levels: Mapping[str, float] | None = None) -> Path:
    """Figure 7: a metric against training steps, one line per agent (the mean over seeds; the band: the seeds'
    range, min to max, at each step), and `levels` (e.g. the image-blind predictor's) as dashed horizontal lines."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for name, runs in curves.items():
        runs = [r for r in runs if len(r)]
        if not runs:
            continue
        common = sorted(set.intersection(*(set(s for s, _ in r) for r in runs)))
        if not common:
            continue
        values = np.array([[dict(r)[s] for s in common] for r in runs], dtype=np.float64)
        line, = ax.plot(common, values.mean(axis=0), marker="o", ms=3, label=f"{name} (n={len(runs)})")
        ax.fill_between(common, values.min(axis=0), values.max(axis=0), alpha=0.2, color=line.get_color())
    for k, (name, value) in enumerate((levels or {}).items()):
        ax.axhline(value, ls="--", lw=1.2, color=("k", "0.45")[k % 2], label=name)
    ax.set_xlabel("training step")
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    return _save(fig, path)


def figure_versus_size(series: Mapping[str, Sequence[tuple[float, float, float, float]]], path: str | Path,
                       xlabel: str = "training frames", ylabel: str = "MAE difference to raw (%)", title: str = "",
                       levels: Mapping[str, float] | None = None, dashed: Sequence[str] = ()) -> Path:
    """A relative difference against training-set size (log x): per series {label: [(size, difference, low,
    high), ...]} (fractions, drawn in %) a line with error bars and a band over its interval, the series dodged a
    little sideways so that equal ones stay apart; those named in `dashed` dashed (another reference); `levels`
    (e.g. the paper's) as dotted horizontal lines."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.8, 4.2))
    ax.axhline(0.0, color="k", lw=1.0)
    drawn = [(name, sorted(points)) for name, points in series.items() if points]
    for k, (name, points) in enumerate(drawn):
        size, mid, low, high = (np.array(v, np.float64) for v in zip(*points, strict=True))
        x = size * 1.04 ** (k - (len(drawn) - 1) / 2)
        mid, low, high = 100 * mid, 100 * low, 100 * high
        line = ax.errorbar(x, mid, yerr=[mid - low, high - mid], marker="o", ms=4, capsize=3, label=name,
                           ls="--" if name in dashed else "-")
        ax.fill_between(x, low, high, alpha=0.12, color=line[0].get_color())
    for k, (name, value) in enumerate((levels or {}).items()):
        ax.axhline(100 * value, ls=":", lw=1.2, color=("0.3", "0.55")[k % 2], label=name)
    ax.set_xscale("log")
    ticks = sorted({float(p[0]) for _, points in drawn for p in points})
    if ticks:
        ax.set_xticks(ticks, [f"{t:,.0f}" for t in ticks])
        ax.tick_params(axis="x", which="minor", labelbottom=False)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return _save(fig, path)


def figure_driving(table: Sequence[Mapping], path: str | Path) -> Path:
    """Table III's figure: each agent's success rate (%) and driving score, mean over seeds with ±1 std bars."""
    plt = _pyplot()
    names = [str(e["agent"]) for e in table]
    fig, axes = plt.subplots(1, 2, figsize=(max(6.4, 0.9 * len(names) + 2), 3.6))
    for ax, (metric, label, scale) in zip(axes, (("success_rate", "success rate (%)", 100.0),
                                                 ("driving_score", "driving score (0-1)", 1.0)), strict=True):
        mean = np.array([float(e[f"{metric}_mean"]) for e in table])
        std = np.array([float(e[f"{metric}_std"]) for e in table])
        colors = ["0.35" if n in ("expert", "blind") else "C0" for n in names]
        ax.bar(range(len(names)), mean, yerr=std, color=colors, capsize=3)
        ax.set_xticks(range(len(names)), names, rotation=45, ha="right")
        ax.set_ylim(0, scale * 1.05)
        ax.set_ylabel(label)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle("Closed loop: the agents driving the suite (grey: expert and image-blind bounds)")
    fig.tight_layout()
    return _save(fig, path)
