"""The README's and docs/stages.md's Python examples run and do what their comments claim."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import torch
from hydra.utils import instantiate

from mestereo.config import compose

ROOT = Path(__file__).resolve().parent.parent


def python_block(path: Path, holding: str) -> str:
    """The fenced ``python`` block of ``path`` that holds ``holding``."""
    blocks = re.findall(r"```python\n(.*?)```", path.read_text(), re.S)
    found = [b for b in blocks if holding in b]
    assert len(found) == 1, f"{path.name}: {len(found)} python blocks hold {holding!r}"
    return found[0]


def same(a: torch.Tensor, b: torch.Tensor) -> bool:
    return torch.equal(a.isnan(), b.isnan()) and torch.equal(a.nan_to_num(0), b.nan_to_num(0))


def test_the_readmes_pipeline_from_hydra_is_the_same_as_the_one_built_by_hand():
    pytest.importorskip("cv2")
    names: dict = {}
    exec(python_block(ROOT / "README.md", "StereoFusionPipeline(SGBMStereo(), DisparityFusion())"), names)
    stack = torch.rand(1, 3, 2, 3, 120, 160, generator=torch.Generator().manual_seed(0))
    assert names["fused"].shape == (1, 1, 120, 160)
    assert same(names["pipeline"](stack), names["pipe"](stack))  # "the same from Hydra"


def test_the_confident_line_of_stages_md_is_the_preset():
    block = python_block(ROOT / "docs" / "stages.md", "confident = DisparityFusion(")
    statement = re.search(r"^confident = DisparityFusion\(.*?\)\s*#", block, re.S | re.M).group(0).rstrip("#")
    names: dict = {}
    exec("from mestereo import DisparityFusion\n" + statement, names)
    preset = instantiate(compose(["fusion=confident"]).fusion)
    generator = torch.Generator().manual_seed(1)
    disparities = 10 + 3 * torch.rand(1, 3, 1, 40, 56, generator=generator)
    disparities[:, :, :, 10:20, 20:30] = float("nan")  # no exposure matched there: the preset fills it
    images = torch.rand(1, 3, 3, 40, 56, generator=generator)
    right = disparities.nan_to_num(10.0) + torch.rand(1, 3, 1, 40, 56, generator=generator)
    fused = names["confident"](disparities, images, right)
    assert not fused.isnan().any()
    assert same(fused, preset(disparities, images, right))  # "= conf/fusion/confident.yaml"
