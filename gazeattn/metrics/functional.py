"""Per-image saliency metrics over batches: maps (B, H, W) -> scores (B,), MIT saliency benchmark definitions.

`eps` defaults to EPS = 1e-7, the DR(eye)VE value (its loss uses 1e-7, its metrics float32 eps 1.19e-7),
so the KLD loss and the KLD metric are one formula. The MIT benchmark uses 2.2204e-16 (float64 eps);
the choice only matters where the prediction is (almost) zero on ground-truth mass: log(eps) caps the
penalty at 16.1 nats with 1e-7 against 36.0 with 2.2e-16 (IG: 23.3 against 52 bits).
Other choices, where the references are silent or differ:
- kld normalises with an eps in the denominator as DR(eye)VE does (P = pred / (eps + sum)); MIT divides
  by the plain sum. The difference is O(eps) for any map with mass. With eps, identical maps give about
  -N eps (each pixel adds Q log(eps + Q / (eps + Q)) ~ -eps), not exactly 0.
- A constant map has no spread: its z-scored NSS and its CC are 0 (pysaliency gives NaN); for SIM and IG
  its min-max scaling is taken as the uniform map (MIT gives NaN).
- nss uses the population standard deviation (numpy / pysaliency); the MIT MATLAB code uses N - 1.
- auc_judd has no random jitter (the MIT code adds 1e-7 noise to break ties): ties count as above.
- Images without any fixation give NaN for nss, information_gain and auc_judd (undefined there).
All functions work in the input's floating dtype; reductions are per image over H x W. The work is
memory-bound: each function makes few passes over the maps and runs over chunks of about CHUNK pixels,
so its temporaries stay in cache (and are not fresh page-faulted allocations of the whole batch).
Passes over the (B, H, W) data (reductions + elementwise ops + dot products; the NumPy loop of the same
formulas makes about twice as many, in float64): kld 2 + 5 + 1, cc 2 + 2 + 3, nss 1 + 1 + 1, sim 5 + 5 + 0,
information_gain 2 + 0 + 0 (min and sum of pred; the rest only at the fixated pixels), auc_judd one
binary search of every pixel among its image's fixated values plus one histogram scatter; the
fixation-based ones also read the bool fixation map once to find the fixated pixels.
"""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = ["EPS", "kld", "cc", "nss", "sim", "information_gain", "auc_judd"]

EPS = 1e-7
CHUNK = 2**18  # pixels per chunk (1 MiB of float32)


def _check_maps(name: str, x: Tensor, like: Tensor | None = None) -> Tensor:
    if not isinstance(x, Tensor):
        raise ValueError(f"{name}: expected a torch.Tensor of shape (B, H, W), got {type(x).__name__}")
    if x.ndim != 3:
        raise ValueError(f"{name}: expected shape (B, H, W), got {tuple(x.shape)}")
    if like is not None and x.shape != like.shape:
        raise ValueError(f"{name}: expected shape {tuple(like.shape)} like pred, got {tuple(x.shape)}")
    if like is None and not x.is_floating_point():
        raise ValueError(f"{name}: expected a floating dtype, got {x.dtype}")
    return x.flatten(1)


def _check_fixations(fixations: Tensor, pred: Tensor) -> Tensor:
    fix = _check_maps("fixations", fixations, pred)
    if fix.dtype != torch.bool:
        raise ValueError(f"fixations: expected a bool map, got {fix.dtype}")
    return fix


