"""Result tables: the metric columns, CSV files written row by row, and Markdown in the paper's layout.

A result row is a flat dict. Metric columns carry the space they were computed in: ``disp_*`` on
disparity (pixels), ``depth_*`` on depth from the calibration (the units of the baseline). The
comparison with the SGBM reference (``help_rate``, ``harm_rate``, ``bad3_sgbm_holes``, on disparity)
fills the fused rows only. Scenes without ground truth get agreement rows (:data:`AGREEMENT_COLUMNS`).
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from mestereo.metrics import DEPTH_KEYS as DEPTH_SPACE_KEYS
from mestereo.metrics import EDGE_KEYS, STEREO_KEYS


@dataclass(frozen=True)
class Metric:
    key: str  # key of the metric (mestereo.metrics.depth_metrics, edge_band_metrics, ...)
    title: str  # column title
    lower_is_better: bool


# The paper's Tables II/III, in their order.
PAPER_METRICS = (
    Metric("abs_rel", "abs_rel", True),
    Metric("sq_rel", "sq_rel", True),
    Metric("log10", "log10", True),
    Metric("rmse", "RMSE", True),
    Metric("delta1", "δ1", False),
    Metric("delta2", "δ2", False),
    Metric("delta3", "δ3", False),
    Metric("ssim", "SSIM", False),
)
# The stereo field's, always on disparity.
STEREO_METRICS = (
    Metric("epe", "EPE", True),
    Metric("bad1", "bad-1", True),
    Metric("bad2", "bad-2", True),
    Metric("bad3", "bad-3", True),
    Metric("bad3_edge", "bad-3 edge band", True),  # within 5 px of a ground-truth depth edge
    Metric("bad3_rest", "bad-3 rest", True),
    Metric("d1", "D1", True),
    Metric("density", "density", False),
)
# In the CSV files, every key of depth_metrics: disparity space has them all, depth space has no
# pixel-threshold metrics. (Our "log10" is the usual mean |log10 difference|; "rmse_log10" is the
# paper's equation 8, a root-mean-square of log10 differences; "rmse_log" uses natural logarithms.)
DISPARITY_KEYS = DEPTH_SPACE_KEYS + STEREO_KEYS
DEPTH_KEYS = DEPTH_SPACE_KEYS

SHARE = Metric("share_of_oracle_gain", "share of oracle gain", False)
# The fused map against SGBM with the same fusion (mestereo.metrics.help_harm), on disparity.
REFERENCE_METRICS = (
    Metric("help_rate", "help rate (SGBM wrong, ours right)", False),
    Metric("harm_rate", "harm rate (SGBM right, ours wrong)", True),
    Metric("bad3_sgbm_holes", "bad-3 on SGBM's holes", True),
)

ROW_KEYS = ("method", "kind", "exposure", "ev")
METRIC_COLUMNS = (
    *(f"disp_{k}" for k in DISPARITY_KEYS),
    *(f"disp_{k}" for k in EDGE_KEYS),
    *(f"depth_{k}" for k in DEPTH_KEYS),
    SHARE.key,
    *(m.key for m in REFERENCE_METRICS),
)
SCENE_COLUMNS = ("scene", *ROW_KEYS, *METRIC_COLUMNS)
SUMMARY_COLUMNS = (*ROW_KEYS, "scenes", *METRIC_COLUMNS)
# Scenes without ground truth: the fused map against SGBM's left-right consistent pixels.
AGREEMENT_METRICS = (
    Metric("agree2", "agree-2 (within 2 px of SGBM)", False),
    Metric("sgbm_density", "SGBM consistent density", False),
    Metric("fused_density", "fused density", False),
)
AGREEMENT_COLUMNS = ("scene", *(m.key for m in AGREEMENT_METRICS))


def as_float(value: object) -> float:
    """A table cell as float: empty or missing -> NaN."""
    if value is None or value == "":
        return math.nan
    return float(value)


def cell(value: object) -> str:
    """A CSV cell: floats in full precision, NaN as empty."""
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return "" if value is None else str(value)


class CsvLog:
    """A CSV file written row by row: every :meth:`write` is flushed to disk before it returns, so an
    interrupted run keeps every row written so far. A new log starts an empty file, unless ``append``.

    Example:
        >>> import tempfile
        >>> path = Path(tempfile.mkdtemp()) / "scenes.csv"
        >>> log = CsvLog(path, ["scene", "disp_epe"])
        >>> log.write([{"scene": "a", "disp_epe": 0.5}])
        >>> path.read_text().splitlines()
        ['scene,disp_epe', 'a,0.5']
    """

    def __init__(self, path: str | Path, columns: Sequence[str], append: bool = False) -> None:
        self.path = Path(path)
        self.columns = list(columns)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if not (append and self.path.is_file()):  # append: go on after the rows an earlier run wrote
            with self.path.open("w", newline="") as f:
                csv.writer(f).writerow(self.columns)

    def write(self, rows: Iterable[Mapping[str, object]]) -> None:
        # the rows go out in one write call, so an interrupt leaves all of them on disk or none
        text = io.StringIO()
        writer = csv.writer(text)
        for row in rows:
            writer.writerow([cell(row.get(c)) for c in self.columns])
        with self.path.open("a", newline="") as f:
            f.write(text.getvalue())
            f.flush()
            os.fsync(f.fileno())


def write_csv(path: str | Path, rows: Sequence[Mapping[str, object]], columns: Sequence[str]) -> Path:
    log = CsvLog(path, columns)
    log.write(rows)
    return log.path


def read_csv(path: str | Path) -> list[dict[str, str]]:
    with Path(path).open(newline="") as f:
        return list(csv.DictReader(f))


def number(value: float, digits: int = 3) -> str:
    return "–" if value is None or math.isnan(value) else f"{value:.{digits}f}"


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(" --- " for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def metric_table(
    rows: Sequence[Mapping[str, object]],
    columns: Sequence[tuple[str, Metric]],
    label: str = "method",
    bold_best: bool = True,
    first: str = "Method",
) -> str:
    """A Markdown table: one line per row (``first`` heads the column of its ``label``), one column per
    ``(column key, metric)``, arrows say which way is better, and the best value of each column
    (oracle rows excepted) is bold."""
    header = [first] + [f"{m.title} {'↓' if m.lower_is_better else '↑'}" for _, m in columns]
    best: dict[str, float] = {}
    for key, metric in columns:
        values = [as_float(r.get(key)) for r in rows if r.get("kind") != "oracle"]
        values = [v for v in values if not math.isnan(v)]
        if values:
            best[key] = min(values) if metric.lower_is_better else max(values)
    lines = []
    for r in rows:
        cells = [str(r.get(label, ""))]
        for key, _ in columns:
            v = as_float(r.get(key))
            text = number(v)
            if bold_best and r.get("kind") != "oracle" and v == best.get(key):
                text = f"**{text}**"
            cells.append(text)
        lines.append(cells)
    return markdown_table(header, lines)


def has_depth(rows: Sequence[Mapping[str, object]]) -> bool:
    """Whether every row has depth-space metrics (every scene was calibrated)."""
    return bool(rows) and all(not math.isnan(as_float(r.get("depth_abs_rel"))) for r in rows)


def results_markdown(rows: Sequence[Mapping[str, object]], label: str = "method") -> str:
    """Two tables: the paper's metrics in the layout of its Tables II/III (on depth when every scene is
    calibrated, else on disparity; the column names say which), then the stereo metrics on disparity
    (bad-3 in the ground truth's edge band and outside it among them) with the share of oracle gain;
    and a third, the help and harm rates against SGBM, for the rows that have them."""
    space = "depth" if has_depth(rows) else "disp"
    paper = [
        (f"{space}_{m.key}", Metric(m.key, f"{space} {m.title}", m.lower_is_better))
        for m in PAPER_METRICS
    ]
    stereo = [(f"disp_{m.key}", Metric(m.key, f"disp {m.title}", m.lower_is_better)) for m in STEREO_METRICS]
    stereo.append((SHARE.key, SHARE))
    tables = [metric_table(rows, paper, label), metric_table(rows, stereo, label)]
    compared = [r for r in rows if not math.isnan(as_float(r.get(REFERENCE_METRICS[0].key)))]
    if compared:
        tables.append(metric_table(compared, [(m.key, m) for m in REFERENCE_METRICS], label, bold_best=False))
    return "\n\n".join(tables)


def agreement_markdown(rows: Sequence[Mapping[str, object]]) -> str:
    """One line per scene, then their mean and the worst scene (lowest agreement)."""
    columns = [(m.key, m) for m in AGREEMENT_METRICS]
    mean = {"scene": "**mean**", **{k: sum(as_float(r[k]) for r in rows) / len(rows) for k, _ in columns}}
    worst = min(rows, key=lambda r: as_float(r["agree2"]))
    lines = [*rows, mean, {**worst, "scene": f"**worst: {worst['scene']}**"}]
    return metric_table(lines, columns, label="scene", bold_best=False, first="Scene")
