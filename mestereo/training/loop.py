"""The training loop of ``mestereo train``: data, loss, optimiser, schedule, logging, checkpoints, resume, DDP.

:func:`train` runs one training job from a composed config (``conf/train_app.yaml``) into a run
folder: ``metrics.csv`` (one row per step, written as it goes), ``checkpoints/`` (see
:mod:`mestereo.training.checkpoint`), and at the end ``learning_curve.png``, ``validation.png``,
``validation.json`` and, with ``train.evaluate``, the evaluation of the trained pipeline on
``train.eval_data`` (``summary.csv`` / ``summary.md``, the files ``mestereo evaluate collect=``
gathers from a multirun).
"""

from __future__ import annotations

import csv
import json
import math
import os
import random
import sys
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf
from safetensors.torch import save_file
from torch import nn
from torch.utils.data import DataLoader
from tqdm import tqdm

from mestereo.errors import UserError
from mestereo.evaluation import visualize as vis
from mestereo.evaluation.preflight import check_device
from mestereo.evaluation.scene import run_scene
from mestereo.evaluation.scoring import scene_rows, summarize
from mestereo.evaluation.tables import SUMMARY_COLUMNS, results_markdown, write_csv
from mestereo.losses import sequence_loss
from mestereo.models.checkpoint import latest
from mestereo.models.pretrained import config_path_for
from mestereo.training import checkpoint as ckpt
from mestereo.training import history
from mestereo.training.augment import AugmentedStereo, collate
from mestereo.training.curves import learning_curve, prediction_grid
from mestereo.training.distributed import (
    Context,
    StepBatches,
    barrier,
    broadcast_object,
    global_batch_norm,
    setup,
    teardown,
)
from mestereo.training.guards import (
    StopRequest,
    apply_lr,
    check_data,
    check_settings,
    ignore_stop_signals,
    stop_on_signals,
)
from mestereo.training.warm_start import start_from

METRICS = "metrics.csv"
COLUMNS = ["step", "epoch", "loss", "l1", "ssim", "grad", "fused_loss", "sequence_loss", "epe", "bad3", "lr",
           "grad_norm", "pairs_per_s", "elapsed_s"]


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def schedule(max_steps: int, warmup_steps: int, min_lr: float):
    """LR factor of step ``s``: linear warm-up to 1 over ``warmup_steps``, then a cosine down to ``min_lr``."""

    def factor(step: int) -> float:
        if step < warmup_steps:
            return (step + 1) / warmup_steps
        progress = min(1.0, (step - warmup_steps) / max(1, max_steps - warmup_steps))
        return min_lr + (1 - min_lr) * 0.5 * (1 + math.cos(math.pi * progress))

    return factor


#: The ``train.*`` keys that may change between the chunks of a run: its length and time budget (a longer
#: ``max_steps`` stretches the schedule, and is said), the learning rate (applied and said), the threads and
#: workers, how often and where it writes, and what it does after the last step. ``batch_size`` is compared
#: in the identity's ``data_order``.
CHUNK_KEYS = ("resume", "max_minutes", "max_steps", "lr", "threads", "num_workers", "checkpoint_every",
              "keep_checkpoints", "init", "evaluate", "eval_data", "export", "validation", "batch_size")


def own_values(raw: Any, resolved: Any) -> Any:
    """``resolved`` without the keys whose ``raw`` value repeats another key of the tree (``lr: ${..lr}`` in
    ``train.optimizer``): a difference is named once, under the key that is set."""
    if not isinstance(raw, dict):
        return resolved
    return {k: own_values(v, resolved[k]) for k, v in raw.items() if not (isinstance(v, str) and v.startswith("${."))}


def identity_of(cfg: DictConfig) -> dict[str, Any]:
    """What a checkpoint must share with the run that loads it: everything that changes what is trained (the
    model and its fusion, the data, the data order, the ``train`` keys but :data:`CHUNK_KEYS`), under the
    config's own key names."""
    train = own_values(OmegaConf.to_container(cfg.train), OmegaConf.to_container(cfg.train, resolve=True))
    for key in CHUNK_KEYS:
        train.pop(key, None)
    return {
        "model": OmegaConf.to_container(cfg.model, resolve=True),
        "data_order": {"seed": int(cfg.seed), "batch_size": int(cfg.train.batch_size)},
        "data": OmegaConf.to_container(cfg.data, resolve=True),
        "train": train,
    }


