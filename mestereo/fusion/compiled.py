"""A compiled path for the fusion stages: ``torch.compile`` with static shapes, kept warm across calls.

Eager mode stays the exact reference; :class:`CompiledFusion` runs the same module through
TorchInductor, which fuses the elementwise chains of the measures (the noise model, the powers, the
normalisation) and the shifted-slice filters into a few loops. The first call for each input shape
traces and compiles (tens of seconds to minutes on a small CPU, see ``docs/speed.md``); later calls
with that shape reuse the graph. Inductor also keeps compiled kernels on disk
(``TORCHINDUCTOR_CACHE_DIR``), so a later process compiles faster.

Where autograd is needed (a learnable module in training, or inputs that require gradients) the
call runs eagerly: the compiled path is for inference. If the compiler fails (no C++ compiler, an
unsupported build), the call runs eagerly too, with one warning.
"""

from __future__ import annotations

import os
import shutil
import time
import warnings
import weakref
from collections.abc import Callable
from typing import Any

import torch
from torch import nn

# Each input shape (and each module instance) is a graph of its own: allow more than dynamo's
# default of 8 before it silently stops compiling.
CACHE_SIZE_LIMIT = 64


def compile_available(device: str | torch.device = "cpu") -> bool:
    """Whether ``torch.compile`` with Inductor can run here: ``torch.compile`` exists and, on a CPU, a
    C++ compiler is on the path (``CXX``, ``c++``, ``g++`` or ``clang++``); on CUDA, Triton imports.

    Example:
        >>> isinstance(compile_available(), bool)
        True
    """
    if not hasattr(torch, "compile"):
        return False
    if torch.device(device).type == "cuda":
        try:
            import triton  # noqa: F401
        except ImportError:
            return False
        return torch.cuda.is_available()
    compilers = [os.environ.get("CXX", ""), "c++", "g++", "clang++"]
    return any(c and shutil.which(c) for c in compilers)


def _needs_grad(module: nn.Module, args: tuple[Any, ...]) -> bool:
    if not torch.is_grad_enabled():
        return False
    if any(p.requires_grad for p in module.parameters()):
        return True
    return any(isinstance(a, torch.Tensor) and a.requires_grad for a in args)


class CompiledFusion(nn.Module):
    """A fusion module (``DisparityFusion``, ``ExposureFusion``, ``LearnedFusion``, ...) run compiled.

    ``forward`` takes and returns what the wrapped module's does. Shapes are static
    (``dynamic=False``): each new input shape compiles once, then stays cached in this wrapper.
    ``weights`` and ``blend`` (where the module has them) are compiled the same way, so a caller that
    computes the weights once and blends several times keeps both warm.

    Args:
        fusion: the eager module (kept as ``.fusion``, the reference).
        backend: the ``torch.compile`` backend (``"inductor"``; tests pass a counting backend).
        mode: Inductor mode (``None``, ``"max-autotune-no-cudagraphs"``, ...).
        fallback: run eagerly, with one warning, when compiling fails; ``False`` raises instead.

    Example:
        >>> from mestereo import ExposureFusion
        >>> fuse = CompiledFusion(ExposureFusion(), backend="eager")
        >>> with torch.inference_mode():
        ...     fuse(torch.rand(1, 3, 3, 16, 16)).shape
        torch.Size([1, 3, 16, 16])
    """

    def __init__(
        self, fusion: nn.Module, backend: str | Callable = "inductor", mode: str | None = None, fallback: bool = True
    ) -> None:
        super().__init__()
        if not isinstance(fusion, nn.Module):
            raise TypeError(f"fusion must be an nn.Module, got {type(fusion).__name__}")
        self.fusion = fusion
        self.backend, self.mode, self.fallback = backend, mode, fallback
        self._compiled: dict[str, Callable] = {}
        self._failed = False
        torch._dynamo.config.cache_size_limit = max(torch._dynamo.config.cache_size_limit, CACHE_SIZE_LIMIT)

    def _compiled_fn(self, name: str) -> Callable:
        fn = self._compiled.get(name)
        if fn is None:
            target = self.fusion if name == "forward" else getattr(self.fusion, name)
            options = {"dynamic": False, "backend": self.backend}
            if self.mode is not None:
                options["mode"] = self.mode
            fn = torch.compile(target, **options)
            self._compiled[name] = fn
        return fn

    def _run(self, name: str, *args: Any) -> Any:
        eager = self.fusion if name == "forward" else getattr(self.fusion, name)
        if self._failed or _needs_grad(self.fusion, args):
            return eager(*args)
        try:
            return self._compiled_fn(name)(*args)
        except (ValueError, TypeError):
            raise  # the module's own input checks: the same errors as eager
        except Exception as err:  # a compiler failure (no C++ toolchain, an unsupported op)
            if not self.fallback:
                raise
            self._failed = True
            warnings.warn(f"torch.compile failed ({type(err).__name__}: {err}); running eagerly", stacklevel=3)
            return eager(*args)

    def forward(self, *args: Any) -> Any:
        return self._run("forward", *args)

    def weights(self, *args: Any) -> Any:
        """The wrapped module's ``weights``, compiled."""
        return self._run("weights", *args)

    def blend(self, *args: Any) -> Any:
        """The wrapped module's ``blend``, compiled."""
        return self._run("blend", *args)

    @property
    def needs_right(self) -> bool:
        return bool(getattr(self.fusion, "needs_right", False))

    def warm_up(self, *example: Any, method: str = "forward") -> float:
        """Compile for the shapes of ``example`` (one call under inference mode); returns the seconds taken."""
        start = time.perf_counter()
        with torch.inference_mode():
            self._run(method, *example)
        return time.perf_counter() - start


# one wrapper per (module, backend, mode); a wrapper holds its module, so an entry lives as long as the process
_WRAPPERS: weakref.WeakKeyDictionary[nn.Module, dict[tuple, CompiledFusion]] = weakref.WeakKeyDictionary()


def compiled(fusion: nn.Module, backend: str | Callable = "inductor", mode: str | None = None) -> CompiledFusion:
    """The :class:`CompiledFusion` of ``fusion``, the same object on every call (its graphs stay warm).

    The module itself is left as it is (its state dict, copies and pickles do not change).

    Example:
        >>> from mestereo import DisparityFusion
        >>> f = DisparityFusion()
        >>> compiled(f, backend="eager") is compiled(f, backend="eager")
        True
    """
    per_module = _WRAPPERS.setdefault(fusion, {})
    key = (backend, mode)
    if key not in per_module:
        per_module[key] = CompiledFusion(fusion, backend=backend, mode=mode)
    return per_module[key]


__all__ = ["CACHE_SIZE_LIMIT", "CompiledFusion", "compile_available", "compiled"]
