"""mestereo fit_fusion on a handful of tiny procedural scenes: it fits, picks a level option and writes a
preset that the fusion group can load."""

import yaml
from app_helpers import run_app
from hydra.utils import instantiate
from omegaconf import OmegaConf

from mestereo import DisparityFusion
from mestereo.apps.fit_fusion import scene_settings
from mestereo.config import compose


def test_fit_fusion_writes_a_loadable_preset(tmp_path):
    preset = tmp_path / "fitted.yaml"
    run = run_app(
        "fit_fusion", "fit.scenes=2", "fit.validation=1", "fit.steps=3", "fit.height=48", "fit.width=64",
        "fit.exposures=[3]", f"fit.preset_path={preset}", f"hydra.run.dir={tmp_path / 'run'}",
    )
    assert run.code == 0, run.err
    assert (tmp_path / "run" / "confident.yaml").read_text() == preset.read_text()
    curve = (tmp_path / "run" / "fit_curve.csv").read_text().splitlines()
    assert curve[0] == "levels,step,soft_bad" and len(curve) == 1 + 2 * 3
    values = yaml.safe_load(preset.read_text())
    assert values["learnable"] is False and values["consistency"] > 0 and values["levels"] in (1, None)
    assert values["method"] in ("pyramid", "median") and values["fill"] is True
    fusion = instantiate(OmegaConf.create(values))
    assert isinstance(fusion, DisparityFusion) and fusion.needs_right


def test_scene_conditions_mix_and_evs_are_darkest_first():
    cfg = compose([], config_name="fit_fusion")
    settings = [scene_settings(cfg, i) for i in range(12)]
    assert len({s["lighting"] for s in settings}) >= 5 and len({s["response"] for s in settings}) == 3
    for s in settings:
        assert s["evs"] == sorted(s["evs"]) and abs(sum(s["evs"])) < 1e-6


def test_confident_preset_is_in_the_fusion_group():
    fusion = instantiate(compose(["fusion=confident"]).fusion)
    assert isinstance(fusion, DisparityFusion) and fusion.needs_right and fusion.fill  # dense by default
    assert not instantiate(compose(["fusion=confident", "fusion.fill=false"]).fusion).fill


def test_fit_fusion_learned_writes_weights_their_json_and_a_preset(tmp_path):
    import json

    from mestereo import LearnedFusion

    preset, weights = tmp_path / "learned.yaml", tmp_path / "mine.safetensors"
    run = run_app(
        "fit_fusion", "fusion=learned", "learned.scenes=2", "learned.validation=1", "learned.steps=2",
        "learned.batch=2", "learned.crop=[32,48]", "learned.objectives=[mixture,oracle_ce]", "fit.height=48",
        "fit.width=64", "learned.exposures=[2,3]", f"learned.weights_path={weights}", f"fit.preset_path={preset}",
        f"hydra.run.dir={tmp_path / 'run'}",
    )
    assert run.code == 0, run.err
    info = json.loads(weights.with_suffix(".json").read_text())
    assert info["command"].startswith("mestereo fit_fusion fusion=learned") and "hydra.run.dir" not in info["command"]
    assert {"confident", "mixture median", "mixture mean", "oracle_ce median", "oracle_ce mean"} <= set(info["scores"])
    assert info["chosen"] in info["scores"] and info["data"]["train_scenes"] == 2
    curve = (tmp_path / "run" / "fit_curve.csv").read_text().splitlines()
    assert curve[0] == "objective,step,loss" and len(curve) == 1 + 2 * 2
    values = yaml.safe_load(preset.read_text())
    values["weights"] = str(weights)
    fusion = instantiate(OmegaConf.create(values))
    assert isinstance(fusion, LearnedFusion) and fusion.fill and fusion.method == info["chosen"].split()[1]
