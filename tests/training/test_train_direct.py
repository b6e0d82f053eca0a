"""``train(cfg, run_dir)`` called directly on a composed config (no Hydra job, no subprocess), and the
optimiser, schedule, loss and augmentation built from their ``_target_`` nodes."""

from __future__ import annotations

import csv
import math

import torch
from hydra.utils import instantiate
from train_helpers import TINY

from mestereo.config import compose
from mestereo.losses import DisparityLoss
from mestereo.models.checkpoint import latest
from mestereo.training.augment import AugmentSettings
from mestereo.training.loop import schedule, train

QUICK = [*TINY, "train.validation.count=0", "train.max_steps=3", "train.checkpoint_every=2"]


def test_train_runs_on_a_composed_config(tmp_path):
    cfg = compose(QUICK, config_name="train_app")
    summary = train(cfg, tmp_path)
    assert summary["step"] == 3 and summary["run_dir"] == str(tmp_path)
    with open(tmp_path / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["step"]) for r in rows] == [1, 2, 3]
    assert all(math.isfinite(float(r["loss"])) for r in rows)
    # the logged learning rate follows the warm-up and cosine of train.scheduler: step k trains at factor(k - 1)
    factor = schedule(3, int(cfg.train.warmup_steps), float(cfg.train.min_lr))
    assert [float(r["lr"]) for r in rows] == [cfg.train.lr * factor(k - 1) for k in (1, 2, 3)]
    assert latest(tmp_path)[2] == 3


def test_the_objects_come_from_their_target_nodes(tmp_path):
    cfg = compose([*QUICK, "train.optimizer._target_=torch.optim.SGD", "~train.optimizer.betas",
                   "~train.optimizer.eps", "+train.optimizer.momentum=0.5"], config_name="train_app")
    t = cfg.train
    optimizer = instantiate(t.optimizer, _convert_="all")([torch.nn.Parameter(torch.zeros(2))])
    assert isinstance(optimizer, torch.optim.SGD) and optimizer.defaults["momentum"] == 0.5
    assert optimizer.defaults["lr"] == t.lr and optimizer.defaults["weight_decay"] == t.weight_decay
    assert isinstance(instantiate(t.loss), DisparityLoss)
    settings = instantiate(t.augment)
    assert isinstance(settings, AugmentSettings) and settings.crop == (32, 64) and settings.exposures == 2
    train(cfg, tmp_path)  # the whole loop runs with the swapped optimiser
    state = torch.load(latest(tmp_path)[1], weights_only=True)
    assert state["optimizer"]["param_groups"][0]["momentum"] == 0.5
