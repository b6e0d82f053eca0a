"""One table from a multirun of ``mestereo evaluate``: each job's summary, side by side.

Every job of ``mestereo evaluate -m ...`` writes ``summary.csv`` into its folder (scenes with ground
truth) or ``agreement.csv`` (scenes without, scored by agreement with SGBM); at the end of the multirun
:class:`CollectSweep` (a Hydra callback, set in ``conf/evaluate.yaml``) calls :func:`collect`, which
writes ``comparison.csv`` (every job's rows, with a ``run`` column) and ``comparison.md`` into the sweep
folder, and for agreement jobs ``agreement_comparison.csv`` (every job's scenes) and
``agreement_comparison.md`` (one line per job: mean and worst agreement). ``mestereo evaluate
collect=<sweep folder>`` does the same for a finished (or interrupted) sweep.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from mestereo.errors import UserError
from mestereo.evaluation.tables import (
    AGREEMENT_COLUMNS,
    AGREEMENT_METRICS,
    METRIC_COLUMNS,
    SHARE,
    SUMMARY_COLUMNS,
    as_float,
    markdown_table,
    number,
    read_csv,
    results_markdown,
    write_csv,
)

SUMMARY = "summary.csv"
AGREEMENT = "agreement.csv"
#: The agreement comparison of a sweep, ``.md`` and ``.csv``.
AGREEMENT_COMPARISON = "agreement_comparison"


def job_overrides(job: Path) -> list[str]:
    """A job's command-line overrides (``["fusion=contrast_only", ...]``), as Hydra recorded them."""
    overrides = job / ".hydra" / "overrides.yaml"
    return [str(i) for i in OmegaConf.load(overrides)] if overrides.is_file() else []


def job_labels(jobs: Sequence[Path]) -> tuple[list[str], list[str]]:
    """Each job's label (the overrides that not every job shares, else its folder name) and the
    overrides shared by every job."""
    overrides = [job_overrides(job) for job in jobs]
    shared = [o for o in overrides[0] if all(o in other for other in overrides[1:])]
    labels = [
        ", ".join(o for o in own if o not in shared) or job.name
        for job, own in zip(jobs, overrides, strict=True)
    ]
    return labels, shared


def job_folders(sweep: Path, results: str = SUMMARY) -> list[Path]:
    """The sweep's job folders that hold ``results`` (a summary, or agreement rows), in job order (numeric
    folder names sort as numbers)."""
    jobs = [p.parent for p in sweep.rglob(results) if p.parent != sweep]
    key = lambda p: [(0, int(s), "") if s.isdigit() else (1, 0, s) for s in p.relative_to(sweep).parts]  # noqa: E731
    return sorted(jobs, key=key)


def comparison_rows(rows: Sequence[Mapping[str, str]]) -> list[dict[str, str]]:
    """The rows of the comparison table: every run's fused result, labelled by its overrides; the
    exposures and the oracle once when every run has the same (a sweep over fusions), else per run."""
    groups: dict[tuple[str, str], list[Mapping[str, str]]] = {}
    for r in rows:
        groups.setdefault((r["kind"], r["method"]), []).append(r)
    out = []
    for kind in ("exposure", "fused", "oracle"):
        for (k, method), members in groups.items():
            if k != kind:
                continue
            shared = all(all(m[c] == members[0][c] for c in METRIC_COLUMNS) for m in members)
            if kind != "fused" and shared:
                out.append({**members[0], "label": method})
            else:
                out.extend({**m, "label": f"{method} ({m['run']})"} for m in members)
    return out


def _override_dict(job: Path) -> dict[str, str]:
    return dict(o.split("=", 1) for o in job_overrides(job) if "=" in o)


def _best(rows: Sequence[Mapping[str, str]], kind: str) -> float:
    values = [float(r["disp_bad2"]) for r in rows if r["kind"] == kind]
    return min(values) if values else float("nan")


def pivot_markdown(jobs: Sequence[Path], rows_by_job: Sequence[Sequence[Mapping[str, str]]]) -> str | None:
    """For a sweep over exactly two overrides (e.g. ``fusion`` x a capture condition): one row per value of
    the other override, with the best single exposure's and the oracle's bad-2, then each fusion's bad-2 and
    share of oracle gain. ``None`` for any other sweep."""
    overrides = [_override_dict(job) for job in jobs]
    keys = [k for k in overrides[0] if len({o.get(k) for o in overrides}) > 1]
    if len(keys) != 2:
        return None
    col_key = "fusion" if "fusion" in keys else keys[1]
    row_key = next(k for k in keys if k != col_key)
    row_values = list(dict.fromkeys(o[row_key] for o in overrides))
    col_values = list(dict.fromkeys(o[col_key] for o in overrides))
    cells: dict[tuple[str, str], str] = {}
    singles: dict[str, float] = {}
    oracles: dict[str, float] = {}
    for o, rows in zip(overrides, rows_by_job, strict=True):
        fused = next((r for r in rows if r["kind"] == "fused"), None)
        if fused is None:
            continue
        singles[o[row_key]] = _best(rows, "exposure")
        oracles[o[row_key]] = _best(rows, "oracle")
        cells[o[row_key], o[col_key]] = f"{float(fused['disp_bad2']):.4f} ({float(fused[SHARE.key] or 'nan'):+.2f})"
    header = [row_key, "best single", "oracle", *(f"{col_key}={c}" for c in col_values)]
    lines = [[r, f"{singles.get(r, float('nan')):.4f}", f"{oracles.get(r, float('nan')):.4f}",
              *(cells.get((r, c), "") for c in col_values)] for r in row_values]
    note = (f"bad-2 on disparity (holes count as bad) of the fused map, and in brackets its share of oracle "
            f"gain, for every {row_key} x {col_key} job of the sweep.")
    return f"{note}\n\n{markdown_table(header, lines)}\n"


