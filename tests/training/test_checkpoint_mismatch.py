"""A checkpoint from another config: one clear error listing the differences, and nothing loaded."""

from __future__ import annotations

import shutil

import pytest
import torch
from app_helpers import assert_user_error
from hydra.utils import instantiate
from train_helpers import TINY, run_train

from mestereo.config import compose
from mestereo.models.checkpoint import latest
from mestereo.training import checkpoint as ckpt
from mestereo.training.loop import identity_of


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("trained")
    run = run_train(*TINY, "train.max_steps=2", "train.validation.count=0", f"hydra.run.dir={run_dir}")
    assert run.code == 0, run.err
    return run_dir


def test_resume_with_another_model_config_names_every_difference(trained_run, tmp_path):
    other = [o for o in TINY if not o.startswith("model.du2cnn.decoder.channels")]
    run = run_train(*other, "model.du2cnn.decoder.channels=24", "train.max_steps=4", f"train.resume={trained_run}",
                    f"hydra.run.dir={tmp_path}")
    assert_user_error(run, "another configuration")
    assert "model.du2cnn.decoder.channels: checkpoint 16 vs this run 24" in run.err
    assert "Traceback" not in run.err


def test_resume_with_another_batch_size_is_refused(trained_run, tmp_path):
    run = run_train(*TINY, "train.batch_size=2", "train.max_steps=4", f"train.resume={trained_run}",
                    f"hydra.run.dir={tmp_path}")
    assert_user_error(run, "data_order.batch_size: checkpoint 4 vs this run 2")


def test_resume_without_the_runs_overrides_is_refused_naming_them(trained_run, tmp_path):
    """As docs/training.md once showed, train.resume alone: the default data and schedule, not the run's."""
    other = [o for o in TINY if not o.startswith(("data.dataset.height", "train.warmup_steps"))]
    run = run_train(*other, "train.augment.ev_offset=0.5", "train.max_steps=4", f"train.resume={trained_run}",
                    f"hydra.run.dir={tmp_path}")
    assert_user_error(run, "data.dataset.height: checkpoint 40 vs this run 128",
                      "train.warmup_steps: checkpoint 2 vs this run 50",
                      "train.augment.ev_offset: checkpoint 1.0 vs this run 0.5",
                      "give the run's overrides again", "it was started with: mestereo train ",
                      "data.dataset.height=40")
    assert latest(trained_run)[2] == 2 and not (tmp_path / "metrics.csv").exists()


def test_resume_may_extend_the_run_and_change_its_budget_and_outputs(trained_run, tmp_path):
    run_dir = tmp_path / "copy"
    shutil.copytree(trained_run, run_dir)
    run = run_train(*TINY, "train.max_steps=3", "train.max_minutes=5", "train.checkpoint_every=7",
                    "train.keep_checkpoints=3", "train.validation.count=1", f"train.resume={run_dir}",
                    f"hydra.run.dir={run_dir}")
    assert run.code == 0, run.err
    assert "resumed from step 2" in run.err
    assert "train.max_steps=3: the schedule from step 2 on runs to step 3 (the checkpoint's run had 2)" in run.err
    assert latest(run_dir)[2] == 3


def test_mismatch_leaves_the_model_untouched(trained_run):
    model_overrides = [o for o in TINY if o.startswith("model.")]
    cfg = compose([*model_overrides, "model.du2cnn.encoder.shared_weights=true"])
    model = instantiate(cfg.model)
    before = {k: v.clone() for k, v in model.state_dict().items()}
    weights, state, _ = latest(trained_run)
    with pytest.raises(ckpt.CheckpointMismatch, match="model.du2cnn.encoder.shared_weights: checkpoint False"):
        ckpt.load(weights, state, model, identity_of(cfg))
    assert all(torch.equal(before[k], v) for k, v in model.state_dict().items())


def test_same_identity_but_different_tensors_lists_the_keys(trained_run, tmp_path):
    """A weights file whose config metadata was forged to match still fails on its keys, before loading."""
    from safetensors.torch import load_file, save_file

    weights, state, _ = latest(trained_run)
    tensors = load_file(str(weights))
    dropped = sorted(tensors)[0]
    del tensors[dropped]
    forged = tmp_path / "forged.safetensors"
    save_file(tensors, str(forged), metadata={"identity": ckpt.json.dumps(ckpt.read_identity(weights))})
    cfg = compose([o for o in TINY if o.startswith("model.")] + ["train.batch_size=4"])
    model = instantiate(cfg.model)
    with pytest.raises(ValueError, match=f"1 missing keys: {dropped}"):
        ckpt.load(forged, state, model, ckpt.read_identity(weights))


def test_config_differences_reports_added_and_removed_keys():
    diffs = ckpt.config_differences({"a": {"b": 1, "c": 2}}, {"a": {"b": 1, "d": 3}})
    assert diffs == ["a.c: checkpoint 2 vs this run '(absent)'", "a.d: checkpoint '(absent)' vs this run 3"]


def test_atomic_write_leaves_no_partial_file(tmp_path):
    target = tmp_path / "x.bin"
    target.write_text("old")

    def failing(path):
        path.write_text("half")
        raise OSError("disk full")

    with pytest.raises(OSError):
        ckpt.atomic_write(target, failing)
    assert target.read_text() == "old"


def test_a_checkpoint_from_before_the_data_and_train_record_is_checked_on_what_it_records(tmp_path):
    import json

    import pytest
    import torch
    from safetensors.torch import save_file

    from mestereo.training.checkpoint import CheckpointMismatch, check_identity

    old = {"model": {"width": 8}, "data_order": {"seed": 0, "batch_size": 2}}
    weights = tmp_path / "step_0000004.safetensors"
    save_file({"w": torch.zeros(1)}, str(weights), metadata={"step": "4", "identity": json.dumps(old)})
    now = {**old, "data": {"height": 72}, "train": {"warmup_steps": 1}}
    check_identity(weights, now)  # data and train were not recorded then: nothing to compare them with
    with pytest.raises(CheckpointMismatch, match=r"model.width: checkpoint 8 vs this run 16"):
        check_identity(weights, {**now, "model": {"width": 16}})
