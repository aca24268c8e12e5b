"""Saliency metrics: identities, hand-computed cases, a float64 reference, the Metric classes and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from torchmetrics import MetricCollection

from gazeattn.metrics import NSS, AUCJudd, CorrelationCoefficient, InformationGain, KLDivergence, Similarity
from gazeattn.metrics import functional as F


def smooth_maps(batch=5, h=12, w=16, seed=0):
    gen = torch.Generator().manual_seed(seed)
    y, x = torch.meshgrid(torch.arange(h, dtype=torch.float64), torch.arange(w, dtype=torch.float64), indexing="ij")
    c = torch.rand(batch, 2, 2, generator=gen, dtype=torch.float64) * torch.tensor([h, w], dtype=torch.float64)
    d = (y - c[..., 0, None, None]) ** 2 + (x - c[..., 1, None, None]) ** 2
    maps = torch.exp(-d / 8.0).amax(dim=1)
    return maps.float()


def fixations_like(pred, n=4, seed=1):
    gen = torch.Generator().manual_seed(seed)
    b = pred.shape[0]
    fix = torch.zeros(b, pred[0].numel(), dtype=torch.bool)
    fix.scatter_(1, torch.randint(0, pred[0].numel(), (b, n), generator=gen), True)
    return fix.view_as(pred)


def reference(p, q, fix, base, eps=F.EPS):
    """The MIT formulas, one image, float64 numpy."""
    p, q, base = (np.asarray(a, np.float64) for a in (p, q, base))
    pk, qk = p / (eps + p.sum()), q / (eps + q.sum())
    z = (p - p.mean()) / p.std()

    def mm(a):
        a = (a - a.min()) / (a.max() - a.min())
        return a / a.sum()

    out = {
        "kld": (qk * np.log(eps + qk / (eps + pk))).sum(),
        "cc": np.corrcoef(p.ravel(), q.ravel())[0, 1],
        "nss": z[fix].mean(),
        "sim": np.minimum(mm(p), mm(q)).sum(),
        "ig": (np.log2(eps + mm(p)[fix]) - np.log2(eps + mm(base)[fix])).mean(),
    }
    thr = np.sort(p[fix])[::-1]
    tp, fp = [0.0], [0.0]
    for k, t in enumerate(thr, start=1):
        tp.append(k / len(thr))
        fp.append(((p >= t).sum() - k) / (p.size - len(thr)))
    out["auc"] = np.trapezoid(tp + [1.0], fp + [1.0])
    return out


def all_functional(p, q, fix, base):
    return {
        "kld": F.kld(p, q),
        "cc": F.cc(p, q),
        "nss": F.nss(p, fix),
        "sim": F.sim(p, q),
        "ig": F.information_gain(p, fix, base),
        "auc": F.auc_judd(p, fix),
    }


def test_identical_maps():
    p = smooth_maps()
    assert torch.allclose(F.kld(p, p, eps=0.0), torch.zeros(5), atol=1e-6)
    # with eps, each pixel adds about -eps: log(eps + Q / (eps + Q)) ~ -eps / Q
    assert (F.kld(p, p).abs() <= 1.5 * F.EPS * p[0].numel()).all()
    assert torch.allclose(F.cc(p, p), torch.ones(5), atol=1e-6)
    assert torch.allclose(F.sim(p, p), torch.ones(5), atol=1e-6)


def test_cc_of_negation_is_minus_one_and_constant_map_is_zero():
    p = smooth_maps()
    assert torch.allclose(F.cc(p, -p), -torch.ones(5), atol=1e-6)
    assert torch.equal(F.cc(torch.ones(2, 4, 4), p[:2, :4, :4]), torch.zeros(2))
    assert torch.equal(F.nss(torch.ones(2, 4, 4), fixations_like(torch.ones(2, 4, 4))), torch.zeros(2))


def test_invariant_to_scaling_the_prediction():
    p, q = smooth_maps(seed=0), smooth_maps(seed=1)
    fix, base = fixations_like(p), smooth_maps(batch=1, seed=2)[0]
    a, b = all_functional(p, q, fix, base), all_functional(37.0 * p, q, fix, base)
    for name in a:
        assert torch.allclose(a[name], b[name], rtol=1e-4, atol=1e-5), name


def test_matches_the_float64_reference_per_image():
    p, q = smooth_maps(seed=3), smooth_maps(seed=4)
    fix, base = fixations_like(p, n=6), smooth_maps(batch=1, seed=5)[0]
    got = all_functional(p, q, fix, base)
    for i in range(len(p)):
        want = reference(p[i].numpy(), q[i].numpy(), fix[i].numpy(), base.numpy())
        for name, value in want.items():
            assert float(got[name][i]) == pytest.approx(value, rel=1e-4, abs=1e-5), name


def test_batched_equals_a_per_image_loop(monkeypatch):
    # also with chunks of one image inside the functions
    p, q = smooth_maps(seed=6), smooth_maps(seed=7)
    fix, base = fixations_like(p), smooth_maps(seed=8)
    whole = all_functional(p, q, fix, base)
    monkeypatch.setattr(F, "CHUNK", 1)
    chunked = all_functional(p, q, fix, base)
    for i in range(len(p)):
        one = all_functional(p[i : i + 1], q[i : i + 1], fix[i : i + 1], base[i : i + 1])
        for name in whole:
            assert torch.allclose(whole[name][i], one[name][0], atol=1e-6), name
            assert torch.allclose(whole[name][i], chunked[name][i], atol=1e-6), name


def test_kld_by_hand_and_direction():
    p = torch.tensor([[[1.0, 1.0]]])
    q = torch.tensor([[[1.0, 3.0]]])
    want = 0.25 * math.log(0.25 / 0.5) + 0.75 * math.log(0.75 / 0.5)
    assert float(F.kld(p, q, eps=0.0)) == pytest.approx(want, rel=1e-6)
    assert float(F.kld(p, q)) == pytest.approx(want, rel=1e-5)
    reverse = 0.5 * math.log(0.5 / 0.25) + 0.5 * math.log(0.5 / 0.75)
    assert float(F.kld(q, p, eps=0.0)) == pytest.approx(reverse, rel=1e-6)
    # a prediction with no mass where the target has some: log(eps + Q / eps), capped by eps
    zero = torch.tensor([[[1.0, 0.0]]])
    target = torch.tensor([[[0.0, 1.0]]])
    eps = F.EPS
    want = math.log(eps + 1 / ((1 + eps) * eps)) / (1 + eps)
    assert float(F.kld(zero, target)) == pytest.approx(want, rel=1e-5)


def test_kld_is_differentiable():
    p = torch.rand(2, 3, 4, dtype=torch.float64, requires_grad=True)
    q = torch.rand(2, 3, 4, dtype=torch.float64)
    assert torch.autograd.gradcheck(lambda x: F.kld(x, q), (p,))


def test_nss_by_hand():
    p = torch.tensor([[[0.0, 0.0], [0.0, 4.0]]])  # mean 1, population std sqrt(3)
    at_peak = torch.tensor([[[False, False], [False, True]]])
    two = torch.tensor([[[True, False], [False, True]]])
    assert float(F.nss(p, at_peak)) == pytest.approx(math.sqrt(3), rel=1e-6)
    assert float(F.nss(p, two)) == pytest.approx(1 / math.sqrt(3), rel=1e-6)


def test_sim_by_hand():
    p = torch.tensor([[[1.0, 1.0, 0.0, 0.0]]])
    q = torch.tensor([[[5.0, 3.0, 5.0, 3.0]]])  # min-max: [1, 0, 1, 0]
    assert float(F.sim(p, q)) == pytest.approx(0.5, abs=1e-7)
    assert float(F.sim(p, torch.ones(1, 1, 4))) == pytest.approx(0.5, abs=1e-7)  # flat = uniform


def test_auc_judd_by_hand():
    p = torch.tensor([[[4.0, 3.0, 2.0, 1.0]]])
    one = torch.tensor([[[False, True, False, False]]])
    # threshold 3: TPR 1, FPR (2 - 1) / 3 -> area 1/6 + 2/3
    assert float(F.auc_judd(p, one)) == pytest.approx(5 / 6, abs=1e-6)
    two = torch.tensor([[[True, False, True, False]]])
    # thresholds 4, 2: (0, .5), (.5, 1) -> 0.875
    assert float(F.auc_judd(p, two)) == pytest.approx(0.875, abs=1e-6)
    # ties count as above: a flat map is at chance
    assert float(F.auc_judd(torch.ones(1, 1, 4), one)) == pytest.approx(0.5, abs=1e-6)
    # a batch whose images have different numbers of fixations
    both = F.auc_judd(torch.cat([p, p]), torch.cat([one, two]))
    assert both.tolist() == pytest.approx([5 / 6, 0.875], abs=1e-6)


def test_information_gain_by_hand():
    pred = torch.tensor([[[4.0, 3.0], [2.0, 1.0]]])  # -> [1/2, 1/3, 1/6, 0]
    base = torch.tensor([[1.0, 2.0], [3.0, 4.0]])  # -> [0, 1/6, 1/3, 1/2]
    fix1 = torch.tensor([[[False, True], [False, False]]])
    eps = F.EPS
    want = math.log2(eps + 1 / 3) - math.log2(eps + 1 / 6)
    assert float(F.information_gain(pred, fix1, base)) == pytest.approx(want, rel=1e-5)
    fix2 = torch.tensor([[[False, True], [True, False]]])
    assert float(F.information_gain(pred, fix2, base)) == pytest.approx(0.0, abs=1e-5)
    fix0 = torch.tensor([[[True, False], [False, False]]])
    want0 = math.log2(eps + 0.5) - math.log2(eps)
    assert float(F.information_gain(pred, fix0, base)) == pytest.approx(want0, rel=1e-4)
    assert float(F.information_gain(pred, fix1, base[None])) == pytest.approx(want, rel=1e-5)


def test_no_fixation_gives_nan():
    p = smooth_maps(batch=2)
    none = torch.zeros_like(p, dtype=torch.bool)
    for fn in (F.nss, F.auc_judd, lambda a, b: F.information_gain(a, b, p[0])):
        assert torch.isnan(fn(p, none)).all()


def make_collection():
    return MetricCollection(
        {
            "kld": KLDivergence(),
            "cc": CorrelationCoefficient(),
            "nss": NSS(),
            "sim": Similarity(),
            "ig": InformationGain(),
            "auc": AUCJudd(),
        }
    )


def test_metric_collection_with_keywords_masks_invalid_frames():
    p, q = smooth_maps(batch=6, seed=9), smooth_maps(batch=6, seed=10)
    fix, base = fixations_like(p), smooth_maps(batch=1, seed=11)[0]
    fix[4] = False  # no fixation: skipped by the fixation metrics only
    valid = torch.tensor([True, False, True, True, True, True])
    metrics = make_collection()
    metrics.update(p[:3], target=q[:3], fixations=fix[:3], valid=valid[:3], baseline=base)
    metrics.update(p[3:], target=q[3:], fixations=fix[3:], valid=valid[3:], baseline=base)
    got = metrics.compute()
    per_image = all_functional(p, q, fix, base)
    for name, values in per_image.items():
        keep = valid & (fix.flatten(1).any(1) if name in ("nss", "ig", "auc") else True)
        assert float(got[name]) == pytest.approx(float(values[keep].double().mean()), rel=1e-5), name


def test_two_merged_instances_equal_one_over_all_data():
    p, q = smooth_maps(batch=7, seed=12), smooth_maps(batch=7, seed=13)
    fix, base = fixations_like(p), smooth_maps(batch=1, seed=14)[0]
    for cls in (KLDivergence, CorrelationCoefficient, NSS, Similarity, InformationGain, AUCJudd):
        one, a, b = cls(), cls(), cls()
        one.update(p, q, fixations=fix, baseline=base)
        a.update(p[:2], q[:2], fixations=fix[:2], baseline=base)
        b.update(p[2:], q[2:], fixations=fix[2:], baseline=base)
        a.merge_state(b)
        assert float(a.compute()) == pytest.approx(float(one.compute()), rel=1e-6), cls.__name__
        assert all(fx == "sum" or callable(fx) for fx in one._reductions.values())


def test_state_names_differ_between_metrics():
    names = [set(m._defaults) for m in make_collection().values()]
    assert all(a.isdisjoint(b) for i, a in enumerate(names) for b in names[i + 1 :])


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda p: F.kld(p, p[:, :3]), "target"),
        (lambda p: F.kld(p[0], p[0]), "pred"),
        (lambda p: F.cc(p.long(), p), "pred"),
        (lambda p: F.nss(p, p), "fixations"),
        (lambda p: F.information_gain(p, p > 0.5, p[0, :3]), "baseline"),
        (lambda p: NSS().update(p, p), "fixations"),
        (lambda p: InformationGain().update(p, p, fixations=p > 0.5), "baseline"),
        (lambda p: KLDivergence().update(p, p, valid=torch.ones(3, dtype=torch.bool)), "valid"),
        (lambda p: KLDivergence().update(p, p[:1], valid=torch.tensor([True, False])), "target"),
        (lambda p: NSS().update(p[0], p[0], fixations=p[0] > 0.5), "preds"),
    ],
)
def test_bad_input_names_the_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call(smooth_maps(batch=2))


def test_synced_states_give_the_mean_over_all_processes():
    # a fake second process whose states are gathered next to this one's and summed
    p, q = smooth_maps(batch=6, seed=15), smooth_maps(batch=6, seed=16)
    other = CorrelationCoefficient()
    other.update(p[4:], q[4:])
    others = {t.dtype: t for t in (other.cc_sum, other.cc_count)}
    rank = CorrelationCoefficient(dist_sync_fn=lambda t, group=None: [t, others[t.dtype]], distributed_available_fn=lambda: True)
    rank.update(p[:4], q[:4])
    assert float(rank.compute()) == pytest.approx(float(F.cc(p, q).double().mean()), rel=1e-6)
    assert int(rank.cc_count) == 4


def test_information_gain_with_a_baseline_per_image_and_masked_frames():
    p = smooth_maps(batch=4, seed=17)
    fix, base = fixations_like(p), smooth_maps(batch=4, seed=18)
    valid = torch.tensor([False, True, True, False])
    metric = InformationGain()
    metric.update(p, p, fixations=fix, valid=valid, baseline=base)
    want = F.information_gain(p, fix, base)[valid].double().mean()
    assert float(metric.compute()) == pytest.approx(float(want), rel=1e-6)


def test_frame_scores_of_a_single_image_stay_one_dimensional():
    """A test split of one image (a paper-size run tested on one batch of 1): (1,) scores, not 0-d."""
    from gazeattn.metrics import functional as F
    from gazeattn.metrics.saliency import FrameScores

    pred, target = torch.rand(1, 6, 5) + 0.1, torch.rand(1, 6, 5) + 0.1
    target = target / target.sum()
    scores = FrameScores(labels=("command",))
    scores.update(pred, target, command=torch.tensor([3]))
    out = scores.arrays()
    assert out["kld"].shape == out["cc"].shape == out["command"].shape == (1,)
    assert out["kld"][0].item() == pytest.approx(F.kld(pred, target, scores.eps)[0].item(), rel=1e-6)
    assert out["command"].tolist() == [3]
