"""Training faults: bad settings before the first step, Ctrl-C / SIGTERM keep the last step, damaged
checkpoints are found (and the previous one used), a changed learning rate on resume is applied and said."""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from app_helpers import assert_user_error, write_exposure_folder
from train_helpers import TINY, environment, run_train

from mestereo.models.checkpoint import latest
from mestereo.training import checkpoint as ckpt

QUICK = [*TINY, "train.validation.count=0"]


def rows_of(run_dir: Path) -> list[dict[str, str]]:
    path = run_dir / "metrics.csv"
    if not path.is_file():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize(("override", "words"), [
    ("train.checkpoint_every=0", ["train.checkpoint_every=0", ">= 1"]),
    ("train.batch_size=0", ["train.batch_size=0"]),
    ("train.lr=-1", ["train.lr=-1", "positive"]),
    ("train.lr=abc", ["train.lr=abc"]),
    ("train.augment.crop=[64,128]", ["train.augment.crop=[64,128]", "40x72 images", "at most [40,72]"]),
    ("train.grad_clip=-1", ["train.grad_clip=-1", "> 0"]),  # a negative max norm flips the gradient: the loss climbs
    ("train.grad_clip=0", ["train.grad_clip=0", "or null"]),
    ("train.warmup_steps=abc", ["train.warmup_steps='abc'", "integer >= 0"]),
    ("train.warmup_steps=-5", ["train.warmup_steps=-5", "integer >= 0"]),
    ("train.max_minutes=abc", ["train.max_minutes='abc'", "> 0"]),
    ("train.max_minutes=-1", ["train.max_minutes=-1", "> 0"]),
    ("train.max_steps=abc", ["train.max_steps='abc'", "integer >= 1"]),
    ("train.max_steps=2.5", ["train.max_steps=2.5", "integer >= 1"]),
    ("train.precision=16", ["train.precision=16", "32 or 64"]),
    ("train.num_workers=-1", ["train.num_workers=-1", "integer >= 0"]),
    ("train.evaluate=maybe", ["train.evaluate='maybe'", "true or false"]),
    ("train.amp=maybe", ["train.amp='maybe'", "true or false"]),
    ("train.min_lr=2", ["train.min_lr=2", "from 0 to 1"]),
    ("train.augment.exposures=3", ["train.augment.exposures=3", "the 2 exposures", "at most 2"]),
    ("train.augment.exposures=0", ["train.augment.exposures must be >= 1"]),
])
def test_bad_settings_are_refused_before_the_first_step(tmp_path, override, words):
    run = run_train(*QUICK, "train.max_steps=3", override, f"hydra.run.dir={tmp_path}")
    assert_user_error(run, *words)
    assert not rows_of(tmp_path) and not (tmp_path / "checkpoints").exists()


def test_a_wording_names_each_key_once(tmp_path):
    run = run_train(*QUICK, "train.max_steps=3", "train.augment.vflip=2", f"hydra.run.dir={tmp_path}")
    line = assert_user_error(run, "train.augment.vflip is a probability")
    assert "augment.augment" not in line
    run = run_train(*QUICK, "train.max_steps=3", "train.loss.l1=-1", f"hydra.run.dir={tmp_path / 'loss'}")
    line = assert_user_error(run, "train.loss.l1 must be >= 0 (a loss weight), got -1")
    assert "loss.loss" not in line


@pytest.mark.skipif(torch.cuda.is_available(), reason="a machine with a GPU runs device=cuda")
def test_cuda_without_a_gpu_is_one_line(tmp_path):
    run = run_train(*QUICK, "train.max_steps=3", "device=cuda", f"hydra.run.dir={tmp_path}")
    assert_user_error(run, "device=cuda", "use device=cpu")
    assert not rows_of(tmp_path)


def test_a_missing_resume_folder_is_named(tmp_path):
    run = run_train(*QUICK, "train.max_steps=3", f"train.resume={tmp_path / 'nowhere'}",
                    f"hydra.run.dir={tmp_path / 'out'}")
    line = assert_user_error(run, f"train.resume={tmp_path / 'nowhere'}: no such folder")
    assert "latest.json" not in line


def test_data_without_ground_truth_is_refused_before_the_first_step(tmp_path):
    scene = write_exposure_folder(tmp_path / "plain", calib=False)
    run = run_train(*[o for o in QUICK if not o.startswith("data.")], "data=folder", f"data.root={scene}",
                    "train.max_steps=3", f"hydra.run.dir={tmp_path / 'out'}")
    assert_user_error(run, "data=folder has no ground-truth disparity")
    assert not rows_of(tmp_path / "out")


