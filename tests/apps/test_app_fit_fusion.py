"""mestereo fit_fusion on a handful of tiny procedural scenes: it fits, picks a level option and writes a
preset that the fusion group can load."""

import pytest
import torch
import yaml
from app_helpers import assert_user_error, run_app
from hydra import compose as hydra_compose
from hydra import initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.utils import instantiate
from omegaconf import OmegaConf

from mestereo import DisparityFusion, LearnedFusion
from mestereo.apps.fit_fusion import (
    CONFIDENT_ABOUT,
    LEARNED_ABOUT,
    confident_preset,
    learned_preset,
    preset_header,
    preset_text,
    scene,
    scene_settings,
)
from mestereo.config import compose
from mestereo.data import ProceduralStereo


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
        "fit.width=64", "learned.exposures=[2,3]", "learned.residual_steps=2", f"learned.weights_path={weights}",
        f"fit.preset_path={preset}", f"hydra.run.dir={tmp_path / 'run'}",
    )
    assert run.code == 0, run.err
    info = json.loads(weights.with_suffix(".json").read_text())
    assert info["command"].startswith("mestereo fit_fusion fusion=learned") and "hydra.run.dir" not in info["command"]
    assert {"confident", "mixture median", "mixture mean", "oracle_ce median", "oracle_ce mean"} <= set(info["scores"])
    assert info["chosen"] in info["scores"] and info["data"]["train_scenes"] == 2
    # the residual is fitted on the best network and blend, and kept only if it scores lower
    net_scores = {k: v for k, v in info["scores"].items() if k not in ("metric", "confident") and "residual" not in k}
    best_net = min(net_scores, key=net_scores.get)
    with_residual = info["scores"][f"{best_net} + residual"]
    kept = with_residual < net_scores[best_net]
    assert info["chosen"] == (f"{best_net} + residual" if kept else best_net)
    curve = (tmp_path / "run" / "fit_curve.csv").read_text().splitlines()
    assert curve[0] == "objective,step,loss" and len(curve) == 1 + 2 * 2 + 2
    values = yaml.safe_load(preset.read_text())
    assert values["residual"] is kept and info["learned_fusion"]["residual"] is kept
    values["weights"] = str(weights)
    fusion = instantiate(OmegaConf.create(values))  # the weights fit the preset, residual or not
    assert isinstance(fusion, LearnedFusion) and fusion.fill and fusion.method == best_net.split()[1]
    assert (fusion.residual is not None) is kept


def test_fit_fusion_refuses_a_residual_asked_for_in_the_fusion(tmp_path):
    run = run_app("fit_fusion", "fusion=learned", "fusion.residual=true", f"hydra.run.dir={tmp_path}")
    assert_user_error(run, "learned.residual_steps")


def load_fusion_option(folder, name: str, text: str):
    """``text`` written as ``folder/fusion/<name>.yaml`` and composed by Hydra as that option of the fusion
    group, instantiated."""
    (folder / "fusion").mkdir()
    (folder / "fusion" / f"{name}.yaml").write_text(text)
    if GlobalHydra.instance().is_initialized():
        GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(folder), version_base="1.3"):
        return instantiate(hydra_compose(overrides=[f"+fusion={name}"]).fusion)


def test_confident_preset_loads_back_as_the_fitted_fusion(tmp_path):
    exponents = {"contrast": 0.03741, "exposure": 1.22733, "consistency": 0.49268, "snr": 0.36891,
                 "confidence": 3.96712, "sigma": 0.16304, "tau": 2.02958}
    fitted = DisparityFusion(**exponents, levels=2, median_kernel=5, window=5, response="gamma",
                             method="median", learnable=True)
    header = preset_header(CONFIDENT_ABOUT, "mestereo fit_fusion fit.steps=3",
                           {"levels=1": 0.125, "levels=1 median": 0.1166})
    text = preset_text(header, confident_preset(fitted))
    lines = text.splitlines()
    assert lines[:len(header)] == [f"# {line}" for line in header] and lines[len(header)].startswith("_target_:")
    assert "#   mestereo fit_fusion fit.steps=3" in lines and "levels=1 median 0.1166" in lines[3]
    fusion = load_fusion_option(tmp_path, "fitted", text)
    assert isinstance(fusion, DisparityFusion)
    for name, value in exponents.items():
        assert getattr(fusion, name)().item() == pytest.approx(value, abs=6e-5), name  # 4 decimals kept
    assert (fusion.levels, fusion.median_kernel, fusion.window) == (2, 5, 5)
    assert (fusion.method, fusion.response, fusion.fill) == ("median", "gamma", True)
    assert not any(p.requires_grad for p in fusion.parameters()) and fusion.needs_right


