"""The two-way table of a sweep over fusion x condition, from fake job folders written here."""

from pathlib import Path

from mestereo.apps.sweep import collect
from mestereo.evaluation.tables import SUMMARY_COLUMNS, write_csv

GIVEN = ("method", "kind", "disp_bad2", "share_of_oracle_gain")


def _job(folder: Path, overrides: list[str], rows: list[str]) -> None:
    (folder / ".hydra").mkdir(parents=True)
    (folder / ".hydra" / "overrides.yaml").write_text("".join(f"- {o}\n" for o in overrides))
    full = [{c: "1.0" for c in SUMMARY_COLUMNS} | dict(zip(GIVEN, r.split(","), strict=True)) for r in rows]
    write_csv(folder / "summary.csv", full, SUMMARY_COLUMNS)


def test_pivot_has_a_row_per_condition_and_a_column_per_fusion(tmp_path):
    singles = ["exposure 1,exposure,0.30,", "exposure 2,exposure,0.20,"]
    _job(tmp_path / "0", ["fusion=fixed", "cond=a"], [*singles, "fused,fused,0.19,0.25", "oracle,oracle,0.16,1"])
    _job(tmp_path / "1", ["fusion=confident", "cond=a"], [*singles, "fused,fused,0.17,0.75", "oracle,oracle,0.16,1"])
    _job(tmp_path / "2", ["fusion=fixed", "cond=b"], [*singles, "fused,fused,0.25,-0.5", "oracle,oracle,0.10,1"])
    _job(tmp_path / "3", ["fusion=confident", "cond=b"], [*singles, "fused,fused,0.15,0.5", "oracle,oracle,0.10,1"])
    collect(tmp_path)
    table = (tmp_path / "comparison_bad2.md").read_text().splitlines()
    header = next(line for line in table if line.startswith("| cond"))
    assert header.split("|")[1:-1] == [" cond ", " best single ", " oracle ", " fusion=fixed ", " fusion=confident "]
    row_a = next(line for line in table if line.startswith("| a "))
    assert "0.2000" in row_a and "0.1600" in row_a and "0.1900 (+0.25)" in row_a and "0.1700 (+0.75)" in row_a
    row_b = next(line for line in table if line.startswith("| b "))
    assert "0.2500 (-0.50)" in row_b and "0.1500 (+0.50)" in row_b


def test_no_pivot_for_a_one_way_sweep(tmp_path):
    _job(tmp_path / "0", ["fusion=fixed"], ["fused,fused,0.19,0.25"])
    _job(tmp_path / "1", ["fusion=confident"], ["fused,fused,0.17,0.75"])
    collect(tmp_path)
    assert (tmp_path / "comparison.md").is_file() and not (tmp_path / "comparison_bad2.md").exists()
