"""Combining quality measures into normalised fusion weights: ``W_k = prod_m measure_m^w_m``, ``sum_k W_k = 1``."""

from __future__ import annotations

from collections.abc import Sequence

import torch

from mestereo._checks import check_shape, check_tensor
from mestereo.numerics import exp_floored

# OpenCV's Mertens adds this before normalising, so that a pixel where every measure is 0 still
# gets equal weights instead of 0/0.
WEIGHT_EPS = 1e-12


def safe_pow(x: torch.Tensor, exponent: float | torch.Tensor) -> torch.Tensor:
    """``x ** exponent`` for ``x >= 0`` with C's ``pow(0, 0) = 1``, and finite gradients at ``x = 0``.

    A plain ``x ** e`` has the gradient ``x^e log x`` with respect to ``e``, NaN at ``x = 0``.
    """
    needs_grad = torch.is_grad_enabled() and (x.requires_grad or getattr(exponent, "requires_grad", False))
    if not needs_grad:
        return x.pow(exponent)  # torch.pow already gives pow(0, 0) = 1 and pow(0, e > 0) = 0
    positive = x > 0
    base = torch.where(positive, x, torch.ones_like(x))
    at_zero = (torch.as_tensor(exponent, dtype=x.dtype, device=x.device) == 0).to(x.dtype)
    return torch.where(positive, base.pow(exponent), at_zero)


def _is_one(e: float | torch.Tensor) -> bool:
    """Whether an exponent is exactly 1 (a tensor one is read in eager mode only: traced graphs power it)."""
    if isinstance(e, (int, float)):
        return e == 1
    return not torch.compiler.is_compiling() and e.numel() == 1 and bool(e == 1)


def combine_weights(
    measures: Sequence[torch.Tensor],
    exponents: Sequence[float | torch.Tensor],
    valid: torch.Tensor | None = None,
    eps: float = WEIGHT_EPS,
) -> torch.Tensor:
    """Normalised fusion weights from quality measures (equations 1–2 of the paper).

    ``W_k = prod_m measure_m[k] ** exponent_m + eps``, set to 0 where ``valid`` is false, then
    divided by ``sum_k W_k``. A pixel where no exposure is valid gets equal weights ``1 / N``.

    Args:
        measures: tensors ``(B, N, 1, H, W)``, each ``>= 0``.
        exponents: one per measure; an exponent of exactly 0 switches its measure off.
        valid: optional bool ``(B, N, 1, H, W)``.
        eps: added before normalising, > 0 (OpenCV uses 1e-12).

    Returns:
        weights ``(B, N, 1, H, W)`` that sum to one over N.

    Example:
        >>> c = torch.tensor([1.0, 3.0]).view(1, 2, 1, 1, 1)
        >>> combine_weights([c], [1.0]).flatten()
        tensor([0.2500, 0.7500])
    """
    if not eps > 0:
        raise ValueError(f"eps must be positive, got {eps!r}")
    if len(measures) != len(exponents):
        raise ValueError(f"got {len(measures)} measures but {len(exponents)} exponents")
    if len(measures) == 0 and valid is None:
        raise ValueError("combine_weights needs at least one measure or a valid mask")
    ref = measures[0] if measures else valid
    for i, m in enumerate(measures):
        check_tensor(m, f"measures[{i}]")
        check_shape(m, f"measures[{i}]", "B,N,1,H,W")
        if m.shape != ref.shape:
            raise ValueError(f"measures[{i}] has shape {tuple(m.shape)}, expected {tuple(ref.shape)}")
    active = [(m, e) for m, e in zip(measures, exponents) if not (isinstance(e, (int, float)) and e == 0)]
    weight = None
    if torch.is_grad_enabled():
        for m, e in active:
            term = m if isinstance(e, (int, float)) and e == 1 else safe_pow(m, e)
            weight = term if weight is None else weight * term
    else:
        # inference: prod_m x_m^e_m as exp(sum_m e_m log x_m), one log per measure and a single exp
        # instead of a pow each (a pow costs several times an exp on a CPU); log 0 = -inf gives 0, as
        # pow(0, e > 0); measures with the exponent 1 multiply in directly
        log_sum = None
        for m, e in active:
            if _is_one(e):
                continue
            term = m.log().mul_(e)
            log_sum = term if log_sum is None else log_sum.add_(term)
        if log_sum is not None:
            weight = exp_floored(log_sum)  # log 0 = -inf: see mestereo.numerics
        for m, e in active:
            if _is_one(e):
                weight = m if weight is None else weight * m
    dtype = measures[0].dtype if measures else torch.get_default_dtype()
    if weight is None:
        weight = torch.ones(ref.shape, dtype=dtype, device=ref.device)
    weight = weight + eps
    if valid is None:  # eps > 0 keeps every total positive
        return weight / weight.sum(1, keepdim=True)
    check_shape(valid, "valid", "B,N,1,H,W")
    if valid.shape != weight.shape:
        raise ValueError(f"valid has shape {tuple(valid.shape)}, expected {tuple(weight.shape)}")
    weight = torch.where(valid, weight, torch.zeros_like(weight))
    total = weight.sum(1, keepdim=True)
    none_valid = total == 0
    uniform = torch.full_like(weight, 1.0 / weight.shape[1])
    return torch.where(none_valid, uniform, weight / torch.where(none_valid, torch.ones_like(total), total))


