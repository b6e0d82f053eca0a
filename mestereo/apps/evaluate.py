"""``mestereo evaluate``: every scene, every exposure and the fused result of a data set vs its ground truth.

Per scene it runs the configured pipeline (backend per exposure + disparity fusion) and scores each
exposure, the fused map and a per-pixel oracle over the exposures with every metric of
:func:`mestereo.metrics.depth_metrics` (on disparity; also on depth when the scene is calibrated),
bad-3 inside and outside the band around the ground truth's depth edges, plus the share of oracle
gain. Beside it runs the reference, SGBM with the same fusion (``evaluate.reference``, skipped when
the evaluated backend is that same SGBM), and reports the fused map's help and harm rates against it.
Into Hydra's output folder it writes, as it goes, ``scenes.csv`` (one row per scene and method,
flushed after every scene, so an interrupted run keeps every finished scene) and colour-mapped
pictures under ``scenes/``; at the end ``summary.csv`` and ``summary.md`` (the paper's Tables II/III
layout). With no arguments it evaluates the embedded sample.

A scene without ground truth (``data=oakd``, ``data=folder``) is scored instead by its agreement
with SGBM's left-right consistent pixels: one row per scene in ``agreement.csv``, pictures of the
disagreement, and the per-scene table with its mean and worst scene in ``summary.md``.

``mestereo evaluate -m fusion=fixed,contrast_only`` runs one job per preset and collects them into
``comparison.md`` / ``comparison.csv`` in the sweep folder (see :mod:`mestereo.apps.sweep`).
"""

from __future__ import annotations

import csv
import math
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig
from torch import nn
from torch.utils.data import Dataset
from tqdm import tqdm

from mestereo.apps.errors import reporting_user_errors
from mestereo.apps.io import (
    choice,
    open_dataset,
    output_dir,
    scene_folder,
    write_agreement_pictures,
    write_scene_pictures,
)
from mestereo.apps.sweep import AGREEMENT, SUMMARY, collect
from mestereo.config import config_dir
from mestereo.errors import UserError, user_input
from mestereo.evaluation.scene import build_method, build_reference, is_reference, run_reference, run_scene
from mestereo.evaluation.scoring import (
    agreement_row,
    consistent_reference,
    has_ground_truth,
    oracle_disparity,
    scene_rows,
    scene_share_rows,
    summarize,
)
from mestereo.evaluation.tables import (
    AGREEMENT_COLUMNS,
    SCENE_COLUMNS,
    SHARE,
    SUMMARY_COLUMNS,
    CsvLog,
    agreement_markdown,
    as_float,
    has_depth,
    markdown_table,
    number,
    results_markdown,
    write_csv,
)


def share_table(rows: list[dict[str, object]]) -> str:
    header = ["Scene", "best single exposure", "its bad-2", "fused bad-2", "oracle bad-2", SHARE.title]
    lines = [[str(r["scene"]), str(r["best"]), number(r["best_bad2"]), number(r["fused_bad2"]),
              number(r["oracle_bad2"]), number(r[SHARE.key])] for r in scene_share_rows(rows)]
    return markdown_table(header, lines)


HELP_HARM_NOTE = (
    " Against SGBM with the same fusion, on SGBM's matched pixels with ground truth: the help rate is the "
    "share where SGBM is off by more than 3 px and the fused map is not, the harm rate the reverse; "
    "bad-3 on SGBM's holes is the fused map's, on the pixels with ground truth that SGBM left empty."
)


def title() -> str:
    return f"# mestereo evaluate: data={choice('data')}, backend={choice('backend')}, fusion={choice('fusion')}"


def summary_markdown(rows: list[dict[str, object]], summary: list[dict[str, object]], scenes: int) -> str:
    space = ("depth (from each scene's calibration; a prediction farther than the scene's farthest ground "
             "truth counts as that far)") if has_depth(summary) else "disparity (px)"
    return "\n\n".join([
        f"Mean over {scenes} scene(s) with ground truth. The paper's metrics (its Tables II/III) on {space}; "
        "the stereo metrics on disparity (px). Holes count as bad in bad-k and D1 and are left out of the "
        "other metrics (density = predicted share of the pixels with ground truth). bad-3 edge band: on the "
        "pixels within 5 px of a ground-truth depth edge (a jump of more than 1 px between neighbours); "
        "bad-3 rest: on the others. log10 is the mean |log10 error| (the paper's root-mean-square form is "
        "rmse_log10 in the CSV files). The oracle picks the best exposure at every pixel; share of oracle "
        "gain = (best single exposure's bad-2 − bad-2) / (best single exposure's bad-2 − oracle's bad-2)."
        + (HELP_HARM_NOTE if any(math.isfinite(as_float(s.get("help_rate"))) for s in summary) else ""),
        results_markdown(summary),
        "## Share of oracle gain per scene",
        share_table(rows),
    ])


