"""Bad input gives one line on stderr naming the file (or override) and the problem, and exit status 2."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from app_helpers import assert_user_error, run_app, write_exposure_folder
from skimage import io as skio


def one_line(run, *words):
    line = assert_user_error(run, *words)
    assert len(run.err_lines) == 1, run.err
    return line


@pytest.fixture
def scene(exposures, tmp_path):
    """A writable copy of the tiny capture."""
    copy = tmp_path / "scene"
    for path in exposures.rglob("*"):
        if path.is_file():
            target = copy / path.relative_to(exposures)
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(path.read_bytes())
    return copy


def test_missing_folder(tmp_path):
    line = one_line(run_app("infer", f"data.root={tmp_path / 'nowhere'}", f"hydra.run.dir={tmp_path / 'out'}"),
                    tmp_path / "nowhere", "missing folder")
    assert line.startswith("mestereo infer: error: ")


def test_no_folder_given(tmp_path):
    one_line(run_app("infer", f"hydra.run.dir={tmp_path / 'out'}"), "data.root=<folder>")


def test_empty_folder(tmp_path):
    (tmp_path / "empty" / "left").mkdir(parents=True)
    (tmp_path / "empty" / "right").mkdir()
    one_line(run_app("infer", f"data.root={tmp_path / 'empty'}", f"hydra.run.dir={tmp_path / 'out'}"),
             tmp_path / "empty" / "left", "empty folder")


def test_unreadable_image(scene, tmp_path):
    broken = sorted((scene / "right").iterdir())[1]
    broken.write_bytes(b"\x89PNG\r\n\x1a\n not really")
    one_line(run_app("infer", f"data.root={scene}", f"hydra.run.dir={tmp_path / 'out'}"), broken, "unreadable image")


def test_sizes_that_differ(scene, tmp_path):
    odd = sorted((scene / "left").iterdir())[2]
    skio.imsave(odd, np.zeros((40, 60, 3), np.uint8), check_contrast=False)
    one_line(run_app("infer", f"data.root={scene}", f"hydra.run.dir={tmp_path / 'out'}"), odd, "differs")


def test_calib_without_the_needed_fields(scene, tmp_path):
    calib = scene / "calib.txt"
    lines = calib.read_text().splitlines()
    calib.write_text("\n".join(line for line in lines if not line.startswith("baseline")))
    one_line(run_app("infer", f"data.root={scene}", f"hydra.run.dir={tmp_path / 'out'}"), calib, "baseline")


def test_unequal_numbers_of_left_and_right_images(scene, tmp_path):
    sorted((scene / "right").iterdir())[0].unlink()
    one_line(run_app("infer", f"data.root={scene}", f"hydra.run.dir={tmp_path / 'out'}"), "3 left images but 2 right")


def test_evaluate_without_reference_needs_ground_truth(tmp_path):
    # without ground truth a scene is scored by agreement with the reference; with none, nothing can score it
    scene = write_exposure_folder(tmp_path / "plain", evs=(0.0,), calib=False)
    run = run_app("evaluate", "data=folder", f"data.root={scene}", "evaluate.reference=null",
                  f"hydra.run.dir={tmp_path / 'out'}")
    assert_user_error(run, "no ground-truth disparity")


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["evaluate", "colour=red"], ["Could not override 'colour'", "+colour=red"]),
        (["evaluate", "fusion=nonsense"], ["fusion/nonsense", "no_pyramid"]),
        (["evaluate", "data=middlebury2014"], ["data=middlebury2014 needs data.root"]),
        (["evaluate", "fusion.sigma=-1"], ["sigma must be positive"]),
        (["evaluate", "evaluate.limit=0"], ["evaluate.limit=0"]),
        (["demo", "demo.scene=3"], ["demo.scene=3", "scenes 0..0"]),
        # an override the app does not read is an error, not a no-op
        (["demo", "train.lr=1"], ["Could not override 'train.lr'"]),
        (["evaluate", "model=du2cnn_sharp"], ["model"]),
        (["train", "backend=sgbm"], ["backend"]),
    ],
)
def test_bad_overrides(args, words, tmp_path):
    one_line(run_app(*args, f"hydra.run.dir={tmp_path / 'out'}"), *words)


def test_collect_from_a_folder_without_jobs(tmp_path):
    run = run_app("evaluate", f"collect={tmp_path}", f"hydra.run.dir={tmp_path / 'out'}")
    one_line(run, tmp_path, "no finished")


def test_the_console_script_exits_nonzero_with_one_line(tmp_path):
    script = Path(sys.executable).with_name("mestereo")
    args = [str(script), "infer", f"data.root={tmp_path / 'nowhere'}", f"hydra.run.dir={tmp_path}"]
    done = subprocess.run(args, capture_output=True, text=True)
    assert done.returncode == 2
    expected = f"mestereo infer: error: data=folder: {tmp_path / 'nowhere'}: missing folder"
    assert done.stderr.strip().splitlines() == [expected]


@pytest.mark.parametrize(("app", "override", "words"), [
    ("evaluate", "seed=abc", ("seed='abc'", "an integer")),
    ("evaluate", "evaluate.limit=abc", ("evaluate.limit='abc'", ">= 1, or null")),
    ("evaluate", "evaluate.pictures=maybe", ("evaluate.pictures='maybe'", "true or false")),
    ("infer", "infer.ply_hdr_colors=maybe", ("infer.ply_hdr_colors='maybe'", "true or false")),
    ("infer", "infer.max_megapixels=0", ("infer.max_megapixels=0", "a number > 0, or null")),
])
def test_a_setting_of_the_wrong_kind_is_one_line(scene, tmp_path, app, override, words):
    one_line(run_app(app, f"data.root={scene}", "data=folder", override, f"hydra.run.dir={tmp_path / 'out'}"),
             *words)


def test_overwrite_that_is_not_true_or_false_removes_nothing(scene, tmp_path):
    out = tmp_path / "out"
    assert run_app("infer", f"data.root={scene}", "backend=sgbm", f"hydra.run.dir={out}").code == 0
    before = sorted(p.name for p in out.iterdir())
    one_line(run_app("infer", f"data.root={scene}", "backend=sgbm", "overwrite=maybe", f"hydra.run.dir={out}"),
             "overwrite='maybe'", "true or false")
    assert sorted(p.name for p in out.iterdir()) == before and (out / "fused_disparity.pfm").is_file()
