"""Chunked training: runs that stop on train.max_minutes and continue with train.resume equal the straight run,
for the guided matching network (its SGBM hints are dropped at random: the resumed RNG must replay them)."""

from __future__ import annotations

import json

import pytest
import torch
from train_helpers import final_weights, train_subprocess

from mestereo.models.checkpoint import latest
from mestereo.training.history import read_chunks

STEPS = 4
SHARP = [
    "experiment=du2cnn_sharp", "data.dataset.height=40", "data.dataset.width=96", "data.dataset.length=16",
    "data.dataset.exposure.evs=[0.0]", "train.augment.crop=[32,64]", "train.batch_size=2",
    "model.du2cnn.encoder.stem_channels=8", "model.du2cnn.encoder.widths=[8,8,16,16,16]",
    "model.du2cnn.encoder.expansions=[1,1,1,2,2]", "model.du2cnn.decoder.channels=16",
    "model.du2cnn.matching.max_disparity=16", "model.du2cnn.matching.refinement.iterations=2",
    "model.du2cnn.guidance.sgbm.num_disparities=16", "data.dataset.max_disparity=14.0",
    "train.threads=1", "train.num_workers=0", "train.validation.count=0", "train.warmup_steps=2",
    f"train.max_steps={STEPS}", "train.checkpoint_every=100",
]


def test_two_time_budgeted_chunks_equal_the_straight_run(tmp_path):
    pytest.importorskip("cv2")
    straight = train_subprocess(*SHARP, f"hydra.run.dir={tmp_path / 'straight'}")
    assert straight.returncode == 0, straight.stderr[-2000:]

    chunked = tmp_path / "chunked"
    # a budget spent after the first step: the chunk stops there, writes its checkpoint and says so
    first = train_subprocess(*SHARP, "train.max_minutes=1e-9", f"hydra.run.dir={chunked}")
    assert first.returncode == 0, first.stderr[-2000:]
    assert "train.max_minutes=1e-09 reached" in first.stderr
    assert latest(chunked)[2] == 1
    second = train_subprocess(*SHARP, f"train.resume={chunked}", f"hydra.run.dir={chunked}")
    assert second.returncode == 0, second.stderr[-2000:]
    assert "resumed from step 1" in second.stderr
    assert latest(chunked)[2] == STEPS

    chunks = read_chunks(chunked)
    assert [(c["start_step"], c["end_step"], c["reason"]) for c in chunks] == [(0, 1, "max_minutes"),
                                                                              (1, STEPS, "max_steps")]
    assert "train.resume=" in chunks[1]["command"] and chunks[0]["machine"]["cpu_count"] >= 1

    # exporting from the finished run (no step left to train) writes the weights with the whole history
    exported = train_subprocess(*SHARP, f"train.resume={chunked}", f"hydra.run.dir={chunked}",
                                f"train.export={tmp_path / 'w.safetensors'}")
    assert exported.returncode == 0, exported.stderr[-2000:]
    info = json.loads((tmp_path / "w.json").read_text())
    assert [c["start_step"] for c in info["chunks"]] == [0, 1, STEPS] and info["trained_steps"] == STEPS
    assert info["machine"]["torch"] == torch.__version__

    a, b = final_weights(tmp_path / "straight"), final_weights(chunked)
    assert a.keys() == b.keys() and any("matching" in k for k in a)
    different = [k for k in a if not torch.equal(a[k], b[k])]
    assert not different, different