def collect(sweep_dir: str | Path) -> Path:
    """Write ``comparison.csv`` and ``comparison.md`` into ``sweep_dir`` (and the agreement comparison, for
    jobs without ground truth); returns the Markdown file (the agreement one when no job has ground truth)."""
    sweep = Path(sweep_dir).resolve()
    if not sweep.is_dir():
        raise UserError(f"{sweep}: no such folder (collect= takes the folder of an evaluate multirun)")
    jobs = job_folders(sweep)
    agreement = collect_agreement(sweep)
    if not jobs:
        if agreement is None:
            raise UserError(f"{sweep}: no finished mestereo evaluate job in it (no */{SUMMARY} or */{AGREEMENT})")
        return agreement
    labels, shared = job_labels(jobs)
    rows = [
        {"run": label, **row}
        for job, label in zip(jobs, labels, strict=True)
        for row in read_csv(job / SUMMARY)
    ]
    write_csv(sweep / "comparison.csv", rows, ["run", *SUMMARY_COLUMNS])
    path = sweep / "comparison.md"
    table = results_markdown(comparison_rows(rows), label="label")
    path.write_text(f"{_title(sweep, jobs, labels, shared)}\n\n{table}\n")
    pivot = pivot_markdown(jobs, [read_csv(job / SUMMARY) for job in jobs])
    if pivot is not None:
        (sweep / "comparison_bad2.md").write_text(f"# bad-2 and share of oracle gain\n\n{pivot}")
    return path


def collect_agreement(sweep: Path) -> Path | None:
    """For the jobs without ground truth: ``agreement_comparison.csv`` (every job's scene rows, with a ``run``
    column) and ``agreement_comparison.md`` (per job: the mean over its scenes, and its worst scene's
    agree-2). Returns the Markdown file, or ``None`` when no job scored by agreement."""
    jobs = job_folders(sweep, AGREEMENT)
    if not jobs:
        return None
    labels, shared = job_labels(jobs)
    per_job = [read_csv(job / AGREEMENT) for job in jobs]
    write_csv(sweep / f"{AGREEMENT_COMPARISON}.csv",
              [{"run": label, **row} for label, rows in zip(labels, per_job, strict=True) for row in rows],
              ["run", *AGREEMENT_COLUMNS])
    header = ["Run", "scenes", *(f"{m.title} (mean) ↑" for m in AGREEMENT_METRICS), "worst scene", "its agree-2 ↑"]
    lines = []
    for label, rows in zip(labels, per_job, strict=True):
        if rows:
            worst = min(rows, key=lambda r: as_float(r["agree2"]))
            means = [number(sum(as_float(r[m.key]) for r in rows) / len(rows)) for m in AGREEMENT_METRICS]
            lines.append([label, str(len(rows)), *means, worst["scene"], number(as_float(worst["agree2"]))])
    table = markdown_table(header, lines)
    note = ("Mean over each run's scenes of the agreement with SGBM's left-right consistent pixels (no ground "
            "truth; agree-2: within 2 px), and the run's worst scene.")
    path = sweep / f"{AGREEMENT_COMPARISON}.md"
    path.write_text(f"{_title(sweep, jobs, labels, shared)}\n\n{note}\n\n{table}\n")
    return path


def _title(sweep: Path, jobs: Sequence[Path], labels: Sequence[str], shared: Sequence[str]) -> str:
    runs = "; ".join(f"`{job.relative_to(sweep)}`: {label}" for job, label in zip(jobs, labels, strict=True))
    title = f"# mestereo evaluate: {len(jobs)} runs compared\n\nRuns: {runs}."
    if shared:
        title += f" Shared by every run: {', '.join(shared)}."
    return title


class CollectSweep(Callback):
    """Hydra callback: at the end of a multirun, collect its jobs' summaries into one table."""

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        if config.get("collect"):
            return
        sweep = Path(config.hydra.sweep.dir)
        path = collect(sweep)
        print(f"\n{path.read_text()}\nwrote {path} and {path.with_suffix('.csv')}")
        agreement = sweep.resolve() / f"{AGREEMENT_COMPARISON}.md"
        if path != agreement and agreement.is_file():
            print(f"\n{agreement.read_text()}\nwrote {agreement} and {agreement.with_suffix('.csv')}")
