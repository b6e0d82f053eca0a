"""A sweep over scenes without ground truth (``data=oakd``): one line per job, from fake job folders written here."""

from pathlib import Path

import pytest

from mestereo.apps.sweep import collect
from mestereo.errors import UserError
from mestereo.evaluation.tables import AGREEMENT_COLUMNS, read_csv, write_csv


def _job(folder: Path, overrides: list[str], rows: list[tuple[str, float, float, float]]) -> None:
    (folder / ".hydra").mkdir(parents=True)
    (folder / ".hydra" / "overrides.yaml").write_text("".join(f"- {o}\n" for o in overrides))
    write_csv(folder / "agreement.csv", [dict(zip(AGREEMENT_COLUMNS, r, strict=True)) for r in rows],
              AGREEMENT_COLUMNS)


def test_agreement_jobs_give_their_mean_and_worst_scene(tmp_path):
    _job(tmp_path / "0", ["data=oakd", "backend=sgbm_wls"], [("desk", 0.9, 0.6, 0.95), ("stairs", 0.7, 0.4, 0.97)])
    _job(tmp_path / "1", ["data=oakd", "backend=du2cnn"], [("desk", 0.5, 0.6, 1.0), ("stairs", 0.8, 0.4, 1.0)])
    path = collect(tmp_path)
    assert path == tmp_path.resolve() / "agreement_comparison.md"
    lines = path.read_text().splitlines()
    # mean agree-2, SGBM density, fused density by hand; the worst scene is the one of lowest agree-2
    assert "| backend=sgbm_wls | 2 | 0.800 | 0.500 | 0.960 | stairs | 0.700 |" in lines
    assert "| backend=du2cnn | 2 | 0.650 | 0.500 | 1.000 | desk | 0.500 |" in lines
    assert "Shared by every run: data=oakd." in path.read_text()
    rows = read_csv(tmp_path / "agreement_comparison.csv")
    assert [(r["run"], r["scene"]) for r in rows] == [(b, s) for b in ("backend=sgbm_wls", "backend=du2cnn")
                                                      for s in ("desk", "stairs")]
    assert not (tmp_path / "comparison.md").exists()  # no job had ground truth


def test_a_sweep_without_results_names_both_files(tmp_path):
    (tmp_path / "0").mkdir()
    with pytest.raises(UserError, match=r"summary\.csv or \*/agreement\.csv"):
        collect(tmp_path)