@pytest.mark.parametrize(("sig", "status", "name"), [(signal.SIGINT, 130, "SIGINT"), (signal.SIGTERM, 143, "SIGTERM")])
def test_a_signal_finishes_the_step_writes_a_checkpoint_and_says_how_to_resume(tmp_path, sig, status, name):
    """The signal goes to the whole process group, as a terminal's Ctrl-C or ``pkill -f`` sends it: the data
    loader's worker gets it too."""
    run_dir = tmp_path / "run"
    command = [sys.executable, "-m", "mestereo.apps.cli", "train", *QUICK, "train.max_steps=100000",
               "train.checkpoint_every=100000", "train.num_workers=1", f"hydra.run.dir={run_dir}"]
    child = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=environment(),
                             start_new_session=True)
    deadline = time.monotonic() + 120
    while len(rows_of(run_dir)) < 2 and child.poll() is None and time.monotonic() < deadline:
        time.sleep(0.1)
    os.killpg(child.pid, sig)
    out, err = child.communicate(timeout=120)
    assert child.returncode == status, err[-3000:]
    steps = len(rows_of(run_dir))
    _, _, saved = latest(run_dir)
    assert saved == steps >= 2  # every step trained is in the checkpoint: nothing lost
    assert f"{name}: stopped after step {saved}, checkpoint written" in err
    assert f"train.resume={run_dir}" in err and "Traceback" not in err
    resumed = run_train(*QUICK, f"train.max_steps={saved + 1}", f"train.resume={run_dir}", f"hydra.run.dir={run_dir}")
    assert resumed.code == 0, resumed.err
    assert latest(run_dir)[2] == saved + 1


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("trained") / "run"
    run = run_train(*QUICK, "train.max_steps=4", "train.checkpoint_every=2", f"hydra.run.dir={run_dir}")
    assert run.code == 0, run.err
    return run_dir


@pytest.fixture
def two_checkpoints(trained, tmp_path):
    """A copy of a run with checkpoints at steps 2 and 4 (both kept)."""
    return Path(shutil.copytree(trained, tmp_path / "run"))


def test_latest_json_records_the_sums_of_every_kept_checkpoint(two_checkpoints):
    folder = two_checkpoints / "checkpoints"
    info = json.loads((folder / "latest.json").read_text())
    names = sorted(p.name for p in folder.iterdir() if p.name.startswith("step_"))
    assert sorted(info["sha256"]) == names and len(names) == 4
    for name, digest in info["sha256"].items():
        assert ckpt.sha256(folder / name) == digest


def truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def flip_a_bit(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[len(data) - 100] ^= 0x10  # inside the tensors, past the header
    path.write_bytes(bytes(data))


@pytest.mark.parametrize(("damage", "file"), [
    (truncate, "step_0000004.safetensors"), (lambda p: p.write_bytes(b""), "step_0000004.safetensors"),
    (truncate, "step_0000004.state.pt"), (lambda p: p.write_bytes(b""), "step_0000004.state.pt"),
    (flip_a_bit, "step_0000004.safetensors"),
])
def test_a_damaged_newest_checkpoint_falls_back_to_the_previous_one(two_checkpoints, tmp_path, damage, file):
    broken = two_checkpoints / "checkpoints" / file
    damage(broken)
    run = run_train(*QUICK, "train.max_steps=5", f"train.resume={two_checkpoints}", f"hydra.run.dir={two_checkpoints}")
    assert run.code == 0, run.err
    assert f"warning: {broken}" in run.err and "resuming from the previous checkpoint, step 2" in run.err
    assert "resumed from step 2" in run.err
    assert [int(r["step"]) for r in rows_of(two_checkpoints)] == [1, 2, 3, 4, 5]


def test_with_no_complete_checkpoint_left_the_error_names_the_broken_file(two_checkpoints):
    for name in ("step_0000004.safetensors", "step_0000002.state.pt"):
        truncate(two_checkpoints / "checkpoints" / name)
    run = run_train(*QUICK, "train.max_steps=5", f"train.resume={two_checkpoints}", f"hydra.run.dir={two_checkpoints}")
    assert_user_error(run, two_checkpoints / "checkpoints" / "step_0000004.safetensors", "no earlier complete")


def test_a_broken_checkpoint_without_recorded_sums_names_the_file(two_checkpoints):
    pointer = two_checkpoints / "checkpoints" / "latest.json"
    info = json.loads(pointer.read_text())
    del info["sha256"]  # as a run of an earlier version wrote it
    pointer.write_text(json.dumps(info))
    truncate(two_checkpoints / "checkpoints" / "step_0000004.safetensors")
    run = run_train(*QUICK, "train.max_steps=5", f"train.resume={two_checkpoints}", f"hydra.run.dir={two_checkpoints}")
    assert_user_error(run, "step_0000004.safetensors: not a readable safetensors file")


@pytest.mark.parametrize("text", ["{not json", '{"step": 4}', "[]", ""])
def test_a_garbage_latest_json_names_the_file(two_checkpoints, text):
    pointer = two_checkpoints / "checkpoints" / "latest.json"
    pointer.write_text(text)
    run = run_train(*QUICK, "train.max_steps=5", f"train.resume={two_checkpoints}", f"hydra.run.dir={two_checkpoints}")
    assert_user_error(run, f"{pointer}: not a checkpoint pointer")


def test_a_changed_learning_rate_on_resume_is_applied_and_said(two_checkpoints):
    run = run_train(*QUICK, "train.max_steps=6", "train.lr=5e-4", f"train.resume={two_checkpoints}",
                    f"hydra.run.dir={two_checkpoints}")
    assert run.code == 0, run.err
    assert "train.lr=0.0005 applied from step 4 on (the checkpoint's run had 0.001)" in run.err
    rows = rows_of(two_checkpoints)
    from mestereo.training.loop import schedule

    factor = schedule(6, 2, 0.05)
    for row in rows[4:]:  # the new rate, on the schedule of this run (step k trains at factor(k - 1))
        assert float(row["lr"]) == pytest.approx(5e-4 * factor(int(row["step"]) - 1), rel=1e-6)
    same = run_train(*QUICK, "train.max_steps=7", "train.lr=5e-4", f"train.resume={two_checkpoints}",
                     f"hydra.run.dir={two_checkpoints}")
    assert same.code == 0 and "applied from step" not in same.err
