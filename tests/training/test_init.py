"""train.init: a new run that starts its backend from trained weights (a file or a run folder), with a fresh
optimiser and schedule; weights of another architecture are one clear error, and the lineage stays in the JSON."""

from __future__ import annotations

import json
import shutil

import pytest
import torch
from app_helpers import assert_user_error
from hydra.utils import instantiate
from safetensors.torch import load_file
from train_helpers import TINY, run_train

from mestereo.config import compose
from mestereo.models.checkpoint import latest, read_state_dict, sha256
from mestereo.models.pretrained import read_info, shipped
from mestereo.training import history
from mestereo.training.warm_start import start_from


def tiny_config(*overrides: str):
    return compose([*TINY, *overrides], config_name="train_app")


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """Two steps of the tiny run, exported: (weights file, run folder)."""
    root = tmp_path_factory.mktemp("init_source")
    weights = root / "source.safetensors"
    run = run_train(*TINY, "train.max_steps=2", "train.validation.count=0", f"hydra.run.dir={root / 'run'}",
                    f"train.export={weights}")
    assert run.code == 0, run.err
    return weights, root / "run"


def backend_state(model) -> dict[str, torch.Tensor]:
    return {k: v.clone() for k, v in model.backend.state_dict().items()}


def test_init_from_a_file_loads_exactly_its_weights_and_records_them(exported):
    weights, _ = exported
    model = instantiate(tiny_config().model)
    fresh = backend_state(model)
    record, source = start_from(str(weights), model.backend)
    loaded, stored = backend_state(model), load_file(str(weights))
    assert source == str(weights)
    assert loaded.keys() == stored.keys() and all(torch.equal(loaded[k], stored[k]) for k in stored)
    assert any(not torch.equal(fresh[k], stored[k]) for k in stored)  # the load changed something
    earlier = json.loads(weights.with_suffix(".json").read_text())
    assert record == {"weights": str(weights), "sha256": sha256(weights), "trained_steps": 2,
                      "chunks": earlier["chunks"], "init": None}


def test_init_from_a_run_folder_takes_its_newest_checkpoint_and_its_chunks(exported):
    _, folder = exported
    model = instantiate(tiny_config().model)
    record, _ = start_from(str(folder), model.backend)
    newest, _, step = latest(folder)
    expected = {k[len("backend."):]: v for k, v in read_state_dict(newest).items() if k.startswith("backend.")}
    loaded = backend_state(model)
    assert loaded.keys() == expected.keys() and all(torch.equal(loaded[k], expected[k]) for k in expected)
    assert record["trained_steps"] == step == 2 and record["sha256"] == sha256(newest)
    assert record["chunks"] == history.read_chunks(folder) and len(record["chunks"]) == 1


def test_init_from_the_shipped_name_loads_the_shipped_network():
    model = instantiate(compose(["model=du2cnn_sharp"]).model)
    record, source = start_from("du2cnn_sharp", model.backend)
    info = read_info(shipped("du2cnn_sharp"))
    assert source == str(shipped("du2cnn_sharp")) and record["trained_steps"] == info["trained_steps"]
    assert record["chunks"] == info["chunks"]


def test_a_run_from_init_continues_from_those_weights_and_records_their_lineage(exported, tmp_path):
    weights, _ = exported
    out, fresh_out = tmp_path / "tuned.safetensors", tmp_path / "fresh.safetensors"
    for extra, path in (([f"train.init={weights}"], out), ([], fresh_out)):
        run = run_train(*TINY, "train.max_steps=1", "train.validation.count=0", *extra,
                        f"hydra.run.dir={tmp_path / path.stem}", f"train.export={path}")
        assert run.code == 0, run.err
    source, tuned, fresh = (load_file(str(p)) for p in (weights, out, fresh_out))
    counters = [k for k in source if k.endswith("num_batches_tracked")]
    assert counters
    # the BatchNorm counters carry on from the loaded weights (2 steps, then 1), where a fresh run has 1
    assert all(int(tuned[k]) == int(source[k]) + 1 == 3 and int(fresh[k]) == 1 for k in counters)
    assert any(not torch.equal(tuned[k], source[k]) for k in source if k not in counters)  # and it did step
    info = json.loads(out.with_suffix(".json").read_text())
    earlier = json.loads(weights.with_suffix(".json").read_text())
    assert info["init"]["weights"] == str(weights) and info["init"]["sha256"] == sha256(weights)
    assert info["init"]["trained_steps"] == earlier["trained_steps"] == 2
    assert info["init"]["chunks"] == earlier["chunks"] and len(earlier["chunks"]) >= 1
    assert f"train.init={weights}" in info["command"]
    assert json.loads(fresh_out.with_suffix(".json").read_text())["init"] is None


def test_init_of_another_architecture_is_one_line_that_names_the_shapes(exported, tmp_path):
    weights, _ = exported
    other = [o for o in TINY if not o.startswith("model.du2cnn.decoder.channels")]
    run = run_train(*other, "model.du2cnn.decoder.channels=24", "train.max_steps=1", f"train.init={weights}",
                    f"hydra.run.dir={tmp_path / 'run'}")
    line = assert_user_error(run, f"train.init={weights}")
    assert "shape" in line
    assert not (tmp_path / "run" / "checkpoints").exists()


def test_init_of_a_missing_file_is_one_line(tmp_path):
    missing = tmp_path / "nothing.safetensors"
    run = run_train(*TINY, "train.max_steps=1", f"train.init={missing}", f"hydra.run.dir={tmp_path / 'run'}")
    assert_user_error(run, f"train.init={missing}", "not found")


def test_a_resumed_run_keeps_its_checkpoint_over_init(exported, tmp_path):
    weights, folder = exported
    other = tmp_path / "other.safetensors"  # one step: its BatchNorm counters read 1, the folder's 2
    run = run_train(*TINY, "train.max_steps=1", "train.validation.count=0", f"hydra.run.dir={tmp_path / 'o'}",
                    f"train.export={other}")
    assert run.code == 0, run.err
    copy = tmp_path / "copy"
    shutil.copytree(folder, copy)
    out = tmp_path / "resumed.safetensors"
    run = run_train(*TINY, "train.max_steps=3", "train.validation.count=0", f"train.resume={copy}",
                    f"train.init={other}", f"hydra.run.dir={copy}", f"train.export={out}")
    assert run.code == 0, run.err
    text = run.out + run.err
    assert "resumed from step 2" in text and "not loaded: the resumed checkpoint holds the weights" in text
    resumed = load_file(str(out))
    counters = [k for k in resumed if k.endswith("num_batches_tracked")]
    assert counters and all(int(resumed[k]) == 3 for k in counters)  # 2 + 1: the checkpoint's, not other's
    assert json.loads(out.with_suffix(".json").read_text())["init"] is None  # the run never started from init
