"""Helpers of the training tests: a micro model and tiny procedural data, runs in-process or in a subprocess."""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import torch

from mestereo.apps import cli

# A micro Du2CNN on 32x64 crops of 40x72 procedural scenes with 2 exposures: a step takes milliseconds.
TINY = [
    "data.dataset.height=40", "data.dataset.width=72", "data.dataset.length=16", "data.dataset.exposure.evs=[-1.0,1.0]",
    "train.augment.crop=[32,64]", "train.augment.exposures=2",
    "model.du2cnn.mono.width=8", "model.du2cnn.mono.features=8", "model.du2cnn.mono.head_channels=4",
    "model.du2cnn.encoder.stem_channels=8", "model.du2cnn.encoder.widths=[8,8,16,16,16]",
    "model.du2cnn.encoder.expansions=[1,1,1,2,2]", "model.du2cnn.decoder.channels=16",
    "train.threads=1", "train.evaluate=false", "train.validation.count=1", "train.warmup_steps=2",
]


@dataclass
class Run:
    code: int
    out: str
    err: str


def run_train(*args: str) -> Run:
    """``mestereo train <args>`` in this process."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(["train", *args])
    return Run(code, out.getvalue(), err.getvalue())


def environment() -> dict[str, str]:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONHASHSEED": "0"}
    env.pop("WORLD_SIZE", None)
    return env


def train_subprocess(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    """``mestereo train <args>`` as a child process (so that it can really be killed)."""
    command = [sys.executable, "-m", "mestereo.apps.cli", "train", *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout, env=environment())


def torchrun(nproc: int, *args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    """``torchrun --nproc_per_node=<nproc> -m mestereo.apps.train <args>`` on this machine (gloo)."""
    command = [sys.executable, "-m", "torch.distributed.run", f"--nproc_per_node={nproc}", "--standalone",
               "-m", "mestereo.apps.train", *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout, env=environment())


def final_weights(run_dir: Path) -> dict[str, torch.Tensor]:
    from mestereo.models.checkpoint import latest, read_state_dict

    weights, _, _ = latest(run_dir)
    return read_state_dict(weights)
