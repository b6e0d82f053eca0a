"""Distributed data parallel (DDP) pieces: the process group from ``torchrun``'s environment, BatchNorm
statistics over the whole global batch, and a resumable step -> batch order shared by every process.

Under ``torchrun --nproc_per_node=K`` each process sees ``RANK``, ``WORLD_SIZE`` and ``LOCAL_RANK``;
:func:`setup` joins the group (gloo on a CPU, nccl on GPUs). A run with K processes and a global
batch B gives the same result as one process with batch B (within float tolerance):

- every process takes its share of each global batch (:class:`StepBatches` over a
  ``DistributedSampler``: the global batch of a step is the same set of samples for any K);
- the loss is a mean over samples (see :mod:`mestereo.losses`), so DDP's gradient average is the
  gradient of the global batch;
- BatchNorm layers normalise with the statistics of the global batch: ``nn.SyncBatchNorm`` on GPUs,
  :class:`GlobalBatchNorm` (the same, in plain differentiable all-reduces) on a CPU, where
  ``SyncBatchNorm`` does not run.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterator
from dataclasses import dataclass

import torch
import torch.distributed as dist
from torch import nn
from torch.distributed.nn.functional import all_reduce
from torch.utils.data import DistributedSampler, Sampler


@dataclass(frozen=True)
class Context:
    """Where this process stands: ``rank`` of ``world`` processes, its ``device``."""

    rank: int = 0
    world: int = 1
    device: torch.device = torch.device("cpu")

    @property
    def main(self) -> bool:
        """The process that logs and writes checkpoints."""
        return self.rank == 0

    @property
    def distributed(self) -> bool:
        return self.world > 1


def setup(device: str = "cpu") -> Context:
    """Join the process group when started by ``torchrun`` (``WORLD_SIZE`` > 1), else a single process.

    ``device="cuda"`` picks GPU ``LOCAL_RANK`` and the nccl backend; a CPU uses gloo.
    """
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    wanted = torch.device(device)
    if wanted.type == "cuda":
        local = int(os.environ.get("LOCAL_RANK", "0"))
        torch.cuda.set_device(local)
        wanted = torch.device("cuda", local)
    if world > 1 and not dist.is_initialized():
        dist.init_process_group("nccl" if wanted.type == "cuda" else "gloo")
    return Context(rank=rank, world=world, device=wanted)


def teardown(context: Context) -> None:
    if context.distributed and dist.is_initialized():
        dist.destroy_process_group()


def broadcast_object(value, context: Context):
    """``value`` of the main process, on every process."""
    if not context.distributed:
        return value
    box = [value]
    dist.broadcast_object_list(box, src=0)
    return box[0]


def barrier(context: Context) -> None:
    if context.distributed:
        dist.barrier()


class GlobalBatchNorm(nn.BatchNorm2d):
    """``nn.BatchNorm2d`` whose training statistics are those of the batch over all processes.

    The same parameters, buffers and state-dict keys as ``nn.BatchNorm2d``; in training mode with a
    process group it computes the mean, then the variance, of the global batch with two
    differentiable all-reduces (``torch.distributed.nn.functional.all_reduce``), so the gradient is
    that of the global batch too; otherwise it is plain BatchNorm.
    """

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not (self.training and dist.is_available() and dist.is_initialized() and dist.get_world_size() > 1):
            return super().forward(x)
        dims = (0, 2, 3)
        count = _all_reduce(x.new_tensor([x.numel() / x.shape[1]]))
        mean = _all_reduce(x.sum(dim=dims)) / count
        var = _all_reduce(((x - mean.view(1, -1, 1, 1)) ** 2).sum(dim=dims)) / count
        if self.track_running_stats:
            with torch.no_grad():
                self.num_batches_tracked += 1
                momentum = self.momentum if self.momentum is not None else 1.0 / float(self.num_batches_tracked)
                unbiased = var * (count / (count - 1).clamp_min(1))
                self.running_mean.lerp_(mean.detach(), momentum)
                self.running_var.lerp_(unbiased.detach(), momentum)
        normed = (x - mean.view(1, -1, 1, 1)) * torch.rsqrt(var.view(1, -1, 1, 1) + self.eps)
        if self.affine:
            normed = normed * self.weight.view(1, -1, 1, 1) + self.bias.view(1, -1, 1, 1)
        return normed


def _all_reduce(x: torch.Tensor) -> torch.Tensor:
    """Differentiable sum over the processes (its backward sums the gradients over the processes too)."""
    with warnings.catch_warnings():
        # deprecated in favour of a functional collective that has no backward; this one has
        warnings.simplefilter("ignore", FutureWarning)
        return all_reduce(x)


def global_batch_norm(module: nn.Module, device: torch.device) -> nn.Module:
    """Every ``nn.BatchNorm2d`` of ``module`` made global-batch: ``nn.SyncBatchNorm`` on a GPU,
    :class:`GlobalBatchNorm` elsewhere. Parameters and buffers are kept (same state-dict keys)."""
    if device.type == "cuda":
        return nn.SyncBatchNorm.convert_sync_batchnorm(module)
    for name, child in module.named_children():
        if type(child) is nn.BatchNorm2d:
            replacement = GlobalBatchNorm(child.num_features, child.eps, child.momentum, child.affine,
                                          child.track_running_stats)
            replacement.load_state_dict(child.state_dict())
            replacement.train(child.training)
            replacement.to(device=child.weight.device if child.affine else device)
            if child.affine:
                replacement.weight.requires_grad_(child.weight.requires_grad)
                replacement.bias.requires_grad_(child.bias.requires_grad)
            setattr(module, name, replacement)
        else:
            global_batch_norm(child, device)
    return module


class StepBatches(Sampler):
    """Batches of ``(index, epoch)`` keys for this process, from step ``start`` on, for ``steps`` steps.

    Epoch ``e`` is the ``DistributedSampler`` order of seed ``seed`` and epoch ``e`` (the same
    permutation on every process); each epoch has ``len(dataset) // global_batch`` steps, and at each
    step this process takes its ``global_batch / world`` samples. The batch of a step depends only on
    ``(seed, step, global_batch)``, so a resumed run picks up exactly where it stopped.
    """

    def __init__(self, length: int, global_batch: int, context: Context, seed: int, start: int = 0,
                 steps: int | None = None) -> None:
        if global_batch % context.world:
            raise ValueError(f"train.batch_size={global_batch} (the global batch) must be divisible by the "
                             f"{context.world} processes")
        self.steps_per_epoch = length // global_batch
        if self.steps_per_epoch < 1:
            raise ValueError(f"the data set has {length} items, fewer than one batch of {global_batch}")
        self.local = global_batch // context.world
        self.sampler = DistributedSampler(range(length), num_replicas=context.world, rank=context.rank,
                                          shuffle=True, seed=seed, drop_last=True)
        self.start = int(start)
        self.steps = steps

    def epoch_of(self, step: int) -> int:
        return step // self.steps_per_epoch

    def __len__(self) -> int:
        if self.steps is None:
            raise TypeError("an endless StepBatches has no length")
        return self.steps

    def __iter__(self) -> Iterator[list[tuple[int, int]]]:
        step, end = self.start, None if self.steps is None else self.start + self.steps
        while end is None or step < end:
            epoch = self.epoch_of(step)
            self.sampler.set_epoch(epoch)
            order = list(self.sampler)
            for j in range(step % self.steps_per_epoch, self.steps_per_epoch):
                if end is not None and step >= end:
                    return
                yield [(i, epoch) for i in order[j * self.local : (j + 1) * self.local]]
                step += 1
