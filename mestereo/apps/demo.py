"""``mestereo demo``: the method on the embedded sample, with pictures and a table against the ground truth.

Per exposure a disparity from the configured backend (the shipped Du2CNN by default, ``backend=sgbm``
for OpenCV SGBM), the disparity fusion, the Mertens fusion of the left images and their radiance map
(``fused_radiance.hdr``, ``.exr`` with the ``hdr`` extra, a tone-mapped ``.png``; ``+hdr=robertson`` merges
with Robertson's method); everything goes into
Hydra's output folder and the table (EPE, bad-2, density of every exposure and of the fused map; holes count as bad) is
printed. Beside the fused disparity go its confidence (``fused_confidence.pfm`` and ``.png``, see
:mod:`mestereo.apps.infer`). Everything comes from the config, so ``mestereo demo backend=... fusion=...`` works.
"""

from __future__ import annotations

import sys
import time

import hydra
import torch
from omegaconf import DictConfig

from mestereo.apps.errors import reporting_user_errors
from mestereo.apps.infer import confidence_of, write_confidence
from mestereo.apps.io import choice, open_dataset, output_dir, write_map_pfm, write_radiance, write_scene_pictures
from mestereo.config import config_dir
from mestereo.errors import UserError, user_input
from mestereo.evaluation.scene import build_method, hdr_config, run_scene, with_radiance
from mestereo.evaluation.scoring import scene_rows
from mestereo.evaluation.tables import Metric, metric_table, write_csv

DEMO_COLUMNS = (
    ("disp_epe", Metric("epe", "disp EPE (px)", True)),
    ("disp_bad2", Metric("bad2", "disp bad-2", True)),
    ("disp_density", Metric("density", "density", False)),
)


def verdict(rows: list[dict[str, object]]) -> str:
    """Whether the fused map beats every single exposure on bad-2, in words."""
    fused = next(r for r in rows if r["kind"] == "fused")
    exposures = [r for r in rows if r["kind"] == "exposure"]
    best = min(exposures, key=lambda r: r["disp_bad2"])
    beats = all(fused["disp_bad2"] < r["disp_bad2"] for r in exposures)
    return (
        f"fused bad-2 {fused['disp_bad2']:.4f} {'beats' if beats else 'does NOT beat'} every single exposure "
        f"(best single: {best['method']}, {best['disp_bad2']:.4f})"
    )


def run(cfg: DictConfig) -> list[dict[str, object]]:
    """The demo on ``cfg``; returns the table's rows (exposures, then the fused map)."""
    start = time.perf_counter()
    torch.manual_seed(cfg.seed)
    dataset = open_dataset(cfg)
    scenes = len(dataset)
    if not 0 <= cfg.demo.scene < scenes:
        raise UserError(f"demo.scene={cfg.demo.scene}: data={choice('data')} has scenes 0..{scenes - 1}")
    with user_input():
        item = dataset[cfg.demo.scene]
    pipeline, image_fusion = build_method(cfg)
    hdr = hdr_config(cfg)
    result = with_radiance(run_scene(pipeline, image_fusion, item, cfg.device, cfg.get("adapt")), hdr)
    rows = scene_rows(result, with_oracle=False, with_depth=False)

    out = output_dir()
    write_map_pfm(out / "fused_disparity.pfm", result.fused)
    write_confidence(out, confidence_of(result))
    write_scene_pictures(out, result)
    write_radiance(out, result, hdr.get("exr"))
    columns = ["method", *(key for key, _ in DEMO_COLUMNS)]
    write_csv(out / "table.csv", rows, columns)
    title = f"{result.name}: backend={choice('backend')}, fusion={choice('fusion')} (holes count as bad)"
    table = metric_table(rows, DEMO_COLUMNS)
    (out / "table.md").write_text(f"{title}\n\n{table}\n")

    print(f"\n{title}\n\n{table}\n\n{verdict(rows)}")
    print(f"done in {time.perf_counter() - start:.1f} s; wrote {out}")
    return rows


@hydra.main(config_path=str(config_dir()), config_name="demo", version_base="1.3")
def main(cfg: DictConfig) -> None:
    with reporting_user_errors(cfg):
        run(cfg)


if __name__ == "__main__":
    from mestereo.apps.cli import main as cli_main

    raise SystemExit(cli_main(["demo", *sys.argv[1:]]))
