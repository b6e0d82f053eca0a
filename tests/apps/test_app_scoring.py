import dataclasses
import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from mestereo.apps.sweep import comparison_rows
from mestereo.evaluation.scene import SceneResult
from mestereo.evaluation.scoring import oracle_disparity, scene_rows, share_of_oracle_gain, summarize
from mestereo.evaluation.tables import METRIC_COLUMNS, CsvLog, metric_table, read_csv

NAN = math.nan


def test_oracle_picks_the_closest_exposure_and_skips_holes():
    d = torch.tensor([[[[1.0, NAN, 7.0, NAN, 2.0]]], [[[3.0, 5.0, 7.5, NAN, 2.0]]]])
    gt = torch.tensor([[[2.9, 1.0, 7.1, 4.0, NAN]]])
    # pixel 0: 3 is closer; 1: only exposure 2 has a value; 2: 7.0; 3: every exposure a hole; 4: no gt
    assert torch.equal(oracle_disparity(d, gt).nan_to_num(-1), torch.tensor([[[3.0, 5.0, 7.0, -1, -1]]]))


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 4), st.integers(0, 2**16))
def test_oracle_error_is_at_most_every_exposures_error(n, seed):
    g = torch.Generator().manual_seed(seed)
    d = torch.rand(n, 1, 5, 6, generator=g) * 10
    d[torch.rand(d.shape, generator=g) < 0.2] = NAN
    gt = torch.rand(1, 5, 6, generator=g) * 10
    err = (oracle_disparity(d, gt) - gt).abs().nan_to_num(nan=math.inf)
    assert (err <= (d - gt).abs().nan_to_num(nan=math.inf)).all()


def test_share_of_oracle_gain_by_hand():
    assert share_of_oracle_gain(0.30, 0.28, 0.26) == pytest.approx(0.5)
    assert share_of_oracle_gain(0.30, 0.30, 0.26) == 0.0
    assert share_of_oracle_gain(0.30, 0.32, 0.26) == pytest.approx(-0.5)
    assert math.isnan(share_of_oracle_gain(0.30, 0.30, 0.30))  # the oracle gains nothing


def scene(name, disparities, fused, gt):
    return SceneResult(name=name, left=torch.zeros(len(disparities), 3, 1, 4),
                       disparities=torch.tensor(disparities).reshape(-1, 1, 1, 4),
                       weights=torch.full((len(disparities), 1, 1, 4), 1 / len(disparities)),
                       fused=torch.tensor(fused).reshape(1, 1, 4), fused_image=torch.zeros(3, 1, 4),
                       gt=torch.tensor(gt).reshape(1, 1, 4), calib=None, evs=[-1.0, 1.0])


def test_a_zero_disparity_has_a_finite_log_error_and_keeps_its_epe():
    # 0 px is infinitely far: the log metrics take it as far as the farthest ground truth (4 px), EPE and bad-k
    # take it as it is
    result = scene("s", [[0.0, 10.0, 10.0, 4.0], [10.0, 10.0, 10.0, 4.0]], [10.0, 10.0, 10.0, 4.0],
                   [10.0, 10.0, 10.0, 4.0])
    row = scene_rows(result)[0]
    assert row["disp_log10"] == pytest.approx(abs(math.log10(4 / 10)) / 4)
    assert row["disp_rmse_log"] == pytest.approx(math.sqrt(math.log(4 / 10) ** 2 / 4))
    assert row["disp_epe"] == pytest.approx(10 / 4) and row["disp_bad3"] == pytest.approx(1 / 4)


def test_scene_rows_by_hand():
    # gt 10 everywhere; exposure 1 is 3 px off on two pixels, exposure 2 on the other two (one a hole)
    result = scene("s", [[10.0, 10.0, 13.0, 13.0], [13.0, NAN, 10.0, 10.0]], [10.0, 10.0, 10.0, 13.0],
                   [10.0, 10.0, 10.0, 10.0])
    rows = {r["method"]: r for r in scene_rows(result)}
    assert list(rows) == ["EV -1", "EV +1", "fused", "oracle"]
    assert rows["EV -1"]["disp_bad2"] == pytest.approx(0.5) and rows["EV -1"]["disp_density"] == 1.0
    assert rows["EV +1"]["disp_bad2"] == pytest.approx(0.5) and rows["EV +1"]["disp_density"] == 0.75
    assert rows["EV +1"]["disp_epe"] == pytest.approx(1.0)  # the hole is left out of the EPE
    assert rows["fused"]["disp_bad2"] == pytest.approx(0.25)
    assert rows["oracle"]["disp_bad2"] == 0.0 and rows["oracle"]["disp_epe"] == 0.0
    assert rows["fused"]["share_of_oracle_gain"] == pytest.approx(0.5)
    assert rows["EV -1"]["ev"] == -1.0 and rows["fused"]["ev"] == ""
    assert not any(key.startswith("depth_") for key in rows["fused"])  # no calibration, no depth metrics