def test_learned_preset_loads_back_as_the_fitted_fusion(tmp_path):
    cfg = compose(["fusion=learned", "fusion.sigma=0.3", "fusion.tau=1.5", "fusion.fill_sigma=0.05",
                   "fusion.response=gamma", "fusion.window=5", "fusion.consistency=false"], config_name="fit_fusion")
    header = preset_header(LEARNED_ABOUT, "mestereo fit_fusion fusion=learned",
                           {"confident": 0.17, "mixture median": 0.15})
    text = preset_text(header, learned_preset(cfg, "mean", "learned_fusion_sgbm"))
    assert text.splitlines()[:len(header)] == [f"# {line}" for line in header]
    fusion = load_fusion_option(tmp_path, "mine", text)
    assert isinstance(fusion, LearnedFusion)
    assert (fusion.method, fusion.response, fusion.window, fusion.consistency) == ("mean", "gamma", 5, False)
    assert (fusion.sigma, fusion.tau, fusion.fill_sigma, fusion.fill) == (0.3, 1.5, 0.05, True)
    assert fusion.residual is None
    shipped = LearnedFusion(weights="learned_fusion_sgbm").state_dict()
    assert all(torch.equal(v, shipped[k]) for k, v in fusion.state_dict().items())


def same_scene(a: dict, b: dict) -> bool:
    return torch.equal(a["stereo"], b["stereo"]) and torch.equal(a["disparity"].nan_to_num(-1),
                                                                  b["disparity"].nan_to_num(-1))


def test_scenes_are_the_data_groups_with_the_fits_size_seed_and_capture():
    overrides = ["fit.height=32", "fit.width=48"]
    cfg = compose(overrides, config_name="fit_fusion")
    # the default data group renders the very scenes ProceduralStereo's defaults do: the shipped presets'
    reference = ProceduralStereo(length=1, height=32, width=48, seed=cfg.fit.seed + 3,
                                 exposure=scene_settings(cfg, 3))[0]
    assert same_scene(scene(cfg, 3), reference)
    # and a data option reaches the fit
    thin = scene(compose([*overrides, "data.dataset.thin_structures=1.0"], config_name="fit_fusion"), 3)
    assert same_scene(thin, ProceduralStereo(length=1, height=32, width=48, seed=cfg.fit.seed + 3,
                                             thin_structures=1.0, exposure=scene_settings(cfg, 3))[0])
    assert not same_scene(thin, reference)


def test_fit_fusion_refuses_data_that_is_not_procedural(tmp_path):
    assert_user_error(run_app("fit_fusion", "data=sample", f"hydra.run.dir={tmp_path}"), "data=sample", "procedural")


def test_fit_fusion_learned_from_given_weights_keeps_them_with_no_steps(tmp_path):
    from safetensors.torch import load_file

    weights = tmp_path / "mine.safetensors"
    common = ["fit_fusion", "fusion=learned", "learned.scenes=2", "learned.validation=1", "learned.steps=0",
              "learned.objectives=[mixture]", "learned.methods=[mean]", "fit.height=48", "fit.width=64",
              "learned.exposures=[2,3]"]
    run = run_app(*common, "learned.init=learned_fusion_sgbm", f"learned.weights_path={weights}",
                  f"hydra.run.dir={tmp_path / 'run'}")
    assert run.code == 0, run.err
    shipped = LearnedFusion(weights="learned_fusion_sgbm").state_dict()
    assert {k: torch.equal(v, shipped[k]) for k, v in load_file(str(weights)).items()} == {k: True for k in shipped}
    missing = run_app(*common, f"learned.init={tmp_path / 'none.safetensors'}", f"hydra.run.dir={tmp_path / 'bad'}")
    assert_user_error(missing, "learned.init", "none.safetensors")
