"""Exact resume: N steps straight == N/2 steps, a real kill, a resume, N/2 more (identical weights)."""

from __future__ import annotations

import csv
import signal

import torch
from train_helpers import TINY, final_weights, train_subprocess

from mestereo.models.checkpoint import latest

STEPS, HALF = 6, 3


def test_killed_and_resumed_run_matches_the_straight_run(tmp_path):
    common = [*TINY, f"train.max_steps={STEPS}", f"train.checkpoint_every={HALF}", "train.validation.count=0"]
    straight = train_subprocess(*common, f"hydra.run.dir={tmp_path / 'straight'}")
    assert straight.returncode == 0, straight.stderr

    killed_dir = tmp_path / "killed"
    # trains step HALF + 1 (not checkpointed) and then dies of SIGKILL: no clean-up at all
    killed = train_subprocess(*common, f"train.kill_after={HALF + 1}", f"hydra.run.dir={killed_dir}")
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    assert latest(killed_dir)[2] == HALF
    assert not list((killed_dir / "checkpoints").glob("*.tmp"))

    resumed = train_subprocess(*common, f"train.resume={killed_dir}", f"hydra.run.dir={killed_dir}")
    assert resumed.returncode == 0, resumed.stderr
    assert f"resumed from step {HALF}" in resumed.stderr
    assert latest(killed_dir)[2] == STEPS

    a, b = final_weights(tmp_path / "straight"), final_weights(killed_dir)
    assert a.keys() == b.keys()
    different = [k for k in a if not torch.equal(a[k], b[k])]
    assert not different, different
    # the metrics log has each step once: the unsaved step HALF + 1 of the killed run was dropped and redone
    with open(killed_dir / "metrics.csv", newline="") as f:
        resumed_rows = list(csv.DictReader(f))
    with open(tmp_path / "straight" / "metrics.csv", newline="") as f:
        straight_rows = list(csv.DictReader(f))
    assert [int(r["step"]) for r in resumed_rows] == list(range(1, STEPS + 1))
    assert [r["loss"] for r in resumed_rows] == [r["loss"] for r in straight_rows]