def agreement_summary(rows: list[dict[str, object]]) -> str:
    return "\n\n".join([
        f"## Without ground truth: agreement with SGBM ({len(rows)} scene(s))",
        "On the pixels where SGBM (its own left-right check, then |d_L(x) − d_R(x − d_L(x))| ≤ 1 px "
        "against its right-view map) is consistent, where it is nearly always right: agree-2 is the share "
        "where the fused map is within 2 px of it; SGBM consistent density is the share of pixels that "
        "are; fused density the share of pixels the fused map fills.",
        agreement_markdown(rows),
    ])


#: The CSV files of one scene's rows, and their columns.
LOGS = {"scenes.csv": SCENE_COLUMNS, AGREEMENT: AGREEMENT_COLUMNS}


def finished_rows(path: Path, columns: Sequence[str]) -> list[dict[str, object]]:
    """The complete scenes' rows of an earlier run's ``scenes.csv`` or ``agreement.csv`` (metrics as
    floats): a scene scored against ground truth is complete with its fused and oracle rows; a row cut
    short by a killed run is left out."""
    if not path.is_file():
        return []
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if r.get("scene") and None not in r.values()]
    text = {"scene", "method", "kind", "exposure", "ev"}
    rows = [{k: (v if k in text else as_float(v)) for k, v in r.items() if k in columns} for r in rows]
    if "kind" not in columns:
        return rows
    complete = {r["scene"] for r in rows if r["kind"] == "oracle"} & {r["scene"] for r in rows if r["kind"] == "fused"}
    return [r for r in rows if r["scene"] in complete]


class Logs:
    """The run's CSV files, each started when its first row comes (a data set without ground truth
    writes no ``scenes.csv``). In a folder where an earlier evaluate stopped, its complete scenes are
    kept (:attr:`previous`) and the files continue after them."""

    def __init__(self, out: Path) -> None:
        self.out = out
        self.logs: dict[str, CsvLog] = {}
        self.previous = {name: finished_rows(out / name, columns) for name, columns in LOGS.items()}
        self.scenes: set[str] = set()
        for name, rows in self.previous.items():
            if rows:
                write_csv(out / f".{name}.tmp", rows, LOGS[name])
                os.replace(out / f".{name}.tmp", out / name)  # the complete rows, then appended to
                self.logs[name] = CsvLog(out / name, LOGS[name], append=True)
                self.scenes.update(str(r["scene"]) for r in rows)

    def done(self, scene: str) -> tuple[list[dict[str, object]], list[dict[str, object]]] | None:
        """An earlier run's rows of ``scene`` (scene rows, agreement rows), or ``None`` when it has none."""
        if scene not in self.scenes:
            return None
        return tuple([r for r in self.previous[name] if r["scene"] == scene] for name in LOGS)

    def write(self, name: str, columns: Sequence[str], rows: list[dict[str, object]]) -> None:
        if name not in self.logs:
            self.logs[name] = CsvLog(self.out / name, columns)
        self.logs[name].write(rows)
        self.scenes.update(str(r["scene"]) for r in rows)

    def scenes_on_disk(self) -> set[str]:
        """The scenes whose rows are complete in the files now: read back, since an interrupt can land
        between a write reaching the disk and :attr:`scenes` learning of it."""
        return {str(r["scene"]) for name, columns in LOGS.items() for r in finished_rows(self.out / name, columns)}


def valid_ground_truth(gt: object) -> bool:
    """No ground truth at all (``None``: scored by agreement), or one with a usable pixel (finite, > 0)."""
    return not isinstance(gt, torch.Tensor) or bool((torch.isfinite(gt) & (gt > 0)).any())


@dataclass
class Methods:
    """What runs on every scene: the evaluated pipeline, the image fusion, the reference pipeline (SGBM with
    the same fusion, or None) and whether the fused map is compared with the reference's (help / harm)."""

    pipeline: nn.Module
    image_fusion: nn.Module
    reference: nn.Module | None
    compare: bool