def _chunked(fn, *maps: Tensor) -> Tensor:
    """fn over row chunks of (B, N) maps of about CHUNK pixels each, results (b,) concatenated to (B,)."""
    rows = max(1, CHUNK // max(1, maps[0].shape[1]))
    if maps[0].shape[0] <= rows:
        return fn(*maps)
    return torch.cat([fn(*parts) for parts in zip(*(m.split(rows) for m in maps), strict=True)])


def _tiny(x: Tensor) -> float:
    return torch.finfo(x.dtype).tiny


def kld(pred: Tensor, target: Tensor, eps: float = EPS) -> Tensor:
    """KL divergence D(target || pred) of (B, H, W) maps -> (B,): sum Q log(eps + Q / (eps + P)), P, Q sum-normalised.

    Differentiable in pred (this is the DR(eye)VE loss). Q (the ground truth) is the reference distribution.
    """
    p = _check_maps("pred", pred)
    q = _check_maps("target", target, pred).to(p.dtype)
    return _chunked(lambda a, b: _kld(a, b, eps), p, q)


def _kld(p: Tensor, q: Tensor, eps: float) -> Tensor:
    # P = p / a, Q = q / c with a = eps + sum p, c = eps + sum q; Q / (eps + P) = q / (p c / a + eps c)
    a = eps + p.sum(dim=1, keepdim=True)
    c = eps + q.sum(dim=1, keepdim=True)
    ratio = p * (c / a)
    ratio = q / ratio.add_(eps * c)
    return torch.linalg.vecdot(q, ratio.add_(eps).log_()) / c.squeeze(1)


def cc(pred: Tensor, target: Tensor) -> Tensor:
    """Pearson correlation coefficient of (B, H, W) maps -> (B,); 0 where either map is constant."""
    p = _check_maps("pred", pred)
    q = _check_maps("target", target, pred).to(p.dtype)
    return _chunked(_cc, p, q)


def _cc(p: Tensor, q: Tensor) -> Tensor:
    pc = p - p.mean(dim=1, keepdim=True)
    qc = q - q.mean(dim=1, keepdim=True)
    denom = (torch.linalg.vecdot(pc, pc) * torch.linalg.vecdot(qc, qc)).sqrt()
    cov = torch.linalg.vecdot(pc, qc)
    return torch.where(denom > 0, cov / denom.clamp_min(_tiny(p)), torch.zeros_like(cov))


def _std_mean(x: Tensor) -> tuple[Tensor, Tensor]:
    """Population standard deviation and mean (B,) of (B, N), centred first (no cancellation)."""
    mean = x.mean(dim=1, keepdim=True)
    xc = x - mean
    return (torch.linalg.vecdot(xc, xc) / x.shape[1]).sqrt(), mean.squeeze(1)


def _per_image_mean(values: Tensor, image: Tensor, batch: int) -> Tensor:
    """Mean (B,) of values (K,) grouped by their image index (K,); NaN for an image with none."""
    total = torch.zeros(batch, dtype=values.dtype, device=values.device).index_add_(0, image, values)
    return total / torch.bincount(image, minlength=batch).to(values.dtype)


def nss(pred: Tensor, fixations: Tensor) -> Tensor:
    """Normalised scanpath saliency (B,): mean of the z-scored pred (B, H, W) at the fixated pixels (B, H, W) bool."""
    p = _check_maps("pred", pred)
    fix = _check_fixations(fixations, pred)
    std, mean = _chunked(lambda x: torch.stack(_std_mean(x), dim=1), p).unbind(1)
    b, i = fix.nonzero(as_tuple=True)
    at_fix = _per_image_mean(p[b, i], b, p.shape[0])
    return torch.where(std > 0, (at_fix - mean) / std.clamp_min(_tiny(p)), at_fix * 0)


def _minmax_sum_normaliser(x: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """Minimum, scale and flat flag (B, 1) with (x - min) * scale = x min-max scaled to [0, 1], then sum-normalised.

    Min-max scaling then dividing by the sum is (x - min) / (sum x - N min), no max needed;
    a constant map (flat: zero spread) is taken as the uniform map 1 / N.
    """
    lo = x.amin(dim=1, keepdim=True)
    mass = x.sum(dim=1, keepdim=True) - x.shape[1] * lo
    return lo, 1.0 / mass.clamp_min(_tiny(x)), mass <= 0


def sim(pred: Tensor, target: Tensor) -> Tensor:
    """Similarity (histogram intersection) of (B, H, W) maps -> (B,): both min-max scaled, sum-normalised, sum of minima."""
    p = _check_maps("pred", pred)
    q = _check_maps("target", target, pred).to(p.dtype)
    return _chunked(_sim, p, q)


def _sim(p: Tensor, q: Tensor) -> Tensor:
    pn, qn = (_minmax_sum_normalised(x) for x in (p, q))
    return torch.minimum(pn, qn, out=pn).sum(dim=1)


def _minmax_sum_normalised(x: Tensor) -> Tensor:
    lo, scale, flat = _minmax_sum_normaliser(x)
    out = (x - lo).mul_(scale)
    return torch.where(flat, 1.0 / x.shape[1], out) if bool(flat.any()) else out


def information_gain(pred: Tensor, fixations: Tensor, baseline: Tensor, eps: float = EPS) -> Tensor:
    """Information gain (B,) in bits per fixation of pred over baseline (H, W) or (B, H, W): mean log2(eps + p) - log2(eps + b).

    Both maps are min-max scaled and sum-normalised first; only the fixated pixels are transformed.
    """
    p = _check_maps("pred", pred)
    fix = _check_fixations(fixations, pred)
    if not isinstance(baseline, Tensor) or baseline.shape not in (pred.shape, pred.shape[1:]):
        got = tuple(baseline.shape) if isinstance(baseline, Tensor) else type(baseline).__name__
        raise ValueError(f"baseline: expected shape {tuple(pred.shape[1:])} or {tuple(pred.shape)}, got {got}")
    base = baseline.to(p.dtype).reshape(-1 if baseline.ndim == 3 else 1, p.shape[1])
    b, i = fix.nonzero(as_tuple=True)
    bits = []
    for x in (p, base):
        lo, scale, flat = (t.expand(p.shape[0], 1)[b, 0] for t in _minmax_sum_normaliser(x))
        norm = torch.where(flat, 1.0 / p.shape[1], (x.expand_as(p)[b, i] - lo) * scale)
        bits.append(torch.log2(eps + norm))
    return _per_image_mean(bits[0] - bits[1], b, p.shape[0])


def auc_judd(pred: Tensor, fixations: Tensor) -> Tensor:
    """AUC-Judd (B,) of pred (B, H, W) against fixated pixels (B, H, W) bool: ROC over thresholds at the fixated values.

    For the k-th largest fixated value t_k: TPR = k / n_fix, FPR = (#pixels >= t_k - k) / (N - n_fix);
    trapezoidal area with (0, 0) and (1, 1) added, as the MIT code.
    """
    p = _check_maps("pred", pred)
    fix = _check_fixations(fixations, pred)
    batch, n = p.shape
    n_fix = fix.sum(dim=1)
    slots = max(int(n_fix.max()), 1) if batch else 1
    # thresholds per image, ascending, padded with +inf (which no pixel reaches)
    b, i = fix.nonzero(as_tuple=True)
    thr = torch.full((batch, slots), float("inf"), dtype=p.dtype, device=p.device)
    thr[b, torch.arange(len(b), device=p.device) - (torch.cumsum(n_fix, 0) - n_fix)[b]] = p[b, i]
    thr = thr.sort(dim=1).values
    above = _chunked(_count_above, p, thr)  # above[:, j] = #pixels >= thr[:, j]
    # descending: the k-th largest threshold (k = 1..n_fix) is at ascending index n_fix - k
    k = torch.arange(1, slots + 1, device=p.device).expand(batch, -1)
    used = k <= n_fix[:, None]
    above = above.gather(1, (n_fix[:, None] - k).clamp_min(0)).to(p.dtype)
    nf = n_fix[:, None].to(p.dtype)
    kf = k.to(p.dtype)
    one = torch.ones_like(nf)
    tpr = torch.cat([0 * one, torch.where(used, kf / nf.clamp_min(1), 1.0), one], dim=1)
    fpr = torch.cat([0 * one, torch.where(used, (above - kf) / (n - nf).clamp_min(1), 1.0), one], dim=1)
    area = ((fpr[:, 1:] - fpr[:, :-1]) * (tpr[:, 1:] + tpr[:, :-1])).sum(dim=1) / 2
    return torch.where(n_fix > 0, area, torch.nan)


def _count_above(p: Tensor, thr: Tensor) -> Tensor:
    """Number of pixels of p (b, N) at or above each ascending threshold thr (b, K) -> (b, K)."""
    rank = torch.searchsorted(thr, p, right=True)  # number of thresholds <= the pixel
    hist = torch.zeros(thr.shape[0], thr.shape[1] + 1, dtype=torch.long, device=p.device)
    hist.scatter_add_(1, rank, torch.ones_like(rank))
    return hist.flip(1).cumsum(1).flip(1)[:, 1:]
