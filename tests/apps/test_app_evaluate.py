import math
import shutil

import numpy as np
import pytest
from app_helpers import assert_user_error, run_app, write_middlebury_scene
from skimage import io as skio

from mestereo.config import compose
from mestereo.evaluation.tables import SCENE_COLUMNS, SUMMARY_COLUMNS, read_csv

METHODS = ["EV -2", "EV +0", "EV +2", "fused", "oracle"]


@pytest.fixture(scope="module")
def evaluated(middlebury, tmp_path_factory):
    out = tmp_path_factory.mktemp("evaluate")
    run = run_app("evaluate", "data=middlebury2014", f"data.root={middlebury}", f"hydra.run.dir={out}")
    assert run.code == 0, run.err
    return out, run


def finite(row, prefix, but=()):
    return [math.isfinite(float(row[c])) for c in row if c.startswith(prefix) and c not in but]


# a disparity of 0 (SGBM gives some) has an infinite log error: +inf is the honest mean there
LOG_COLUMNS = ("disp_log10", "disp_rmse_log10", "disp_rmse_log")


def test_every_scene_every_method_with_every_metric_in_both_spaces(evaluated):
    out, run = evaluated
    rows = read_csv(out / "scenes.csv")
    assert list(rows[0]) == list(SCENE_COLUMNS)
    assert [(r["scene"], r["method"]) for r in rows] == [(s, m) for s in ("Alpha", "Beta") for m in METHODS]
    for r in rows:
        assert all(finite(r, "disp_", but=LOG_COLUMNS)) and all(finite(r, "depth_")), r
        assert all(float(r[c]) > 0 for c in LOG_COLUMNS)  # never NaN
    assert f"wrote {out}" in run.out


def test_oracle_bounds_the_exposures_and_defines_the_share(evaluated):
    out, _ = evaluated
    rows = read_csv(out / "scenes.csv")
    for scene in ("Alpha", "Beta"):
        mine = {r["method"]: r for r in rows if r["scene"] == scene}
        bad2 = {m: float(r["disp_bad2"]) for m, r in mine.items()}
        best = min(bad2[m] for m in METHODS[:3])
        assert bad2["oracle"] <= best
        share = float(mine["fused"]["share_of_oracle_gain"])
        assert share == pytest.approx((best - bad2["fused"]) / (best - bad2["oracle"]))
        assert float(mine["oracle"]["share_of_oracle_gain"]) == pytest.approx(1.0)


def test_summary_is_the_mean_over_scenes_in_the_papers_layout(evaluated):
    out, run = evaluated
    scenes, summary = read_csv(out / "scenes.csv"), read_csv(out / "summary.csv")
    assert list(summary[0]) == list(SUMMARY_COLUMNS)
    assert [r["method"] for r in summary] == METHODS
    for r in summary:
        values = [float(s["depth_abs_rel"]) for s in scenes if s["method"] == r["method"]]
        assert float(r["depth_abs_rel"]) == pytest.approx(np.mean(values))
    markdown = (out / "summary.md").read_text()
    header = next(line for line in markdown.splitlines() if line.startswith("| Method | depth"))
    assert header.split(" | ")[1:9] == ["depth abs_rel ↓", "depth sq_rel ↓", "depth log10 ↓", "depth RMSE ↓",
                                        "depth δ1 ↑", "depth δ2 ↑", "depth δ3 ↑", "depth SSIM ↑ |"]
    assert "| disp bad-2 ↓ |" in markdown and "share of oracle gain" in markdown
    assert "| Alpha | " in markdown and "| Beta | " in markdown  # the per-scene shares
    body = [line for line in markdown.splitlines()
            if line.startswith("| ") and not line.startswith(("| Method", "| Scene")) and "---" not in line]
    cells = [c.strip(" *") for line in body for c in line.strip("| ").split(" | ")[1:]]
    numbers = [float(c) for c in cells if not c.startswith(("exposure", "EV"))]
    # paper's table, stereo table (with the edge band), help/harm of the fused row, the per-scene shares
    assert len(numbers) == 5 * 8 + 5 * 9 + 1 * 3 + 2 * 4 and all(map(math.isfinite, numbers))
    assert markdown.strip() in run.out


