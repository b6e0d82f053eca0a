"""Each app's primary config holds only the groups the app reads (conf/docs: docs/training.md)."""

from __future__ import annotations

import pytest

from mestereo.config import compose

METHOD = {"seed", "device", "overwrite", "backend", "fusion", "image_fusion", "data", "pipeline", "adapt"}
GROUPS = {
    "demo": METHOD | {"demo"},
    "evaluate": METHOD | {"evaluate", "collect"},
    "infer": METHOD | {"infer", "hdr"},
    "fit_fusion": METHOD | {"fit", "learned"},
    "train_app": {"seed", "device", "overwrite", "model", "fusion", "image_fusion", "data", "train"},
}


@pytest.mark.parametrize("app", sorted(GROUPS))
def test_an_app_config_holds_what_the_app_reads(app):
    assert set(compose(config_name=app)) == GROUPS[app]


def test_the_library_config_holds_every_group():
    assert set(compose()) == set().union(*GROUPS.values()) - {"demo", "evaluate", "collect", "infer", "hdr", "fit",
                                                              "learned"}