def unwrap(model: nn.Module) -> nn.Module:
    return model.module if isinstance(model, nn.parallel.DistributedDataParallel) else model


def pixel_errors(pred: torch.Tensor, gt: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Batch EPE and bad-3 (share of valid pixels off by more than 3 px) of ``pred`` vs ``gt``."""
    valid = torch.isfinite(gt) & (gt > 0)
    error = (pred - gt).abs()[valid]
    if error.numel() == 0:
        return pred.new_tensor(math.nan), pred.new_tensor(math.nan)
    return error.mean(), (error > 3).float().mean()


class MetricsLog:
    """``metrics.csv`` of a run, one row per step, flushed every row; a resumed run first drops the rows
    after its checkpoint (steps that were trained but not saved before the run stopped)."""

    def __init__(self, path: Path, start: int) -> None:
        self.path = path
        kept: list[dict[str, str]] = []
        if start > 0 and path.is_file():
            with open(path, newline="") as f:
                kept = [r for r in csv.DictReader(f) if int(r["step"]) <= start]
        self.file = open(path, "w", newline="")
        self.writer = csv.DictWriter(self.file, fieldnames=COLUMNS)
        self.writer.writeheader()
        self.writer.writerows(kept)
        self.file.flush()
        self.board = None
        try:
            from torch.utils.tensorboard import SummaryWriter

            self.board = SummaryWriter(str(path.parent / "tensorboard"))
        except ImportError:  # TensorBoard is optional
            pass

    def write(self, row: Mapping[str, float]) -> None:
        self.writer.writerow({k: row.get(k, "") for k in COLUMNS})
        self.file.flush()
        if self.board is not None:
            for k, v in row.items():
                if k not in ("step", "epoch"):
                    self.board.add_scalar(f"train/{k}", v, int(row["step"]))

    def close(self) -> None:
        self.file.close()
        if self.board is not None:
            self.board.close()


def build_model(cfg: DictConfig, context: Context) -> nn.Module:
    seed_everything(int(cfg.seed))  # the same initial weights on every process
    model = instantiate(cfg.model)
    if context.distributed:
        model = global_batch_norm(model, context.device)
    return model.to(context.device, dtype_of(cfg))


def dtype_of(cfg: DictConfig) -> torch.dtype:
    """``train.precision``: 32 (float32, the default) or 64 (float64: slow, for exact comparisons)."""
    precision = int(cfg.train.precision)
    if precision not in (32, 64):
        raise ValueError(f"train.precision must be 32 or 64, got {cfg.train.precision}")
    return torch.float32 if precision == 32 else torch.float64


def trainable(module: nn.Module) -> list[nn.Parameter]:
    return [p for p in module.parameters() if p.requires_grad]


def resume_state(cfg: DictConfig, model: nn.Module, log) -> tuple[dict[str, Any] | None, Path | None]:
    """Load ``train.resume`` (a run folder) into ``model``; returns the training state and the folder."""
    if not cfg.train.resume:
        return None, None
    folder = Path(str(cfg.train.resume)).expanduser().resolve()
    if not folder.is_dir():
        raise UserError(f"train.resume={cfg.train.resume}: no such folder (give the folder of the run to continue)")
    try:
        with warnings.catch_warnings(record=True) as notes:
            warnings.simplefilter("always")
            weights, state_file, step = latest(folder)
        for note in notes:  # a damaged newest checkpoint: one line on the fallback
            log(f"warning: {note.message}")
        state = ckpt.load(weights, state_file, model, identity_of(cfg))
    except ckpt.CheckpointMismatch as error:
        raise UserError(f"train.resume={cfg.train.resume}: {error}; give the run's overrides again "
                        f"({started_with(folder)}), changing only train.max_steps, train.max_minutes, train.lr "
                        "or where and how often it writes; to go on with other settings on purpose, start a new "
                        f"run from its weights: train.init={cfg.train.resume}") from error
    except (FileNotFoundError, ValueError) as error:
        raise UserError(f"train.resume={cfg.train.resume}: {error}") from error
    log(f"resumed from step {step} ({weights})")
    return state, folder


def started_with(folder: Path) -> str:
    """The command that started the run in ``folder``, as its ``chunks.json`` recorded it (the run folder's
    ``.hydra/overrides.yaml`` is the latest chunk's, when that chunk ran in the same folder)."""
    chunks = history.read_chunks(folder)
    command = chunks[0].get("command") if chunks else None
    return f"it was started with: {command}" if command else f"{folder / history.CHUNKS} records no command"


def init_backend(cfg: DictConfig, model: nn.Module, run_dir: Path, context: Context, log) -> None:
    """``train.init``: a new run's backend starts from trained weights (:mod:`mestereo.training.warm_start`), with
    this run's fresh optimiser and schedule; the record of those weights goes into ``run_dir`` for the export."""
    try:
        record, source = start_from(str(cfg.train.init), model.backend)
    except (FileNotFoundError, ValueError) as error:
        raise UserError(f"train.init={cfg.train.init}: {error}") from error
    if context.main:
        history.write_init(run_dir, record)
    log(f"backend started from {source}")


def train(cfg: DictConfig, run_dir: str | Path) -> dict[str, Any]:
    """Train as ``cfg`` says, writing into ``run_dir`` (or into the resumed run's folder). Returns a
    summary: ``{"run_dir", "step", "validation": {...}}``."""
    check_device(cfg.device)
    context = setup(cfg.device)
    try:
        with stop_on_signals() as request:
            return _train(cfg, Path(run_dir), context, request)
    finally:
        teardown(context)


@dataclass
class Session:
    """One training run while its steps run: what :func:`build` makes and the other stages use."""

    cfg: DictConfig
    run_dir: Path
    context: Context
    model: nn.Module            # the unwrapped model (checkpoints, export)
    net: nn.Module              # what the steps call: the model, or its DDP wrapper
    optimizer: torch.optim.Optimizer
    scheduler: torch.optim.lr_scheduler.LRScheduler
    loss_fn: nn.Module
    batches: StepBatches
    loader: DataLoader
    dtype: torch.dtype
    amp: bool
    end_to_end: bool            # the fusion has parameters: the fused map gets its own loss
    start: int
    identity: dict[str, Any]
    metrics: MetricsLog | None = None
    bar: Any = None
    log: Any = print


def warmup_cosine(optimizer: torch.optim.Optimizer, max_steps: int, warmup_steps: int,
                  min_lr: float) -> torch.optim.lr_scheduler.LambdaLR:
    """``train.scheduler``: the learning rate times :func:`schedule`'s factor at every step."""
    return torch.optim.lr_scheduler.LambdaLR(optimizer, schedule(int(max_steps), int(warmup_steps), float(min_lr)))


def build(cfg: DictConfig, run_dir: Path, context: Context, log) -> Session:
    """The model, the optimiser, the schedule and the loss (``train.optimizer``, ``train.scheduler``,
    ``train.loss``: ``_target_`` nodes), the resumed state (``train.resume``), the augmented data and its
    loader, in the order that keeps a resumed run's random streams exact."""
    t = cfg.train
    model = build_model(cfg, context)
    optimizer = instantiate(t.optimizer, _convert_="all")(trainable(model))
    scheduler = instantiate(t.scheduler)(optimizer)
    state, resumed_dir = resume_state(cfg, model, log)
    if t.get("init") and state is not None:
        log(f"train.init={t.init} not loaded: the resumed checkpoint holds the weights")
    elif t.get("init"):
        init_backend(cfg, model, run_dir, context, log)
    start = 0
    if state is not None:
        optimizer.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
        start = int(state["step"])
        ckpt.set_rng_state(state["rng"])
        run_dir = resumed_dir
        before = apply_lr(optimizer, scheduler, float(t.lr), scheduler.lr_lambdas[0](start))
        if before is not None:
            log(f"train.lr={t.lr} applied from step {start} on (the checkpoint's run had {before:g})")
        if state.get("max_steps", t.max_steps) != t.max_steps:
            log(f"train.max_steps={t.max_steps}: the schedule from step {start} on runs to step {t.max_steps} "
                f"(the checkpoint's run had {state['max_steps']})")
    run_dir = Path(broadcast_object(str(run_dir), context))
    net = model
    if context.distributed:
        ids = [context.device.index] if context.device.type == "cuda" else None
        # the MiDaS-style clue network has a block that its forward never uses (as in MiDaS itself)
        net = nn.parallel.DistributedDataParallel(model, device_ids=ids, find_unused_parameters=True)

    raw = instantiate(cfg.data.dataset)
    rng = ckpt.rng_state()  # reading an item must not move the random streams a resumed run restored
    check_data(t, raw[0], str(cfg.data.get("name", "?")))
    ckpt.set_rng_state(rng)
    dataset = AugmentedStereo(raw, instantiate(t.augment), seed=int(cfg.seed))
    steps = max(0, int(t.max_steps) - start)
    batches = StepBatches(len(dataset), int(t.batch_size), context, int(cfg.seed), start=start, steps=steps)
    # its own generator: the loader's seed draw must not move the global RNG, which the model may use in its
    # forward (hint dropout) and which a resumed run restores before this point
    loader = DataLoader(dataset, batch_sampler=batches, collate_fn=collate, num_workers=int(t.num_workers),
                        persistent_workers=False, generator=torch.Generator().manual_seed(int(cfg.seed)),
                        worker_init_fn=ignore_stop_signals)
    dtype = dtype_of(cfg)
    return Session(
        cfg=cfg, run_dir=run_dir, context=context, model=model, net=net, optimizer=optimizer,
        scheduler=scheduler, loss_fn=instantiate(t.loss), batches=batches, loader=loader, dtype=dtype,
        amp=bool(t.amp) and context.device.type == "cuda" and dtype == torch.float32,
        end_to_end=any(p.requires_grad for p in model.fusion.parameters()), start=start,
        identity=identity_of(cfg), log=log,
    )


def train_step(s: Session, batch: Mapping[str, torch.Tensor]) -> tuple[torch.Tensor, float]:
    """One optimisation step on ``batch``: the per-exposure loss, the deep supervision of a refining
    backend's earlier estimates and, end to end, the fused map's loss (``train.loss_weights``). Returns the
    logged values (:data:`LOGGED`, averaged over the processes) and the gradient norm before clipping."""
    t, device, dtype = s.cfg.train, s.context.device, s.dtype
    stack = batch["stereo"].to(device, dtype, non_blocking=True)
    gt = batch["disparity"].to(device, dtype, non_blocking=True)
    with torch.autocast(device.type, dtype=torch.bfloat16, enabled=s.amp):
        out = s.net(stack, return_intermediates=True)
    disparities = out["disparities"].to(dtype)
    n = disparities.shape[1]
    terms = s.loss_fn.terms(disparities.flatten(0, 1), gt.repeat_interleave(n, dim=0))
    loss = terms["loss"]
    fused_loss = torch.zeros((), device=device, dtype=dtype)
    deep_loss = torch.zeros((), device=device, dtype=dtype)
    weights = t.loss_weights
    if "sequence" in out and float(weights.sequence) > 0:
        estimates = out["sequence"].to(dtype).flatten(1, 2)  # (S, B * N, 1, H, W)
        deep_loss = sequence_loss(estimates, gt.repeat_interleave(n, dim=0), float(weights.gamma))
        loss = loss + float(weights.sequence) * deep_loss
    if s.end_to_end:
        fused_loss = s.loss_fn(out["disparity"].to(dtype), gt)
        loss = loss + float(weights.fused) * fused_loss
    s.optimizer.zero_grad(set_to_none=True)
    loss.backward()
    clip = float(t.grad_clip) if t.grad_clip else math.inf
    grad_norm = torch.nn.utils.clip_grad_norm_(trainable(s.model), clip)
    s.optimizer.step()
    s.scheduler.step()
    with torch.no_grad():
        epe, bad3 = pixel_errors(out["disparity"].detach().to(dtype), gt)
        logged = torch.stack([loss.detach(), terms["l1"].detach(), terms["ssim"].detach(), terms["grad"].detach(),
                              fused_loss.detach(), deep_loss.detach(), epe, bad3])
        if s.context.distributed:
            torch.distributed.all_reduce(logged)
            logged /= s.context.world
    return logged, float(grad_norm)


#: The values :func:`train_step` returns, in order (columns of ``metrics.csv``).
LOGGED = ["loss", "l1", "ssim", "grad", "fused_loss", "sequence_loss", "epe", "bad3"]


def save_checkpoint(s: Session, step: int, epoch: int | None = None) -> None:
    """The checkpoint of ``step`` (main process only): the weights, the optimiser, the schedule and where
    the data order stands."""
    if not s.context.main:
        return
    order = {**s.identity["data_order"], "step": step}
    if epoch is not None:
        order["epoch"] = epoch
    state = {"optimizer": s.optimizer.state_dict(), "scheduler": s.scheduler.state_dict(), "data_order": order,
             "max_steps": int(s.cfg.train.max_steps)}
    ckpt.save(s.run_dir, step, s.model, state, s.identity, keep=int(s.cfg.train.keep_checkpoints))


def finish(s: Session, step: int) -> dict[str, Any]:
    """After the last step (main process): the learning curve, the validation, the evaluation and the
    export that ``train`` asks for, and ``train_summary.json``."""
    t, run_dir = s.cfg.train, s.run_dir
    summary: dict[str, Any] = {"run_dir": str(run_dir), "step": step}
    if s.context.main:
        s.metrics.close()
        history.end_chunk(run_dir, step, "max_steps" if step >= int(t.max_steps) else "max_minutes")
        model = s.model.float()  # the pictures, the evaluation and the export run in float32
        learning_curve(run_dir / METRICS, run_dir / "learning_curve.png")
        summary["validation"] = validate(s.cfg, model, run_dir, s.context.device)
        if t.evaluate:
            summary["evaluation"] = str(evaluate(s.cfg, model, run_dir))
        if t.export:
            summary["export"] = str(export_backend(s.cfg, model, t.export, step, run_dir))
        (run_dir / "train_summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        s.log(f"trained to step {step}; wrote {run_dir}")
    return summary


def _train(cfg: DictConfig, run_dir: Path, context: Context, request: StopRequest | None = None) -> dict[str, Any]:
    """:func:`build`, then :func:`train_step` until ``train.max_steps`` (or the time budget, or a signal),
    a :func:`save_checkpoint` every ``train.checkpoint_every`` steps and at the end, then :func:`finish`."""
    t = cfg.train
    check_settings(t)
    request = request or StopRequest()
    if t.threads:
        torch.set_num_threads(int(t.threads))
    main = context.main

    def log(message: str) -> None:
        if main:
            tqdm.write(message, file=sys.stderr)

    s = build(cfg, run_dir, context, log)
    run_dir = s.run_dir
    if main:
        s.metrics = MetricsLog(run_dir / METRICS, s.start)
        history.start_chunk(run_dir, command_line(), s.start)
    bar = tqdm(total=int(t.max_steps), initial=s.start, desc="train", unit="step", dynamic_ncols=True,
               disable=not main)
    began = time.monotonic()
    budget = None if t.max_minutes is None else float(t.max_minutes) * 60
    step, saved = s.start, s.start
    s.net.train()
    for batch in s.loader:
        tick = time.monotonic()
        lr = s.optimizer.param_groups[0]["lr"]  # the rate this step uses (the step moves the schedule on)
        logged, grad_norm = train_step(s, batch)
        step += 1
        elapsed = time.monotonic() - began
        stop = budget is not None and elapsed > budget
        stop = bool(broadcast_object(stop, context)) if budget is not None else False
        signalled = request.signal is not None
        signalled = bool(broadcast_object(signalled, context)) if context.distributed else signalled
        stop = stop or signalled
        if main:
            row = dict(zip(LOGGED, logged.tolist()))
            pairs = batch["stereo"].shape[0] * batch["stereo"].shape[1] * context.world / max(time.monotonic() - tick,
                                                                                              1e-9)
            row.update(step=step, epoch=s.batches.epoch_of(step - 1), lr=lr,
                       grad_norm=grad_norm, pairs_per_s=pairs, elapsed_s=elapsed)
            s.metrics.write(row)
            bar.update(1)
            bar.set_postfix(loss=f"{row['loss']:.3f}", epe=f"{row['epe']:.2f}", pairs_s=f"{pairs:.1f}")
        if step % int(t.checkpoint_every) == 0 or stop or step == int(t.max_steps):
            save_checkpoint(s, step, s.batches.epoch_of(step))
            saved = step
            barrier(context)
        if signalled:
            bar.close()
            if main:
                s.metrics.close()
                history.end_chunk(run_dir, step, "signal")
            log(f"{request.name or 'a signal'}: stopped after step {step}, checkpoint written; continue with "
                f"mestereo train train.resume={run_dir} (and the same overrides)")
            raise SystemExit(request.status)
        if stop:
            log(f"stopping at step {step}: train.max_minutes={t.max_minutes} reached")
            break
    request.release()
    bar.close()
    if saved != step:
        save_checkpoint(s, step)
    summary = finish(s, step)
    barrier(context)
    return summary


def validation_set(cfg: DictConfig) -> AugmentedStereo:
    """Held-out items: the training data with another seed (when it has one), unaugmented, cropped."""
    node = cfg.data.dataset
    overrides = {"seed": int(cfg.seed) + int(cfg.train.validation.seed_offset)} if "seed" in node else {}
    dataset = instantiate(node, **overrides)
    return AugmentedStereo(dataset, instantiate(cfg.train.augment), seed=int(cfg.seed), enabled=False)


@torch.no_grad()
def validate(cfg: DictConfig, model: nn.Module, run_dir: Path, device: torch.device) -> dict[str, float]:
    """EPE / bad-3 of the fused output on ``train.validation.count`` held-out items, their picture in
    ``validation.png`` and the numbers in ``validation.json``."""
    count = int(cfg.train.validation.count)
    if count < 1:
        return {}
    dataset = validation_set(cfg)
    was_training = model.training
    model.eval()
    rows, epes, bads = [], [], []
    for i in range(min(count, len(dataset))):
        item = dataset[i]
        gt = item["disparity"][None].to(device)
        pred = model(item["stereo"][None].to(device)).float()
        epe, bad3 = pixel_errors(pred, gt)
        epes.append(float(epe))
        bads.append(float(bad3))
        vmin, vmax = vis.disparity_range(item["disparity"], pred[0].cpu())
        left = item["stereo"][item["stereo"].shape[0] // 2, 0]
        rows.append([(f"{item['name']}: left", vis.rgb(left)),
                     ("ground truth", vis.colorize(item["disparity"], vmin, vmax)),
                     (f"fused, EPE {float(epe):.2f}", vis.colorize(pred[0].cpu(), vmin, vmax))])
    model.train(was_training)
    prediction_grid(rows, run_dir / "validation.png")
    result = {"items": len(epes), "epe": float(np.nanmean(epes)), "bad3": float(np.nanmean(bads))}
    (run_dir / "validation.json").write_text(json.dumps(result, indent=2) + "\n")
    return result


@torch.no_grad()
def evaluate(cfg: DictConfig, model: nn.Module, run_dir: Path) -> Path:
    """The trained pipeline on ``train.eval_data`` as ``mestereo evaluate`` scores it: ``summary.csv``
    and ``summary.md`` in the run folder (so that ``mestereo evaluate collect=<sweep>`` gathers runs)."""
    dataset = instantiate(cfg.train.eval_data.dataset)
    image_fusion = instantiate(cfg.image_fusion).eval()
    was_training = model.training
    model.eval()
    rows = []
    for i in range(len(dataset)):
        rows.extend(scene_rows(run_scene(model, image_fusion, dataset[i], next(model.parameters()).device)))
    model.train(was_training)
    summary = summarize(rows)
    write_csv(run_dir / "summary.csv", summary, SUMMARY_COLUMNS)
    path = run_dir / "summary.md"
    path.write_text(f"# mestereo train: the trained pipeline on {cfg.train.eval_data.name}\n\n"
                    f"{results_markdown(summary)}\n")
    return path


def command_line() -> str | None:
    """``mestereo train <overrides>`` of the running Hydra job (``None`` outside one)."""
    if not HydraConfig.initialized():
        return None
    return "mestereo train " + " ".join(HydraConfig.get().overrides.task)


def export_backend(cfg: DictConfig, model: nn.Module, path: str | os.PathLike, step: int,
                   run_dir: str | os.PathLike | None = None) -> Path:
    """Write the trained Du2CNN (the pipeline's backend) as a safetensors file and, beside it, a JSON
    with its config, the training config, the command that reproduces it and, from ``run_dir``, every
    chunk of the run (commands, steps, times, machines: :mod:`mestereo.training.history`)."""
    path = Path(path).expanduser()
    if not path.is_absolute():
        path = Path(HydraConfig.get().runtime.cwd) / path
    backend = model.backend
    tensors = {k: v.detach().cpu().contiguous() for k, v in backend.state_dict().items()}
    ckpt.atomic_write(path, lambda p: save_file(tensors, str(p), metadata={"format": "mestereo.Du2CNN"}))
    overrides = [o for o in HydraConfig.get().overrides.task if not o.startswith("train.export")]
    info = {
        "du2cnn": OmegaConf.to_container(cfg.model.du2cnn, resolve=True),
        "trained_steps": step,
        "command": "mestereo train " + " ".join(overrides),
        "train": OmegaConf.to_container(cfg.train, resolve=True),
        "data": OmegaConf.to_container(cfg.data, resolve=True),
        "seed": int(cfg.seed),
        "chunks": history.read_chunks(run_dir) if run_dir is not None else [],
        "init": history.read_init(run_dir) if run_dir is not None else None,
        "machine": history.machine(),
    }
    info["train"].pop("eval_data", None)
    ckpt.atomic_write(config_path_for(path), lambda p: p.write_text(json.dumps(info, indent=2) + "\n"))
    return path
