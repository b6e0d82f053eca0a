"""Input checks shared by every stage: each raises a clear error naming the argument and what is wrong."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch


def check_tensor(x: object, name: str) -> torch.Tensor:
    if not isinstance(x, torch.Tensor):
        raise TypeError(f"{name} must be a torch.Tensor, got {type(x).__name__}")
    return x


def check_float(x: torch.Tensor, name: str) -> None:
    if not x.is_floating_point():
        raise TypeError(f"{name} must be a floating-point tensor, got dtype {x.dtype}")


def check_shape(x: torch.Tensor, name: str, layout: str, **fixed: int) -> None:
    """Check ``x`` against a layout such as ``"B,N,1,H,W"``; ``fixed`` pins named sizes (e.g. ``C=3``).

    Digits in the layout are literal sizes; ``N`` must be at least 1.
    """
    dims = layout.split(",")
    if x.ndim != len(dims):
        raise ValueError(f"{name} must have shape ({layout}), got {x.ndim}-D shape {tuple(x.shape)}")
    for i, (size, dim) in enumerate(zip(x.shape, dims)):
        want = int(dim) if dim.isdigit() else fixed.get(dim)
        if want is not None and size != want:
            label = f"dimension {i}" if dim.isdigit() else dim
            raise ValueError(f"{name} must have shape ({layout}) with {label} = {want}, got shape {tuple(x.shape)}")
        if size < 1:
            raise ValueError(f"{name} must have {dim} >= 1, got shape {tuple(x.shape)}")


def check_range(x: torch.Tensor, name: str, low: float = 0.0, high: float = 1.0) -> None:
    """Finite values in [low, high]; the check is skipped while tracing/compiling and on the meta device
    (no values: shape checks only)."""
    if torch.compiler.is_compiling() or x.numel() == 0 or x.is_meta:
        return
    lo, hi = torch.aminmax(x.detach())
    if not (torch.isfinite(lo) and torch.isfinite(hi)) or lo < low or hi > high:
        got = f"[{lo.item():.4g}, {hi.item():.4g}]"
        raise ValueError(f"{name} must hold finite values in [{low}, {high}], got range {got}")


def check_same_sizes(a: torch.Tensor, a_name: str, b: torch.Tensor, b_name: str, dims: Sequence[int]) -> None:
    for d in dims:
        if a.shape[d] != b.shape[d]:
            raise ValueError(
                f"{a_name} {tuple(a.shape)} and {b_name} {tuple(b.shape)} differ in dimension {d}"
            )


def check_integer(value: object, name: str, minimum: int = 1) -> int:
    """``value`` as an ``int`` if it is a whole number ``>= minimum`` (not a bool), else a ValueError naming it."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or int(value) != value or value < minimum:
        kind = {1: "a positive integer", 0: "a non-negative integer"}.get(minimum, f"an integer >= {minimum}")
        raise ValueError(f"{name} must be {kind}, got {value!r}")
    return int(value)


def state_dict_mismatch(
    expected: Mapping[str, torch.Tensor], state: Mapping[str, torch.Tensor]
) -> tuple[list[str], list[str], list[tuple[str, tuple[int, ...], tuple[int, ...]]]]:
    """What keeps ``state`` from loading into a module whose state dict is ``expected``: the missing keys, the
    unexpected keys and ``(key, shape in state, shape expected)`` for each shared key whose shape differs, sorted."""
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    shapes = [(k, tuple(state[k].shape), tuple(expected[k].shape)) for k in sorted(set(state) & set(expected))
              if state[k].shape != expected[k].shape]
    return missing, unexpected, shapes
