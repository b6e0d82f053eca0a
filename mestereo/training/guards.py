"""What keeps a training run from failing late or losing work: settings and data checked before the
first step, a changed learning rate on resume applied and said, and SIGINT / SIGTERM turned into a
checkpoint at the end of the current step."""

from __future__ import annotations

import math
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import torch
from omegaconf import DictConfig

from mestereo.errors import UserError


def _user_error(message: str) -> Exception:
    return UserError(message)


def check_settings(t: DictConfig) -> None:
    """``train.*`` values that would fail after the first step, or train nothing: a ``UserError`` each."""
    for key in ("checkpoint_every", "batch_size"):
        value = t[key]
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise _user_error(f"train.{key}={value}: give a whole number >= 1")
    try:
        lr = float(t.lr)
    except (TypeError, ValueError):
        raise _user_error(f"train.lr={t.lr}: give a positive number") from None
    if not (math.isfinite(lr) and lr > 0):
        raise _user_error(f"train.lr={t.lr}: give a positive number")


def check_data(t: DictConfig, item: dict[str, Any], name: str) -> None:
    """The first training item has ground truth, at least ``train.augment.exposures`` exposures, and is at least
    as large as ``train.augment.crop``."""
    if not isinstance(item.get("disparity"), torch.Tensor):
        raise _user_error(f"data={name} has no ground-truth disparity to train on "
                          "(train on data=procedural, sceneflow, middlebury2014, ...)")
    keep, exposures = t.augment.get("exposures"), item["stereo"].shape[0]
    if keep is not None and int(keep) > exposures:
        raise _user_error(f"train.augment.exposures={keep} is more than the {exposures} exposures of data={name}: "
                          f"give at most {exposures}, or null for all")
    crop = t.augment.get("crop")
    h, w = item["stereo"].shape[-2:]
    if crop is not None and (int(crop[0]) > h or int(crop[1]) > w):
        raise _user_error(f"train.augment.crop=[{crop[0]},{crop[1]}] is larger than the {h}x{w} images of "
                          f"data={name}: give a crop of at most [{h},{w}], or null for full images")


def apply_lr(optimizer: torch.optim.Optimizer, scheduler, lr: float, factor: float) -> float | None:
    """After a resume, the run's ``train.lr`` instead of the checkpoint's: returns the checkpoint's value
    when it differed (and was replaced), else ``None``. ``factor`` is the schedule's current factor."""
    before = float(scheduler.base_lrs[0])
    if math.isclose(before, lr, rel_tol=1e-12):
        return None
    scheduler.base_lrs = [lr for _ in scheduler.base_lrs]
    for group in optimizer.param_groups:
        group["initial_lr"] = lr
        group["lr"] = lr * factor
    return before


#: Exit status of a run stopped by a signal: 128 + its number, as a shell reports it.
STATUS = {signal.SIGINT: 130, signal.SIGTERM: 143}


class StopRequest:
    """Which signal asked the run to stop (``None`` while none did); :meth:`release` gives the signals
    their earlier handlers back (once the steps are over, a signal should stop the run at once)."""

    def __init__(self) -> None:
        self.signal: int | None = None
        self.previous: dict[int, Any] = {}

    def release(self) -> None:
        for s, handler in self.previous.items():
            signal.signal(s, handler)
        self.previous = {}

    @property
    def status(self) -> int:
        return STATUS.get(self.signal, 128 + int(self.signal or 0))

    @property
    def name(self) -> str:
        return signal.Signals(self.signal).name if self.signal else ""


def ignore_stop_signals(worker_id: int) -> None:
    """``worker_init_fn`` of the training DataLoader: its workers leave SIGINT and SIGTERM to the main
    process. A signal to the whole process group (Ctrl-C in a terminal, ``pkill -f``) would otherwise kill
    a worker first, and its death would end the run before the main process writes its checkpoint; the
    workers still end when the main process shuts the loader down."""
    for s in STATUS:
        signal.signal(s, signal.SIG_IGN)


@contextmanager
def stop_on_signals() -> Iterator[StopRequest]:
    """While inside, SIGINT and SIGTERM only set the request (the loop checks it after each step); a second
    SIGINT interrupts at once. Outside the main thread no handler can be installed: nothing changes."""
    request = StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield request
        return

    def handle(signum, frame):
        if request.signal is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        request.signal = signum

    request.previous = {s: signal.signal(s, handle) for s in STATUS}
    try:
        yield request
    finally:
        request.release()
