"""Fixtures of the app tests: tiny data sets written in their on-disk formats."""

from __future__ import annotations

from pathlib import Path

import pytest
from app_helpers import write_exposure_folder, write_middlebury_scene


@pytest.fixture(scope="session")
def middlebury(tmp_path_factory) -> Path:
    """Two tiny Middlebury 2014 scenes (the second a crop of the first)."""
    root = tmp_path_factory.mktemp("middlebury2014")
    write_middlebury_scene(root / "Alpha")
    write_middlebury_scene(root / "Beta", crop_x=24, crop_y=8)
    return root


@pytest.fixture(scope="session")
def exposures(tmp_path_factory) -> Path:
    """A tiny calibrated scene of three exposures in the StereoFolder layout."""
    return write_exposure_folder(tmp_path_factory.mktemp("capture") / "garage")
