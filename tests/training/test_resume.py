"""Exact resume: N steps straight == a run killed part-way (SIGKILL from outside), resumed, run to N
(identical weights)."""

from __future__ import annotations

import csv
import signal
import subprocess
import sys
import time

import torch
from train_helpers import TINY, environment, final_weights, train_subprocess

from mestereo.models.checkpoint import latest

STEPS, EVERY = 12, 3


def rows(run_dir) -> int:
    path = run_dir / "metrics.csv"
    return len(path.read_text().splitlines()) - 1 if path.is_file() else 0


def test_killed_and_resumed_run_matches_the_straight_run(tmp_path):
    common = [*TINY, f"train.max_steps={STEPS}", f"train.checkpoint_every={EVERY}", "train.validation.count=0"]
    straight = train_subprocess(*common, f"hydra.run.dir={tmp_path / 'straight'}")
    assert straight.returncode == 0, straight.stderr

    killed_dir = tmp_path / "killed"
    command = [sys.executable, "-m", "mestereo.apps.cli", "train", *common, f"hydra.run.dir={killed_dir}"]
    child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=environment())
    deadline = time.monotonic() + 120
    while rows(killed_dir) <= EVERY and child.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    child.send_signal(signal.SIGKILL)  # a killed job: no clean-up at all, wherever it was
    _, err = child.communicate(timeout=60)
    assert child.returncode == -signal.SIGKILL, err
    saved = latest(killed_dir)[2]
    assert EVERY <= saved < STEPS and saved % EVERY == 0, saved
    assert not list((killed_dir / "checkpoints").glob("*.tmp"))

    resumed = train_subprocess(*common, f"train.resume={killed_dir}", f"hydra.run.dir={killed_dir}")
    assert resumed.returncode == 0, resumed.stderr
    assert f"resumed from step {saved}" in resumed.stderr
    assert latest(killed_dir)[2] == STEPS

    a, b = final_weights(tmp_path / "straight"), final_weights(killed_dir)
    assert a.keys() == b.keys()
    different = [k for k in a if not torch.equal(a[k], b[k])]
    assert not different, different
    # the metrics log has each step once: the killed run's steps after its checkpoint were dropped and redone
    with open(killed_dir / "metrics.csv", newline="") as f:
        resumed_rows = list(csv.DictReader(f))
    with open(tmp_path / "straight" / "metrics.csv", newline="") as f:
        straight_rows = list(csv.DictReader(f))
    assert [int(r["step"]) for r in resumed_rows] == list(range(1, STEPS + 1))
    assert [r["loss"] for r in resumed_rows] == [r["loss"] for r in straight_rows]
