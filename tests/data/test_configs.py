"""Every conf/data/*.yaml composes and instantiates its Dataset (path-based ones on tiny temp folders)."""

import numpy as np
import pytest
from hydra.utils import instantiate
from omegaconf import OmegaConf
from ondisk import random_image, save_png, write_2006_scene, write_2014_scene, write_sceneflow

from mestereo.config import compose, config_dir
from mestereo.data import (
    ExposureSettings,
    Middlebury2005,
    Middlebury2006,
    Middlebury2014,
    MotorcycleSample,
    ProceduralStereo,
    SceneFlow,
    StereoFolder,
)


def test_every_data_config_has_a_name_and_a_dataset():
    names = sorted(p.stem for p in (config_dir() / "data").glob("*.yaml"))
    assert names == ["folder", "middlebury2005", "middlebury2006", "middlebury2014", "oakd", "procedural",
                     "procedural_hard", "sample", "sceneflow"]
    for name in names:
        cfg = compose([f"data={name}"])
        assert cfg.data.name == name and "_target_" in cfg.data.dataset
        if name not in ("sample", "procedural", "procedural_hard"):  # the generated data need no folder
            assert OmegaConf.is_missing(cfg.data, "root")


def test_sample_and_procedural_instantiate():
    sample = instantiate(compose(["data=sample", "data.dataset.exposure.evs=null"]).data.dataset)
    assert isinstance(sample, MotorcycleSample) and sample[0]["stereo"].shape == (1, 2, 3, 500, 741)
    procedural = instantiate(compose(["data=procedural", "data.dataset.length=3", "data.dataset.height=32",
                                      "data.dataset.width=48", "seed=5"]).data.dataset)
    assert isinstance(procedural, ProceduralStereo) and len(procedural) == 3
    item = procedural[0]
    assert item["stereo"].shape == (3, 2, 3, 32, 48) and item["name"] == "procedural-000005"


def test_sample_condition_override():
    dataset = instantiate(compose(["data=sample", "data.dataset.exposure.condition=window8_filmic_n5"]).data.dataset)
    assert dataset.settings.evs == (-3.0, -1.5, 0.0, 1.5, 3.0) and dataset.settings.lighting == "window"


@pytest.mark.parametrize(
    "name, cls, write",
    [
        ("middlebury2014", Middlebury2014, lambda root: write_2014_scene(root / "Toy")),
        ("middlebury2006", Middlebury2006, lambda root: write_2006_scene(root / "Aloe")),
        ("middlebury2005", Middlebury2005, lambda root: write_2006_scene(root / "Art")),
        ("sceneflow", SceneFlow, lambda root: write_sceneflow(root, split="TEST")),
    ],
)
def test_path_configs_instantiate_on_tiny_folders(tmp_path, name, cls, write):
    write(tmp_path)
    dataset = instantiate(compose([f"data={name}", f"data.root={tmp_path}"]).data.dataset)
    assert isinstance(dataset, cls) and len(dataset) >= 1
    assert dataset[0]["stereo"].shape[:3] == (3, 2, 3)


def test_folder_config_with_root_or_lists(tmp_path):
    rng = np.random.default_rng(0)
    for side in ("left", "right"):
        for name in ("a", "b"):
            save_png(tmp_path / "capture" / side / f"{name}.png", random_image(rng, 5, 7))
    dataset = instantiate(compose(["data=folder", f"data.root={tmp_path / 'capture'}"]).data.dataset)
    assert isinstance(dataset, StereoFolder) and dataset[0]["stereo"].shape == (2, 2, 3, 5, 7)
    left = tmp_path / "capture" / "left" / "a.png"
    right = tmp_path / "capture" / "right" / "a.png"
    listed = instantiate(compose(["data=folder", "data.root=null", f"data.dataset.left=[{left}]",
                                  f"data.dataset.right=[{right}]"]).data.dataset)
    assert listed[0]["stereo"].shape == (1, 2, 3, 5, 7)


@pytest.mark.parametrize(("name", "default"), [
    ("sample", "mestereo.data.sample.MOTORCYCLE_EXPOSURE"),
    ("procedural", "mestereo.data.procedural.PROCEDURAL_EXPOSURE"),
    ("procedural_hard", "mestereo.data.procedural.PROCEDURAL_EXPOSURE"),
    ("middlebury2014", "mestereo.data.stack.BRACKET"),
    ("sceneflow", "mestereo.data.stack.BRACKET"),
])
def test_every_simulating_data_config_holds_the_one_exposure_node_at_its_data_sets_default(name, default):
    from hydra.utils import get_object

    from mestereo.data.stack import exposure_settings

    node = compose([f"data={name}"]).data.dataset.exposure
    # the same keys everywhere (the shared node), and the values its data set assumes without a config
    assert set(node) == {"evs", "lighting", "stops", "response", "keep_original", "condition"}
    expected = get_object(default)
    assert exposure_settings(node, expected) == expected
    assert exposure_settings(node, ExposureSettings()) == expected