def test_bad3_splits_into_the_edge_band_and_the_rest(evaluated, middlebury):
    import torch

    from mestereo.data.pfm import read_pfm
    from mestereo.metrics import edge_band

    out, _ = evaluated
    rows = read_csv(out / "scenes.csv")
    for scene in ("Alpha", "Beta"):
        gt = torch.from_numpy(np.ascontiguousarray(read_pfm(middlebury / scene / "disp0.pfm")))[None, None]
        known = torch.isfinite(gt) & (gt > 0)
        band = edge_band(gt.float())
        inside, outside = int((known & band).sum()), int((known & ~band).sum())
        assert inside > 0 and outside > 0
        for r in (r for r in rows if r["scene"] == scene):
            edge, rest = float(r["disp_bad3_edge"]), float(r["disp_bad3_rest"])
            assert float(r["disp_bad3"]) == pytest.approx((inside * edge + outside * rest) / (inside + outside))


def test_help_and_harm_against_sgbm_on_the_fused_row_only(evaluated):
    out, _ = evaluated
    for r in read_csv(out / "scenes.csv"):
        values = [r[k] for k in ("help_rate", "harm_rate", "bad3_sgbm_holes")]
        if r["method"] == "fused":
            assert all(0 <= float(v) <= 1 for v in values)
        else:
            assert values == ["", "", ""]


def test_pictures_of_every_scene(evaluated):
    out, _ = evaluated
    for folder, (h, w) in (("001-Alpha", (125, 185)), ("002-Beta", (117, 161))):
        for name in ("exp1_disparity", "exp3_weight", "fused_disparity", "gt_disparity", "oracle_disparity",
                     "fused_image"):
            assert skio.imread(out / "scenes" / folder / f"{name}.png").shape == (h, w, 3)


def test_finished_scenes_stay_on_disk_when_a_later_scene_fails(middlebury, tmp_path):
    root = tmp_path / "data"
    shutil.copytree(middlebury, root)
    gamma = write_middlebury_scene(root / "Gamma")
    pfm = (gamma / "disp0.pfm").read_bytes()
    (gamma / "disp0.pfm").write_bytes(pfm[: len(pfm) // 2])  # truncated
    run = run_app("evaluate", "data=middlebury2014", f"data.root={root}", "evaluate.pictures=false",
                  f"hydra.run.dir={tmp_path / 'out'}")
    error = assert_user_error(run, "scene 3: ")
    assert error.startswith("mestereo evaluate: error: scene 3: ") and str(gamma / "disp0.pfm") in error
    assert "Traceback" not in run.err
    rows = read_csv(tmp_path / "out" / "scenes.csv")
    assert [(r["scene"], r["method"]) for r in rows] == [(s, m) for s in ("Alpha", "Beta") for m in METHODS]


def test_multirun_over_fusions_gives_one_table(middlebury, tmp_path):
    sweep = tmp_path / "sweep"
    run = run_app("evaluate", "-m", "fusion=fixed,no_pyramid", "data=middlebury2014",
                  f"data.root={middlebury}", "evaluate.pictures=false", "evaluate.limit=1",
                  f"hydra.sweep.dir={sweep}")
    assert run.code == 0, run.err
    rows = read_csv(sweep / "comparison.csv")
    assert [(r["run"], r["method"]) for r in rows] == [(f"fusion={f}", m) for f in ("fixed", "no_pyramid")
                                                       for m in METHODS]
    markdown = (sweep / "comparison.md").read_text()
    labels = [line.split(" | ")[0][2:] for line in markdown.splitlines()
              if line.startswith("| ") and "---" not in line]
    fused = ["fused (fusion=fixed)", "fused (fusion=no_pyramid)"]
    assert labels[:7] == ["Method", *METHODS[:3], *fused, "oracle"]
    assert f"wrote {sweep / 'comparison.md'}" in run.out

    (sweep / "comparison.md").unlink()
    again = run_app("evaluate", f"collect={sweep}", f"hydra.run.dir={tmp_path / 'collect'}")
    assert again.code == 0, again.err
    assert (sweep / "comparison.md").read_text() == markdown


def test_no_arguments_evaluates_the_embedded_sample():
    cfg = compose(config_name="evaluate")
    assert cfg.data.name == "sample" and cfg.data.dataset._target_ == "mestereo.data.sample.MotorcycleSample"
    assert cfg.collect is None and cfg.evaluate.pictures
