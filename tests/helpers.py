"""What many test folders share: the thread and seed fixtures, the in-process app runner, and the checks the
stage harness runs (tests/test_stage_harness.py). The conftest files import the fixtures from here."""

from __future__ import annotations

import contextlib
import io
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import pytest
import torch


@pytest.fixture(autouse=True)
def one_thread():
    """One intra-op thread for each test, the previous count restored after it: the tests run small tensors,
    where a second thread costs more than it gains (on a busy 2-core machine several times more: idle OpenMP
    threads spin at every operation), and one thread keeps results deterministic."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)


@pytest.fixture(autouse=True)
def seeded():
    """Every test starts from torch's seed 0."""
    torch.manual_seed(0)
    yield


@dataclass
class Run:
    """What an app run left: its exit status, stdout and stderr."""

    code: int
    out: str
    err: str

    @property
    def err_lines(self) -> list[str]:
        return [line for line in self.err.splitlines() if line.strip()]


def run_app(*args: str) -> Run:
    """``mestereo <args>`` in this process; its exit status, stdout and stderr."""
    from mestereo.apps import cli  # the apps are heavy to import; only the tests that run one pay for it

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(list(args))
    return Run(code, out.getvalue(), err.getvalue())


# --- the checks of the stage harness (Kornia's order) ----------------------------------------------

def as_tuple(out) -> tuple[torch.Tensor, ...]:
    """A stage's output as a tuple of tensors (stages return one tensor or a list of pyramid levels)."""
    return tuple(out) if isinstance(out, (list, tuple)) else (out,)


def shapes(out) -> list[tuple[int, ...]]:
    return [tuple(t.shape) for t in as_tuple(out)]


def assert_same_outputs(a, b) -> None:
    """Two outputs equal level by level, to ``torch.testing.assert_close``'s tolerance for their dtype (a
    module keeps its values as tensors, and the functional takes floats: they may round differently)."""
    a, b = as_tuple(a), as_tuple(b)
    assert len(a) == len(b)
    for x, y in zip(a, b):
        torch.testing.assert_close(x, y, equal_nan=True)


def assert_gradcheck(fn: Callable, inputs: Sequence[torch.Tensor], wrt: Sequence[int]) -> None:
    """``torch.autograd.gradcheck`` of ``fn`` in float64 with respect to the inputs numbered ``wrt``.

    Fast mode: the Jacobian is checked along random directions, a few evaluations instead of one per input
    element (what keeps a pyramid's gradcheck under a second)."""
    inputs = [x.detach().to(torch.float64) for x in inputs]
    for i in wrt:
        inputs[i].requires_grad_(True)
    assert torch.autograd.gradcheck(lambda *xs: as_tuple(fn(*xs)), tuple(inputs), eps=1e-6, atol=1e-5,
                                    fast_mode=True)
