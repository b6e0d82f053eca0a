"""mestereo fit_fusion refuses bad settings in one line, and before it matches a scene: every test here fails
at once if a scene is matched."""

import pytest
from app_helpers import assert_user_error, run_app

from mestereo.apps import fit_fusion

TINY = ["fit.scenes=1", "fit.validation=1", "fit.steps=1", "fit.height=48", "fit.width=64", "fit.exposures=[3]"]
TINY_LEARNED = ["fusion=learned", "learned.scenes=1", "learned.validation=1", "learned.steps=1", "learned.batch=1",
                "learned.crop=null", "fit.height=48", "fit.width=64", "learned.exposures=[2]"]


@pytest.fixture(autouse=True)
def no_matching(monkeypatch):
    """Matching a scene fails the test: a bad setting must be refused before that work."""

    def refuse(*args, **kwargs):
        raise AssertionError("fit_fusion matched scenes before it checked its settings")

    monkeypatch.setattr(fit_fusion, "make_samples", refuse)


@pytest.mark.parametrize(("overrides", "words"), [
    (["fit.levels=[]"], ["fit.levels", "non-empty"]),
    (["fit.levels=[0]"], ["fit.levels", "[0]"]),
    (["fit.levels=[null]", "fit.methods=[median]"], ["fit.methods", "levels=1", "fit.levels=[None]"]),
    (["fit.methods=[foo]"], ["fit.methods", "'foo'", "pyramid"]),
    (["fit.methods=[]"], ["fit.methods", "non-empty"]),
    (["fit.validation=0"], ["fit.validation must be an integer >= 1, got 0"]),
    (["fit.scenes=0"], ["fit.scenes must be an integer >= 1, got 0"]),
    (["fit.lr=-1"], ["fit.lr must be a number > 0, got -1"]),
    (["fit.steps=abc"], ["fit.steps must be an integer >= 0, got 'abc'"]),
    (["fit.steps=-1"], ["fit.steps must be an integer >= 0, got -1"]),
    (["fit.temperature=0"], ["fit.temperature", "got 0"]),
    (["fit.threshold=abc"], ["fit.threshold", "'abc'"]),
    (["fit.height=0"], ["fit.height", "got 0"]),
    (["fit.exposures=[1]"], ["fit.exposures", ">= 2", "[1]"]),
    (["fit.exposures=[]"], ["fit.exposures", "non-empty"]),
    (["fit.lightings=[foo]"], ["fit.lightings", "ramp", "['foo']"]),
    (["fit.responses=[linear]"], ["fit.responses", "srgb", "['linear']"]),
    (["fit.ev_spacings=[0]"], ["fit.ev_spacings", "[0]"]),
    (["fit.lighting_stops=[5]"], ["fit.lighting_stops", "[5]"]),
    (["+fit.init.foo=1"], ["fit.init", "foo"]),
])
def test_fit_fusion_refuses_a_bad_fit_setting_before_matching(tmp_path, overrides, words):
    assert_user_error(run_app("fit_fusion", *TINY, *overrides, f"hydra.run.dir={tmp_path}"), *words)


@pytest.mark.parametrize(("overrides", "words"), [
    (["learned.objectives=[foo]"], ["learned.objectives", "mixture", "['foo']"]),
    (["learned.objectives=[]"], ["learned.objectives", "non-empty"]),
    (["learned.methods=[pyramid]"], ["learned.methods", "'pyramid'", "median"]),
    (["learned.batch=0"], ["learned.batch must be an integer >= 1, got 0"]),
    (["learned.steps=-1"], ["learned.steps must be an integer >= 0, got -1"]),
    (["learned.validation=0"], ["learned.validation", "got 0"]),
    (["learned.lr=abc"], ["learned.lr", "'abc'"]),
    (["learned.crop=[32]"], ["learned.crop", "[32]"]),
    (["learned.epe_weight=-1"], ["learned.epe_weight", "got -1"]),
    (["learned.residual_steps=-2"], ["learned.residual_steps", "got -2"]),
    (["learned.exposures=[1]"], ["learned.exposures", ">= 2"]),
    (["learned.name=a/b"], ["learned.name", "'a/b'"]),
    (["fusion.sigma=-1"], ["fusion.sigma must be positive", "-1"]),
    (["+fusion.foo=1"], ["fusion:", "foo"]),
])
def test_fit_fusion_refuses_a_bad_learned_setting_before_matching(tmp_path, overrides, words):
    assert_user_error(run_app("fit_fusion", *TINY_LEARNED, *overrides, f"hydra.run.dir={tmp_path}"), *words)


def test_fit_fusion_refuses_missing_learned_init_before_matching(tmp_path):
    missing = tmp_path / "none.safetensors"
    run = run_app("fit_fusion", *TINY_LEARNED, f"learned.init={missing}", f"hydra.run.dir={tmp_path / 'run'}")
    assert_user_error(run, "learned.init", "none.safetensors")
    unknown = run_app("fit_fusion", *TINY_LEARNED, "learned.init=no_such_weights", f"hydra.run.dir={tmp_path / 'r'}")
    assert_user_error(unknown, "learned.init=no_such_weights", "no_such_weights.safetensors")


@pytest.mark.parametrize("key", ["fit.preset_path", "learned.weights_path"])
def test_fit_fusion_refuses_an_output_in_a_missing_folder_before_matching(tmp_path, key):
    target = tmp_path / "missing" / "out.yaml"
    run = run_app("fit_fusion", *TINY_LEARNED, f"{key}={target}", f"hydra.run.dir={tmp_path / 'run'}")
    assert_user_error(run, f"{key}={target}", str(tmp_path / "missing"))


def test_fit_fusion_refuses_an_occupied_run_folder_before_matching(tmp_path):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "confident.yaml").write_text("from an earlier run\n")
    run = run_app("fit_fusion", *TINY, f"hydra.run.dir={run_dir}")
    assert_user_error(run, f"{run_dir} holds another run's results", "overwrite=true")
    assert (run_dir / "confident.yaml").read_text() == "from an earlier run\n"
