"""``mestereo train``: a short run through the app writes its checkpoint, metrics and pictures, and learns."""

from __future__ import annotations

import csv
import json

import pytest
from app_helpers import assert_user_error
from PIL import Image
from train_helpers import TINY, run_train

from mestereo.models.checkpoint import latest, read_identity


def test_twenty_steps_write_checkpoint_curve_and_learn(tmp_path):
    run_dir = tmp_path / "run"
    # one fixed batch (4 scenes, no random re-exposure or flips): the loss must go down on it
    run = run_train(*TINY, "model=du2cnn_compact", "train.max_steps=20", "train.checkpoint_every=10",
                    "data.dataset.length=4", "data.dataset.height=32", "data.dataset.width=64", "train.batch_size=4",
                    "train.lr=3e-3", "train.augment.responses=[]",
                    "train.augment.vflip=0", f"hydra.run.dir={run_dir}")
    assert run.code == 0, run.err
    weights, state, step = latest(run_dir)
    assert step == 20 and weights.is_file() and state.is_file()
    assert read_identity(weights)["model"]["du2cnn"]["decoder"]["channels"] == 16
    with open(run_dir / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["step"]) for r in rows] == list(range(1, 21))
    losses = [float(r["loss"]) for r in rows]
    assert sum(losses[-5:]) / 5 < 0.9 * sum(losses[:5]) / 5, losses
    assert losses[-1] < losses[0]
    for picture in ("learning_curve.png", "validation.png"):
        with Image.open(run_dir / picture) as image:
            assert image.size[0] >= 64 and image.size[1] >= 32 and image.getextrema() != ((255, 255),) * 3
    assert json.loads((run_dir / "validation.json").read_text())["items"] == 1


def test_bad_step_count_is_one_line(tmp_path):
    run = run_train(*TINY, "train.max_steps=0", f"hydra.run.dir={tmp_path}")
    assert_user_error(run, "train.max_steps=0")


def test_resume_from_a_folder_without_checkpoint_is_one_line(tmp_path):
    run = run_train(*TINY, "train.max_steps=2", f"train.resume={tmp_path}", f"hydra.run.dir={tmp_path / 'new'}")
    assert_user_error(run, "no checkpoint to resume from")


def test_metrics_log_the_learning_rate_each_step_used(tmp_path):
    run = run_train(*TINY, "train.max_steps=4", "train.warmup_steps=4", "train.lr=1e-3", "train.validation.count=0",
                    f"hydra.run.dir={tmp_path}")
    assert run.code == 0, run.err
    with open(tmp_path / "metrics.csv", newline="") as f:
        logged = [float(r["lr"]) for r in csv.DictReader(f)]
    # the linear warm-up: step k (1-based) of 4 trains at k / 4 of train.lr
    assert logged == pytest.approx([2.5e-4, 5e-4, 7.5e-4, 1e-3], rel=1e-9)
