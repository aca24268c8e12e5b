"""Saliency metrics on a batch of 64 maps of 448x448: batched torch (one core) against a per-image float64 NumPy loop.

The reference evaluates the same formulas (MIT saliency benchmark) image by image in float64.
Prints maps/s for both, the ratio, and the largest difference between the two results.
"""

from __future__ import annotations

import time

import numpy as np
import torch

from gazeattn.metrics import functional as F

B, H, W, N_FIX = 64, 448, 448, 25
EPS = F.EPS


def reference(pred: np.ndarray, target: np.ndarray, fix: np.ndarray, base: np.ndarray) -> dict[str, float]:
    """All six metrics of one image (H, W), float64, straight from their definitions."""
    p, q = pred.astype(np.float64), target.astype(np.float64)
    pk, qk = p / (EPS + p.sum()), q / (EPS + q.sum())
    out = {"kld": float((qk * np.log(EPS + qk / (EPS + pk))).sum())}
    out["cc"] = float(np.corrcoef(p.ravel(), q.ravel())[0, 1])
    z = (p - p.mean()) / p.std()
    out["nss"] = float(z[fix].mean())

    def mm(x):
        x = (x - x.min()) / (x.max() - x.min())
        return x / x.sum()

    pm, qm, bm = mm(p), mm(q), mm(base.astype(np.float64))
    out["sim"] = float(np.minimum(pm, qm).sum())
    out["ig"] = float((np.log2(EPS + pm[fix]) - np.log2(EPS + bm[fix])).mean())
    thr = np.sort(p[fix])[::-1]
    n_fix, n = len(thr), p.size
    tp, fp = np.zeros(n_fix + 2), np.zeros(n_fix + 2)
    tp[-1] = fp[-1] = 1.0
    for k, t in enumerate(thr, start=1):
        above = int((p >= t).sum())
        tp[k] = k / n_fix
        fp[k] = (above - k) / (n - n_fix)
    out["auc"] = float(np.trapezoid(tp, fp))
    return out


FUNCTIONS = {
    "kld": lambda p, q, fix, base: F.kld(p, q),
    "cc": lambda p, q, fix, base: F.cc(p, q),
    "nss": lambda p, q, fix, base: F.nss(p, fix),
    "sim": lambda p, q, fix, base: F.sim(p, q),
    "ig": lambda p, q, fix, base: F.information_gain(p, fix, base),
    "auc": lambda p, q, fix, base: F.auc_judd(p, fix),
}


def batched(pred, target, fix, base) -> dict[str, torch.Tensor]:
    """All six metrics of the batch (B, H, W) with gazeattn.metrics.functional."""
    return {name: fn(pred, target, fix, base) for name, fn in FUNCTIONS.items()}


def make_data(seed: int = 0):
    """Smooth random maps: predictions, targets, 25 fixations per image and a centre-bias baseline."""
    gen = torch.Generator().manual_seed(seed)
    y, x = torch.meshgrid(torch.arange(H, dtype=torch.float32), torch.arange(W, dtype=torch.float32), indexing="ij")

    def blobs(n):
        c = torch.rand(B, n, 2, generator=gen) * torch.tensor([H, W])
        d = (y[None, None] - c[..., 0, None, None]) ** 2 + (x[None, None] - c[..., 1, None, None]) ** 2
        return torch.exp(-d / (2 * 30.0**2)).amax(dim=1)

    pred, target = blobs(3) + 0.01, blobs(2)
    fix = torch.zeros(B, H * W, dtype=torch.bool)
    fix.scatter_(1, torch.randint(0, H * W, (B, N_FIX), generator=gen), True)
    base = torch.exp(-((y - H / 2) ** 2 + (x - W / 2) ** 2) / (2 * 100.0**2))
    return pred, target, fix.view(B, H, W), base


def best_of(fn, repeats: int = 3) -> float:
    """Least CPU seconds of this (single-threaded) process over a few runs: fair on a shared machine."""
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return min(times)


def main() -> None:
    torch.set_num_threads(1)
    pred, target, fix, base = make_data()
    pn, tn, fn, bn = pred.numpy(), target.numpy(), fix.numpy(), base.numpy()
    ours = batched(pred, target, fix, base)
    ref = [reference(pn[i], tn[i], fn[i], bn) for i in range(B)]
    t_ours = best_of(lambda: batched(pred, target, fix, base))
    t_ref = best_of(lambda: [reference(pn[i], tn[i], fn[i], bn) for i in range(B)], repeats=2)
    print(f"saliency metrics, {B} maps of {H}x{W}, {N_FIX} fixations each, one thread (CPU time)")
    for name, fn_ in FUNCTIONS.items():
        diff = max(abs(float(ours[name][i]) - ref[i][name]) for i in range(B))
        t = best_of(lambda f=fn_: f(pred, target, fix, base))
        print(f"  {name:4s} {t * 1e3:7.1f} ms   max |batched - reference| = {diff:.2e}")
    print(f"batched torch float32 : {B / t_ours:8.1f} maps/s ({t_ours * 1e3:.0f} ms)")
    print(f"per-image numpy f64   : {B / t_ref:8.1f} maps/s ({t_ref * 1e3:.0f} ms)")
    print(f"ratio (batched / loop): {t_ref / t_ours:8.2f}x")


if __name__ == "__main__":
    main()
