"""Fitting a learnable disparity fusion to ground truth: a differentiable bad-k objective and its loop."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch
from torch import nn

from mestereo.fusion.learned import fusion_features, masked_softmax


@dataclass
class FusionSample:
    """One scene's precomputed backend output, ready for fitting (no batch dimension).

    Attributes:
        disparities: ``(N, 1, H, W)`` left-view disparities, NaN holes.
        images: ``(N, 3, H, W)`` left images in [0, 1].
        gt: ``(1, H, W)`` ground truth, NaN unknown.
        disparities_right: ``(N, 1, H, W)`` right-view disparities, or ``None``.
    """

    disparities: torch.Tensor
    images: torch.Tensor
    gt: torch.Tensor
    disparities_right: torch.Tensor | None = None


def soft_bad(fused: torch.Tensor, gt: torch.Tensor, threshold: float = 2.0, temperature: float = 0.5) -> torch.Tensor:
    """Differentiable share of bad pixels: mean over known ground truth of ``sigmoid((|e| - t) / T)``.

    A hole in ``fused`` (NaN) counts as bad (1) and carries no gradient. As ``T -> 0`` it tends to
    the bad-``t`` metric with holes counted as bad.

    Example:
        >>> soft_bad(torch.tensor([[[0.0, 10.0]]]), torch.zeros(1, 1, 2), temperature=1e-3).item()
        0.5
    """
    known = gt.isfinite()
    hole = ~fused.isfinite()
    err = (torch.where(hole, torch.zeros_like(fused), fused) - torch.where(known, gt, torch.zeros_like(gt))).abs()
    bad = torch.where(hole, torch.ones_like(err), torch.sigmoid((err - threshold) / temperature))
    return bad[known].mean()


def hard_bad(fused: torch.Tensor, gt: torch.Tensor, threshold: float = 2.0) -> float:
    """bad-``threshold`` on known ground truth, holes counted as bad."""
    known = gt.isfinite()
    bad = ~((fused - gt).abs() <= threshold)
    return bad[known].float().mean().item()


def fusion_error(fusion: nn.Module, samples: Sequence[FusionSample], threshold: float = 2.0) -> float:
    """Mean bad-``threshold`` of ``fusion`` over ``samples`` (no gradient)."""
    with torch.no_grad():
        return sum(hard_bad(fuse_sample(fusion, s), s.gt, threshold) for s in samples) / len(samples)


def fuse_sample(fusion: nn.Module, sample: FusionSample) -> torch.Tensor:
    """``fusion`` applied to one sample: ``(1, H, W)``."""
    right = None if sample.disparities_right is None else sample.disparities_right[None]
    if getattr(fusion, "needs_right", False):
        return fusion(sample.disparities[None], sample.images[None], right)[0]
    return fusion(sample.disparities[None], sample.images[None])[0]


def fit_fusion(
    fusion: nn.Module,
    samples: Sequence[FusionSample],
    steps: int = 100,
    lr: float = 0.05,
    threshold: float = 2.0,
    temperature: float = 0.5,
    on_step: Callable[[int, float], None] | None = None,
) -> list[float]:
    """Fit the learnable parameters of ``fusion`` to the samples' ground truth with Adam.

    The objective is :func:`soft_bad`, averaged over the samples (full batch, deterministic).

    Returns:
        the objective at every step.
    """
    params = [p for p in fusion.parameters() if p.requires_grad]
    if not params:
        raise ValueError("fusion has no learnable parameter: build it with learnable=True")
    if not samples:
        raise ValueError("fit_fusion needs at least one sample")
    opt = torch.optim.Adam(params, lr=lr)
    history = []
    for step in range(steps):
        opt.zero_grad()
        loss = sum(soft_bad(fuse_sample(fusion, s), s.gt, threshold, temperature) for s in samples) / len(samples)
        loss.backward()
        opt.step()
        history.append(loss.item())
        if on_step is not None:
            on_step(step, history[-1])
    return history


# ----------------------------------------------------------------------------------------------------------
# The learned fusion (mestereo.fusion.learned.LearnedFusion): its network is fitted on precomputed inputs.

#: Objectives of :func:`fit_learned_fusion`.
OBJECTIVES = ("mixture", "blend", "oracle_ce")


@dataclass
class LearnedSample:
    """One scene ready for fitting the learned fusion: its inputs computed once (no batch dimension).

    Attributes:
        features: ``(N, C, H, W)`` :func:`~mestereo.fusion.learned.fusion_features`.
        disparities: ``(N, 1, H, W)``, NaN holes.
        gt: ``(1, H, W)``, NaN unknown.
    """

    features: torch.Tensor
    disparities: torch.Tensor
    gt: torch.Tensor


def learned_samples(fusion: nn.Module, samples: Sequence[FusionSample]) -> list[LearnedSample]:
    """The network inputs of ``fusion`` (a :class:`~mestereo.fusion.learned.LearnedFusion`) for every sample."""
    out = []
    with torch.no_grad():
        for s in samples:
            right = s.disparities_right[None] if fusion.consistency and s.disparities_right is not None else None
            f = fusion_features(s.disparities[None], s.images[None], right, fusion.window, fusion.response,
                                fusion.sigma, fusion.tau)[0]
            out.append(LearnedSample(f, s.disparities, s.gt))
    return out


def soft_cost(err: torch.Tensor, threshold: float, temperature: float, epe_weight: float) -> torch.Tensor:
    """The learned fits' per-pixel cost of an absolute error: ``sigmoid((err - threshold) / temperature) +
    epe_weight * err`` (a differentiable bad-``threshold`` plus EPE)."""
    return torch.sigmoid((err - threshold) / temperature) + epe_weight * err


def learned_loss(
    weights: torch.Tensor,
    disparities: torch.Tensor,
    gt: torch.Tensor,
    objective: str = "mixture",
    threshold: float = 2.0,
    temperature: float = 0.5,
    epe_weight: float = 0.05,
) -> torch.Tensor:
    """The fitting objective of the learned fusion on one scene: ``weights``, ``disparities`` ``(N, 1, H, W)``,
    ``gt`` ``(1, H, W)`` -> scalar, over the pixels with known ground truth where some exposure is valid.

    - ``"mixture"``: the expected per-exposure cost under the weights, ``sum_k w_k c_k`` with
      ``c_k = sigmoid((|d_k - gt| - t) / T) + epe_weight |d_k - gt|`` (a differentiable bad-``t`` plus EPE of
      the exposure the weights pick, as the weighted median does);
    - ``"blend"``: the same cost of the weighted mean of the exposures;
    - ``"oracle_ce"``: cross-entropy towards the per-pixel oracle exposure (the one closest to the ground
      truth), on the pixels where the exposures' errors differ by more than 1 px.

    Example:
        >>> d = torch.tensor([1.0, 5.0]).view(2, 1, 1, 1)
        >>> w = torch.tensor([0.0, 1.0]).view(2, 1, 1, 1)
        >>> round(learned_loss(w, d, torch.full((1, 1, 1), 5.0), temperature=0.01, epe_weight=0.0).item(), 4)
        0.0
    """
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {', '.join(OBJECTIVES)}, got {objective!r}")
    valid = disparities.isfinite()
    known = gt.isfinite() & valid.any(0)
    if not bool(known.any()):
        return weights.sum() * 0
    target = torch.where(gt.isfinite(), gt, torch.zeros_like(gt))
    err = (torch.where(valid, disparities, torch.zeros_like(disparities)) - target).abs()
    if objective == "blend":
        w = torch.where(valid, weights, torch.zeros_like(weights))
        fused = (w * torch.where(valid, disparities, torch.zeros_like(disparities))).sum(0)
        fused = fused / w.sum(0).clamp_min(1e-12)
        e = (fused - target).abs()
        cost = soft_cost(e, threshold, temperature, epe_weight)
        return cost[known].mean()
    if objective == "mixture":
        cost = soft_cost(err, threshold, temperature, epe_weight)
        cost = torch.where(valid, cost, torch.zeros_like(cost))
        return (weights * cost).sum(0)[known].mean()
    big = torch.where(valid, err, torch.full_like(err, float("inf")))
    best = big.argmin(0, keepdim=True)
    spread = big.amin(0) + 1.0 < torch.where(valid, err, torch.full_like(err, -1.0)).amax(0)
    informative = known & spread
    if not bool(informative.any()):
        return weights.sum() * 0
    picked = weights.gather(0, best)[0].clamp_min(1e-12)
    return -picked.log()[informative].mean()


def _window(sample: LearnedSample, crop: Sequence[int] | None, generator: torch.Generator) -> LearnedSample:
    """A random ``crop`` window of ``sample`` (all of it where it is smaller)."""
    if crop is None:
        return sample
    h, w = sample.gt.shape[-2:]
    ch, cw = min(int(crop[0]), h), min(int(crop[1]), w)
    y = int(torch.randint(0, h - ch + 1, (1,), generator=generator))
    x = int(torch.randint(0, w - cw + 1, (1,), generator=generator))
    cut = lambda t: t[..., y : y + ch, x : x + cw]  # noqa: E731
    return LearnedSample(cut(sample.features), cut(sample.disparities), cut(sample.gt))


def fit_learned_fusion(
    fusion: nn.Module,
    samples: Sequence[LearnedSample],
    steps: int = 300,
    lr: float = 3e-3,
    batch: int = 8,
    objective: str = "mixture",
    threshold: float = 2.0,
    temperature: float = 0.5,
    epe_weight: float = 0.05,
    seed: int = 0,
    on_step: Callable[[int, float], None] | None = None,
    crop: Sequence[int] | None = None,
) -> list[float]:
    """Fit the network of a :class:`~mestereo.fusion.learned.LearnedFusion` with Adam on precomputed samples.

    Every step draws ``batch`` scenes (a seeded generator: deterministic), from each a random window of
    ``crop = (height, width)`` (the whole scene where it is smaller, or with ``None``), and averages
    :func:`learned_loss` over them; the learning rate decays by cosine to a tenth.

    Returns:
        the objective at every step.
    """
    if not samples:
        raise ValueError("fit_learned_fusion needs at least one sample")
    generator = torch.Generator().manual_seed(seed)

    def scene_loss(i: int) -> torch.Tensor:
        s = _window(samples[i], crop, generator)
        logits = fusion.net(s.features[None])[0]
        w = masked_softmax(logits[None], s.disparities.isfinite()[None])[0]
        return learned_loss(w, s.disparities, s.gt, objective, threshold, temperature, epe_weight)

    fusion.train()
    history = _adam_steps([p for p in fusion.net.parameters() if p.requires_grad], len(samples), scene_loss, steps,
                          lr, batch, generator, on_step)
    fusion.eval()
    return history


def fit_residual(
    fusion: nn.Module,
    samples: Sequence[LearnedSample],
    steps: int = 300,
    lr: float = 3e-3,
    batch: int = 8,
    threshold: float = 2.0,
    temperature: float = 0.5,
    epe_weight: float = 0.05,
    seed: int = 0,
    on_step: Callable[[int, float], None] | None = None,
) -> list[float]:
    """Fit the :class:`~mestereo.fusion.learned.Residual` of a :class:`~mestereo.fusion.learned.LearnedFusion`
    (``residual=True``) with its network frozen, with Adam on whole scenes.

    The network's weights and their blend (:meth:`~mestereo.fusion.learned.LearnedFusion.combine`) are computed
    once per scene; each step draws ``batch`` scenes (a seeded generator) and averages, over the pixels with
    known ground truth and a fused value, ``sigmoid((|fused + r - gt| - threshold) / temperature) +
    epe_weight |fused + r - gt|``. Whole scenes, because the residual sees the fused map relative to the stack
    median, which a crop would change. The learning rate decays by cosine to a tenth.

    Returns:
        the objective at every step.
    """
    if getattr(fusion, "residual", None) is None:
        raise ValueError("fit_residual needs a LearnedFusion built with residual=True")
    if not samples:
        raise ValueError("fit_residual needs at least one sample")
    fusion.eval()
    prepared = []
    with torch.no_grad():
        for s in samples:
            d = s.disparities[None]
            w = masked_softmax(fusion.net(s.features[None]), d.isfinite())
            prepared.append((d, w, fusion.combine(d, w), s.gt[None]))

    def scene_loss(i: int) -> torch.Tensor | None:
        d, w, fused, gt = prepared[i]
        known = gt.isfinite() & fused.isfinite()
        if not bool(known.any()):
            return None
        e = (fusion.residual(d, w, fused) - gt)[known].abs()
        return soft_cost(e, threshold, temperature, epe_weight).mean()

    fusion.residual.train()
    history = _adam_steps(list(fusion.residual.parameters()), len(prepared), scene_loss, steps, lr, batch,
                          torch.Generator().manual_seed(seed), on_step)
    fusion.eval()
    return history


def _adam_steps(
    params: list[nn.Parameter],
    count: int,
    scene_loss: Callable[[int], torch.Tensor | None],
    steps: int,
    lr: float,
    batch: int,
    generator: torch.Generator,
    on_step: Callable[[int, float], None] | None,
) -> list[float]:
    """The Adam loop of the learned fits: each step draws ``batch`` of the ``count`` scenes with ``generator``,
    averages ``scene_loss`` over them (``None``: a scene with nothing to score) and steps; the learning rate
    decays by cosine to a tenth. Returns the objective at every step."""
    opt = torch.optim.Adam(params, lr=lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(steps, 1), eta_min=lr / 10)
    history = []
    for step in range(steps):
        pick = torch.randperm(count, generator=generator)[: min(batch, count)].tolist()
        opt.zero_grad()
        total = 0.0
        for i in pick:
            loss = scene_loss(i)
            if loss is None:
                continue
            loss = loss / len(pick)
            loss.backward()
            total += loss.item()
        opt.step()
        sched.step()
        history.append(total)
        if on_step is not None:
            on_step(step, total)
    return history
