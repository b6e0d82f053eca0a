"""The apps run, with no overrides, the pipeline that the README's learned-backend table says is most accurate."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from mestereo.config import compose

README = Path(__file__).resolve().parent.parent / "README.md"
APPS = ("demo", "evaluate", "infer")


def readme_table() -> dict[str, float]:
    """``{"<overrides>": mean bad-3}`` from the table between the README's ``default-table`` markers."""
    text = README.read_text()
    match = re.search(r"<!-- default-table -->(.*?)<!-- /default-table -->", text, re.S)
    assert match, "the README has no default-table block"
    rows = {}
    for line in match.group(1).splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        found = re.fullmatch(r"\**`((?:\S+=\S+ ?)+)`\**", cells[0]) if cells else None
        if found:
            rows[found.group(1)] = float(cells[1].strip("*"))
    assert len(rows) >= 4, rows
    return rows


@pytest.mark.parametrize("app", APPS)
def test_the_apps_default_is_the_readmes_most_accurate_pipeline(app):
    rows = readme_table()
    best = min(rows, key=rows.get)
    default = OmegaConf.to_container(compose(config_name=app).pipeline, resolve=True)
    assert default == OmegaConf.to_container(compose(best.split()).pipeline, resolve=True), (app, best)
