"""The SGBM reference beside the evaluated pipeline: help/harm on the fused row, and when it is skipped."""

import math

import pytest
import torch
from app_helpers import run_app

from mestereo.config import compose
from mestereo.evaluation.scene import SceneResult, is_reference
from mestereo.evaluation.scoring import scene_rows
from mestereo.evaluation.tables import read_csv

NAN = math.nan


def result(fused, gt):
    h, w = gt.shape[-2:]
    return SceneResult(name="s", left=torch.rand(2, 3, h, w), disparities=torch.stack([fused, fused + 5]),
                       weights=torch.full((2, 1, h, w), 0.5), fused=fused, fused_image=torch.rand(3, h, w),
                       gt=gt, calib=None, evs=[-1.0, 1.0])


def test_fused_row_gets_help_and_harm_by_hand():
    gt = torch.full((1, 2, 4), 20.0)
    fused = torch.tensor([[[20.0, 20.0, 30.0, 20.0], [20.0, 30.0, 20.0, 20.0]]])
    sgbm = torch.tensor([[[30.0, 30.0, 20.0, 20.0], [NAN, NAN, 20.0, 20.0]]])
    rows = scene_rows(result(fused, gt), reference=sgbm)
    fused_row = next(r for r in rows if r["method"] == "fused")
    # SGBM matched 6 pixels: wrong on 2 where ours is right, right on 4 of which ours misses 1
    assert fused_row["help_rate"] == pytest.approx(2 / 6) and fused_row["harm_rate"] == pytest.approx(1 / 6)
    assert fused_row["bad3_sgbm_holes"] == pytest.approx(1 / 2)
    assert all("help_rate" not in r for r in rows if r["method"] != "fused")
    assert "help_rate" not in next(r for r in scene_rows(result(fused, gt)) if r["method"] == "fused")


def test_the_reference_is_skipped_for_itself_only():
    def cfg(*overrides):
        return compose(["evaluate.reference=sgbm", *overrides], config_name="evaluate")

    assert is_reference(cfg("backend=sgbm"))
    assert not is_reference(cfg("backend=sgbm", "backend.wls=true"))
    assert not is_reference(cfg())  # the learned default
    assert not is_reference(cfg("backend=sgbm", "evaluate.reference=null"))


@pytest.mark.parametrize(("overrides", "compared"), [(["backend=sgbm"], False),
                                                     (["backend=sgbm", "backend.wls=true"], True),
                                                     (["backend=sgbm", "backend.wls=true", "evaluate.reference=null"],
                                                      False)])
def test_help_harm_columns_follow_the_reference(middlebury, tmp_path, overrides, compared):
    run = run_app("evaluate", "data=middlebury2014", f"data.root={middlebury}", "evaluate.pictures=false",
                  "evaluate.limit=1", *overrides, f"hydra.run.dir={tmp_path}")
    assert run.code == 0, run.err
    fused = next(r for r in read_csv(tmp_path / "scenes.csv") if r["method"] == "fused")
    assert (fused["help_rate"] != "") == compared
    assert ("help rate" in (tmp_path / "summary.md").read_text()) == compared
