"""The configs that stand for a stage's defaults hold exactly its constructor's defaults, so that
``fusion=fixed`` and ``DisparityFusion()`` (and the rest) are the same thing."""

from __future__ import annotations

import inspect

import pytest
from omegaconf import OmegaConf

from mestereo.config import config_dir
from mestereo.fusion.disparity_fusion import DisparityFusion
from mestereo.hdr import HDRMerge, ReinhardTonemap, calibrate_debevec
from mestereo.stereo.sgbm import SGBMStereo

#: (file, node inside it, the constructor); SGBM's config lists every argument (each is a documented key)
CASES = [
    ("backend/sgbm.yaml", (), SGBMStereo),
    ("fusion/fixed.yaml", (), DisparityFusion),
    ("hdr/debevec.yaml", ("merge",), HDRMerge),
    ("hdr/debevec.yaml", ("tonemap",), ReinhardTonemap),
    ("hdr/debevec.yaml", ("calibrate",), calibrate_debevec),
]


def defaults_of(target) -> dict:
    return {k: p.default for k, p in inspect.signature(target).parameters.items()
            if p.default is not inspect.Parameter.empty}


@pytest.mark.parametrize(("path", "node", "target"), CASES, ids=[f"{c[0]}:{'.'.join(c[1]) or '.'}" for c in CASES])
def test_the_config_holds_the_constructor_defaults(path, node, target):
    cfg = OmegaConf.load(config_dir() / path)
    for key in node:
        cfg = cfg[key]
    values = {k: v for k, v in OmegaConf.to_container(cfg).items() if k not in ("_target_", "defaults")}
    defaults = defaults_of(target)
    assert values, path
    assert set(values) <= set(defaults), f"{path}: keys the constructor does not take: {set(values) - set(defaults)}"
    differ = {k: (v, defaults[k]) for k, v in values.items() if v != defaults[k]}
    assert not differ, f"{path}: config value vs constructor default: {differ}"
    if target is SGBMStereo:
        assert set(values) == set(defaults), f"{path}: arguments with no key: {set(defaults) - set(values)}"
    if "_target_" in cfg:
        assert cfg._target_.rsplit(".", 1)[-1] == target.__name__