def weighted_median(values: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """Per-pixel weighted median over the N maps: ``(B, N, C, H, W)`` with ``(B, N, 1, H, W)`` -> ``(B, C, H, W)``.

    The smallest value whose cumulative weight (values sorted ascending) reaches half the total. It
    always returns one of the inputs, so two exposures that disagree are never averaged into a value
    neither of them supports. NaN values sort last and must carry zero weight; a pixel whose values
    are all NaN gives NaN. Not differentiable with respect to the weights.

    Example:
        >>> v = torch.tensor([1.0, 5.0, 9.0]).view(1, 3, 1, 1, 1)
        >>> weighted_median(v, torch.tensor([0.2, 0.2, 0.6]).view(1, 3, 1, 1, 1)).item()
        9.0
    """
    check_tensor(values, "values")
    check_tensor(weights, "weights")
    check_shape(values, "values", "B,N,C,H,W")
    check_shape(weights, "weights", "B,N,1,H,W")
    if values.shape[1] <= MAX_NETWORK_N:
        return _weighted_median_network(values, weights)
    return _weighted_median_sort(values, weights)


# the weighted median of up to this many maps runs as a sorting network; more maps use torch.sort
MAX_NETWORK_N = 8


def _weighted_median_sort(values: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """The reference: a stable ``argsort`` (NaN last), cumulative weights, the first reaching half the total."""
    w = weights.expand_as(values)
    order = torch.where(values.isnan(), torch.full_like(values, float("inf")), values).argsort(dim=1, stable=True)
    sorted_values = values.gather(1, order)
    cumulative = w.gather(1, order).cumsum(1)
    half = cumulative[:, -1:] * 0.5
    pick = (cumulative < half).sum(1, keepdim=True).clamp(max=values.shape[1] - 1)
    return sorted_values.gather(1, pick)[:, 0]


def _transposition_pairs(n: int) -> list[tuple[int, int]]:
    """Compare-exchange pairs of the odd-even transposition network for ``n`` inputs: ``n`` rounds of
    neighbours, ``(0, 1), (2, 3), ...`` then ``(1, 2), (3, 4), ...``, ``n (n - 1) / 2`` pairs in all.

    It compares only neighbours, and a pair swaps only when strictly out of order, so equal keys
    never pass each other: the network sorts stably, as ``torch.sort(stable=True)``.
    """
    return [(i, i + 1) for r in range(n) for i in range(r % 2, n - 1, 2)]


_NETWORKS = {n: _transposition_pairs(n) for n in range(1, MAX_NETWORK_N + 1)}


def _weighted_median_network(values: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """:func:`_weighted_median_sort` with the sort done by a compare-exchange network on the N maps.

    The network is stable (see :func:`_transposition_pairs`) and orders by the value with NaN read
    as ``+inf``, as the reference's stable ``argsort``; the weights travel with their values, and the
    cumulative weights are summed in the same order, so the pick is bit-identical.
    """
    n = values.shape[1]
    w = weights.expand_as(values).to(values.dtype)
    if n == 1:
        return values[:, 0]
    eager = not torch.compiler.is_compiling()
    if eager and bool(torch.isfinite(values.sum())) and bool(torch.isfinite(w.sum())):
        return _network_finite(list(values.unbind(1)), list(w.unbind(1)))
    carried = list(values.unbind(1))
    keys = [torch.where(k.isnan(), torch.full_like(k, float("inf")), k) for k in carried]
    ws = list(w.unbind(1))
    for i, j in _NETWORKS[n]:
        swap = keys[j] < keys[i]
        keys[i], keys[j] = torch.where(swap, keys[j], keys[i]), torch.where(swap, keys[i], keys[j])
        ws[i], ws[j] = torch.where(swap, ws[j], ws[i]), torch.where(swap, ws[i], ws[j])
        carried[i], carried[j] = torch.where(swap, carried[j], carried[i]), torch.where(swap, carried[i], carried[j])
    cumulative = _cumulative(ws)
    half = cumulative[-1] * 0.5
    # the first sorted value whose cumulative weight reaches half (the last one if none does)
    result = carried[n - 1]
    for k in range(n - 2, -1, -1):
        result = torch.where(cumulative[k] < half, result, carried[k])
    return result


def _cumulative(ws: list[torch.Tensor]) -> list[torch.Tensor]:
    """Running sums left to right, as ``torch.cumsum`` adds them."""
    out = [ws[0]]
    for k in range(1, len(ws)):
        out.append(out[-1] + ws[k])
    return out


def _select(mask: torch.Tensor, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """``x`` where the 0/1 float ``mask`` is 1, else ``y``: exact for finite ``x`` and ``y`` (``v * 0 = 0``)."""
    return torch.addcmul(y * (1 - mask), x, mask)


def _network_finite(keys: list[torch.Tensor], ws: list[torch.Tensor]) -> torch.Tensor:
    """The network for finite values and weights, with selections as products by 0/1 masks.

    On a CPU, ``torch.where`` costs about ten multiplications; the keys order by ``minimum`` /
    ``maximum`` and the weights follow through :func:`_select`, without rounding.
    """
    n = len(keys)
    dt = keys[0].dtype
    for i, j in _NETWORKS[n]:
        a, b = keys[i], keys[j]
        swap = (b < a).to(dt)
        keys[i], keys[j] = torch.minimum(a, b), torch.maximum(a, b)
        ws[i], ws[j] = _select(swap, ws[j], ws[i]), _select(swap, ws[i], ws[j])
    cumulative = _cumulative(ws)
    half = cumulative[-1] * 0.5
    # the first sorted key whose cumulative weight reaches half (the last one if none does)
    result = keys[n - 1]
    for k in range(n - 2, -1, -1):
        result = _select((cumulative[k] < half).to(dt), result, keys[k])
    return result