def test_scene_depth_metrics_cap_predictions_at_the_farthest_ground_truth():
    # doffs 0 (procedural scenes): a fused disparity of 1e-30 px would be a depth of 1e31 and an abs_rel of 1e30
    result = scene("s", [[10.0, 5.0, 10.0, 10.0]], [10.0, 1e-30, 10.0, 10.0], [10.0, 5.0, 10.0, 10.0])
    result = dataclasses.replace(result, calib={"baseline": 1.0, "focal": 50.0})
    rows = {r["method"]: r for r in scene_rows(result)}
    # the near-zero disparity counts as the farthest ground truth (depth 10, that pixel's own): no error at all
    assert rows["fused"]["depth_abs_rel"] == 0.0 and rows["fused"]["depth_density"] == 1.0
    assert rows["EV -1"]["depth_abs_rel"] == 0.0

def test_summary_means_over_scenes_and_share_from_the_means():
    a = scene("a", [[10.0, 10.0, 13.0, 13.0], [13.0, 13.0, 10.0, 10.0]], [10.0, 10.0, 10.0, 13.0], [10.0] * 4)
    b = scene("b", [[13.0, 13.0, 13.0, 13.0], [10.0, 10.0, 13.0, 13.0]], [10.0, 10.0, 13.0, 13.0], [10.0] * 4)
    summary = {s["method"]: s for s in summarize(scene_rows(a) + scene_rows(b))}
    assert summary["EV -1"]["disp_bad2"] == pytest.approx((0.5 + 1.0) / 2)
    assert summary["fused"]["disp_bad2"] == pytest.approx((0.25 + 0.5) / 2)
    assert summary["fused"]["scenes"] == 2
    # best single per scene: 0.5 and 0.5; oracle: 0 and 0.5 -> (0.5 - 0.375) / (0.5 - 0.25)
    assert summary["fused"]["share_of_oracle_gain"] == pytest.approx(0.5)


def test_csv_log_has_every_row_on_disk_after_each_write(tmp_path):
    log = CsvLog(tmp_path / "scenes.csv", ["scene", "disp_epe"])
    log.write([{"scene": "a", "disp_epe": 0.25}])
    assert read_csv(tmp_path / "scenes.csv") == [{"scene": "a", "disp_epe": "0.25"}]
    log.write([{"scene": "b", "disp_epe": NAN}])
    assert read_csv(tmp_path / "scenes.csv")[1] == {"scene": "b", "disp_epe": ""}


def test_metric_table_bolds_the_best_method_but_not_the_oracle():
    from mestereo.evaluation.tables import STEREO_METRICS

    bad2 = next(m for m in STEREO_METRICS if m.key == "bad2")
    rows = [{"method": "EV -2", "kind": "exposure", "disp_bad2": 0.3},
            {"method": "fused", "kind": "fused", "disp_bad2": 0.2},
            {"method": "oracle", "kind": "oracle", "disp_bad2": 0.1}]
    lines = metric_table(rows, [("disp_bad2", bad2)]).splitlines()
    assert lines[0] == "| Method | bad-2 ↓ |"
    assert lines[2:] == ["| EV -2 | 0.300 |", "| fused | **0.200** |", "| oracle | 0.100 |"]


def test_comparison_keeps_shared_exposure_rows_once_and_every_fused_row():
    def summary(run, fused, exposure=0.3):
        base = dict.fromkeys(METRIC_COLUMNS, "1.0")
        return [{**base, "run": run, "method": "EV +0", "kind": "exposure", "disp_bad2": str(exposure)},
                {**base, "run": run, "method": "fused", "kind": "fused", "disp_bad2": str(fused)},
                {**base, "run": run, "method": "oracle", "kind": "oracle", "disp_bad2": "0.1"}]

    same = comparison_rows(summary("fusion=fixed", 0.2) + summary("fusion=no_pyramid", 0.25))
    labels = [r["label"] for r in same]
    assert labels == ["EV +0", "fused (fusion=fixed)", "fused (fusion=no_pyramid)", "oracle"]
    differ = comparison_rows(summary("backend=a", 0.2) + summary("backend=b", 0.2, exposure=0.4))
    assert [r["label"] for r in differ][:2] == ["EV +0 (backend=a)", "EV +0 (backend=b)"]