def evaluate_scene(
    cfg: DictConfig, dataset: Dataset, index: int, methods: Methods, logs: Logs, out: Path
) -> tuple[list[dict[str, object]], list[dict[str, object]]]:
    """Score scene ``index`` (against its ground truth, else by agreement with the reference), append its
    rows to ``logs`` (on disk when this returns), draw its pictures. Returns its scene rows and its
    agreement rows (one of the two empty)."""
    reference = methods.reference
    with user_input(f"scene {index + 1}"):
        item = dataset[index]
    earlier = logs.done(str(item.get("name", "scene")))
    if earlier is not None:
        return earlier
    if not valid_ground_truth(item.get("disparity")):
        tqdm.write(f"warning: scene {index + 1} ({item.get('name', '?')}) skipped: its ground truth has no "
                   "valid pixel (all unknown or <= 0)", file=sys.stderr)
        return [], []
    result = run_scene(methods.pipeline, methods.image_fusion, item, cfg.device, cfg.get("adapt"))
    folder = out / "scenes" / scene_folder(index, result.name)
    if has_ground_truth(result) or reference is None:  # no reference: scene_rows names the missing ground truth
        sgbm = run_reference(reference, item, cfg.device)["fused"] if methods.compare else None
        rows = scene_rows(result, reference=sgbm)
        logs.write("scenes.csv", SCENE_COLUMNS, rows)
        if cfg.evaluate.pictures:
            write_scene_pictures(folder, result, oracle_disparity(result.disparities, result.gt))
        return rows, []
    sgbm = run_reference(reference, item, cfg.device)
    consistent = consistent_reference(sgbm["left"], sgbm["right"])
    row = agreement_row(result, consistent)
    logs.write(AGREEMENT, AGREEMENT_COLUMNS, [row])
    if cfg.evaluate.pictures:
        write_agreement_pictures(folder, result, consistent)
    return [], [row]


def run(cfg: DictConfig) -> Path:
    """Evaluate ``cfg``'s pipeline on ``cfg.data``; returns the summary Markdown file."""
    if cfg.collect:
        path = collect(cfg.collect)
        print(f"{path.read_text()}\nwrote {path} and {path.with_suffix('.csv')}")
        return path
    torch.manual_seed(cfg.seed)
    dataset = open_dataset(cfg)
    if cfg.evaluate.limit is not None and cfg.evaluate.limit < 1:
        raise UserError(f"evaluate.limit={cfg.evaluate.limit}: give a number of scenes >= 1, or null for all")
    count = len(dataset) if cfg.evaluate.limit is None else min(len(dataset), int(cfg.evaluate.limit))
    pipeline, image_fusion = build_method(cfg)
    reference = build_reference(cfg)
    methods = Methods(pipeline, image_fusion, reference, reference is not None and not is_reference(cfg))

    out = output_dir()
    logs = Logs(out)
    if logs.scenes:
        print(f"continuing in {out}: {len(logs.scenes)} scene(s) already scored there are kept, not run again")
    rows: list[dict[str, object]] = []
    agreement: list[dict[str, object]] = []
    try:
        with tqdm(range(count), desc="evaluate", unit="scene", dynamic_ncols=True) as scenes:
            for i in scenes:
                scored, agreed = evaluate_scene(cfg, dataset, i, methods, logs, out)
                rows.extend(scored)
                agreement.extend(agreed)
    except KeyboardInterrupt:
        # what is on disk counts, also a scene whose pictures were being drawn
        files = ", ".join(logs.logs) or "no file yet"
        print(f"interrupted: the {len(logs.scenes_on_disk())} finished scene(s) are in {files} of {out}; the same "
              f"command with hydra.run.dir={out} continues")
        raise

    parts = [title()]
    if rows:
        summary = summarize(rows)
        write_csv(out / SUMMARY, summary, SUMMARY_COLUMNS)
        parts.append(summary_markdown(rows, summary, len({r["scene"] for r in rows})))
    if agreement:
        parts.append(agreement_summary(agreement))
    path = out / "summary.md"
    path.write_text("\n\n".join(parts) + "\n")
    print(f"\n{path.read_text()}\nwrote {out}")
    return path


@hydra.main(config_path=str(config_dir()), config_name="evaluate", version_base="1.3")
def main(cfg: DictConfig) -> None:
    with reporting_user_errors(cfg):
        run(cfg)


if __name__ == "__main__":
    from mestereo.apps.cli import main as cli_main

    raise SystemExit(cli_main(["evaluate", *sys.argv[1:]]))
