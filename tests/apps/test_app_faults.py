"""Faults and bad input through the apps: one line on stderr and exit status 2, or the right result, and
no run loses its own or another run's finished work."""

from __future__ import annotations

import re
import shutil

import numpy as np
import pytest
from app_helpers import (
    assert_user_error,
    calib_text,
    finish,
    run_app,
    run_command,
    start_command,
    write_exposure_folder,
)
from skimage import io as skio

from mestereo.data.pfm import read_pfm, write_pfm
from mestereo.evaluation.tables import read_csv

FAST = ("backend=sgbm",)  # the folder and calibration cases do not depend on the matcher


@pytest.fixture
def scene(exposures, tmp_path):
    """A writable copy of the tiny calibrated capture."""
    copy = tmp_path / "scene"
    shutil.copytree(exposures, copy)
    return copy


def infer(scene, out, *extra):
    return run_app("infer", *FAST, f"data.root={scene}", f"hydra.run.dir={out}", *extra)


# --- output folders ------------------------------------------------------------------------------------

def written_folder(run) -> str:
    return re.findall(r"^wrote (.+)$", run.out, flags=re.M)[-1]


def test_two_runs_started_together_get_folders_of_their_own(exposures, tmp_path):
    runs = [start_command("infer", *FAST, f"data.root={exposures}", cwd=tmp_path) for _ in range(2)]
    done = [finish(p) for p in runs]
    assert [d.code for d in done] == [0, 0], [d.err for d in done]
    folders = [tmp_path / written_folder(d) for d in done]
    assert folders[0] != folders[1]
    for folder in folders:  # each holds one run's outputs and its own record
        assert (folder / "fused_disparity.pfm").is_file() and (folder / ".hydra" / "config.yaml").is_file()


def hydra_node(run_dir, overrides=()):
    from omegaconf import OmegaConf

    return OmegaConf.create({"hydra": {"run": {"dir": str(run_dir)}, "overrides": {"hydra": list(overrides)},
                                       "output_subdir": ".hydra"}})


def test_a_default_folder_that_exists_is_not_shared(tmp_path):
    from mestereo.apps.rundir import RunFolders

    taken = tmp_path / "outputs" / "12-00-00"
    taken.mkdir(parents=True)
    for suffix in ("-2", "-3"):
        config = hydra_node(taken)
        RunFolders().on_run_start(config, config_name="infer")
        assert config.hydra.run.dir == f"{taken}{suffix}" and (tmp_path / "outputs" / f"12-00-00{suffix}").is_dir()
    named = hydra_node(taken, [f"hydra.run.dir={taken}"])  # a folder named on the command line is used as given
    RunFolders().on_run_start(named, config_name="infer")
    assert named.hydra.run.dir == str(taken)


def test_a_rerun_into_a_folder_with_results_is_refused_and_keeps_them(scene, tmp_path):
    out = tmp_path / "o"
    assert infer(scene, out).code == 0
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file() and p.suffix != ".log"}
    again = infer(scene, out, "fusion=fixed")
    assert_user_error(again, f"{out} holds another run's results", "overwrite=true")
    after = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file() and p.suffix != ".log"}
    assert after == before  # the earlier results and its .hydra record of its config
    replaced = infer(scene, out, "fusion=fixed", "overwrite=true")
    assert replaced.code == 0, replaced.err
    assert "fusion=fixed" in (out / ".hydra" / "overrides.yaml").read_text()


def test_overwrite_removes_the_earlier_runs_results_first(scene, tmp_path):
    out = tmp_path / "o"
    assert infer(scene, out).code == 0
    (out / "stale_result.pfm").write_text("from an earlier run")
    (out / "old_frame").mkdir()
    (out / "old_frame" / "depth.pfm").write_text("x")
    replaced = infer(scene, out, "fusion=fixed", "overwrite=true")
    assert replaced.code == 0, replaced.err
    assert not (out / "stale_result.pfm").exists() and not (out / "old_frame").exists()
    assert (out / "fused_disparity.pfm").is_file() and "fusion=fixed" in (out / ".hydra" / "overrides.yaml").read_text()


def test_a_multirun_into_a_sweep_folder_with_results_is_refused_and_keeps_them(scene, tmp_path):
    sweep = tmp_path / "sweep"
    args = ("-m", *FAST, f"data.root={scene}", "fusion=fixed,confident", f"hydra.sweep.dir={sweep}")
    assert run_app("infer", *args).code == 0
    record = (sweep / "0" / ".hydra" / "config.yaml").read_text()
    before = (sweep / "0" / "fused_disparity.pfm").read_bytes()
    again = run_app("infer", *args)
    assert_user_error(again, f"{sweep / '0'} holds another run's results", "overwrite=true", "hydra.sweep.dir")
    assert (sweep / "0" / "fused_disparity.pfm").read_bytes() == before
    assert (sweep / "0" / ".hydra" / "config.yaml").read_text() == record  # the earlier record, as it was
    assert run_app("infer", *args, "overwrite=true").code == 0


def test_an_output_folder_that_cannot_be_made_is_one_line(scene, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    assert_user_error(infer(scene, blocker / "out"), blocker)
    assert_user_error(infer(scene, "/proc/mestereo_out"), "/proc/mestereo_out")


def test_a_write_that_fails_mid_run_is_one_line(scene, tmp_path):
    out = tmp_path / "o"
    (out / "fused_disparity.png").mkdir(parents=True)  # a folder where a picture should go
    assert_user_error(infer(scene, out, "overwrite=true"), out / "fused_disparity.png")


def test_evaluate_continues_in_its_own_folder_and_counts_what_is_on_disk(middlebury, tmp_path, monkeypatch):
    from mestereo.apps import evaluate

    out = tmp_path / "e"
    args = ("evaluate", *FAST, "data=middlebury2014", f"data.root={middlebury}", f"hydra.run.dir={out}")
    real = evaluate.write_scene_pictures

    def interrupted(*a, **k):  # Ctrl-C while the first scene's pictures are drawn: its rows are on disk
        raise KeyboardInterrupt

    monkeypatch.setattr(evaluate, "write_scene_pictures", interrupted)
    stopped = run_app(*args)
    assert stopped.code == 130
    assert "the 1 finished scene(s) are in scenes.csv" in stopped.out
    first = read_csv(out / "scenes.csv")
    assert {r["scene"] for r in first} == {"Alpha"}

    ran = []
    monkeypatch.setattr(evaluate, "write_scene_pictures", real)
    monkeypatch.setattr(evaluate, "run_scene", lambda *a, **k: ran.append(a[2]["name"]) or real_run(*a, **k))
    resumed = run_app(*args)
    assert resumed.code == 0, resumed.err
    assert f"continuing in {out}: 1 scene(s) already scored" in resumed.out
    assert ran == ["Beta"]
    rows = read_csv(out / "scenes.csv")
    assert [r["scene"] for r in rows].count("Alpha") == len(first) and {r["scene"] for r in rows} == {"Alpha", "Beta"}
    assert [r for r in rows if r["scene"] == "Alpha"] == first
    summary = read_csv(out / "summary.csv")
    assert {r["scenes"] for r in summary} == {"2"}


def test_sigint_during_evaluate_counts_the_scenes_on_disk_and_the_rerun_continues(middlebury, tmp_path):
    import signal
    import time

    root = tmp_path / "data"
    for k in range(6):
        shutil.copytree(middlebury / "Alpha", root / f"S{k}")
    out = tmp_path / "e"
    args = ("evaluate", *FAST, "data=middlebury2014", f"data.root={root}", f"hydra.run.dir={out}")
    child = start_command(*args)
    deadline = time.monotonic() + 120
    while not (out / "scenes.csv").is_file() or not read_csv(out / "scenes.csv"):
        assert child.poll() is None and time.monotonic() < deadline, child.stderr.read()
        time.sleep(0.05)
    child.send_signal(signal.SIGINT)
    stopped = finish(child)
    assert stopped.code == 130, stopped.err[-2000:]
    on_disk = {r["scene"] for r in read_csv(out / "scenes.csv")}
    assert f"interrupted: the {len(on_disk)} finished scene(s) are in scenes.csv" in stopped.out
    resumed = run_command(*args)
    assert resumed.code == 0, resumed.err[-2000:]
    assert f"{len(on_disk)} scene(s) already scored there are kept" in resumed.out
    rows = read_csv(out / "scenes.csv")
    assert sorted({r["scene"] for r in rows}) == [f"S{k}" for k in range(6)]
    assert len(rows) == 6 * len([r for r in rows if r["scene"] == "S0"])  # every scene once


def test_evaluate_continues_only_with_the_settings_that_wrote_its_rows(middlebury, tmp_path):
    out = tmp_path / "e"
    args = ("evaluate", *FAST, "data=middlebury2014", f"data.root={middlebury}", "evaluate.pictures=false",
            "evaluate.reference=null", f"hydra.run.dir={out}")
    assert run_app(*args, "fusion=fixed").code == 0
    rows, record = (out / "scenes.csv").read_bytes(), (out / ".hydra" / "config.yaml").read_text()
    other = run_app(*args, "fusion=confident")
    line = assert_user_error(other, f"{out} holds the results of an evaluate with other settings", "fusion",
                             "overwrite=true")
    assert "evaluate.pictures" not in line
    assert (out / "scenes.csv").read_bytes() == rows and (out / ".hydra" / "config.yaml").read_text() == record
    same = run_app(*args, "fusion=fixed", "evaluate.pictures=true")  # pictures change no row: it continues
    assert same.code == 0, same.err
    assert "already scored there are kept" in same.out
    fresh = run_app(*args, "fusion=confident", "overwrite=true")
    assert fresh.code == 0, fresh.err
    assert "continuing" not in fresh.out and "fusion=confident" in (out / "summary.md").read_text()
    assert "fusion=confident" in (out / ".hydra" / "overrides.yaml").read_text()


@pytest.mark.parametrize("entry", ["main(['interrupted'])", "run_app('interrupted', [])"])
def test_an_interrupt_raised_inside_string_code_still_exits_with_130(tmp_path, entry):
    # the interrupt leaves code compiled from a string (as a namedtuple or dataclass being built during a lazy
    # import does), which makes CPython end a `python -m` run by SIGINT unless the mark is cleared
    import subprocess
    import sys

    from app_helpers import command_environment

    (tmp_path / "interrupted_app.py").write_text(
        "def stop():\n    raise KeyboardInterrupt\n\n\ndef main():\n    eval('stop()')\n"
    )
    (tmp_path / "run_interrupted.py").write_text(
        "import sys\nfrom mestereo.apps import cli\n\n"
        "cli.APPS['interrupted'] = ('interrupted_app', 'raises KeyboardInterrupt inside eval')\n"
        f"sys.exit(cli.{entry})\n"
    )
    env = {**command_environment(), "PYTHONPATH": str(tmp_path)}
    done = subprocess.run([sys.executable, "-m", "run_interrupted"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 130, (done.returncode, done.stderr[-2000:])
    assert "mestereo interrupted: interrupted" in done.stderr


def real_run(*args, **kwargs):
    from mestereo.evaluation.scene import run_scene

    return run_scene(*args, **kwargs)


@pytest.mark.parametrize("gt", ["inf", "zero"])
def test_evaluate_skips_a_scene_without_valid_ground_truth(middlebury, tmp_path, gt):
    root = tmp_path / "data"
    shutil.copytree(middlebury, root)
    disparity = read_pfm(root / "Beta" / "disp0.pfm")
    write_pfm(root / "Beta" / "disp0.pfm", np.full_like(disparity, np.inf if gt == "inf" else 0.0))
    run = run_app("evaluate", *FAST, "data=middlebury2014", f"data.root={root}", "evaluate.pictures=false",
                  f"hydra.run.dir={tmp_path / 'out'}")
    assert run.code == 0, run.err
    assert "scene 2 (Beta) skipped: its ground truth has no valid pixel" in run.err
    summary = read_csv(tmp_path / "out" / "summary.csv")
    assert {r["scenes"] for r in summary} == {"1"}
    assert all(np.isfinite(float(r["disp_epe"])) for r in summary)


# --- the machine ----------------------------------------------------------------------------------------

@pytest.mark.parametrize(("device", "words"), [("gpu0", ["device=gpu0", "not a device name"]),
                                               ("cuda", ["device=cuda", "use device=cpu"]),
                                               ("cuda:7", ["device=cuda:7"])])
def test_a_device_this_machine_lacks_is_one_line(scene, tmp_path, device, words):
    import torch

    if device == "cuda" and torch.cuda.is_available() or device == "cuda:7" and torch.cuda.device_count() > 7:
        pytest.skip("this machine has that GPU")
    assert_user_error(infer(scene, tmp_path / "o", f"device={device}"), *words)


def test_running_out_of_memory_is_one_line_with_the_way_out(scene, tmp_path, monkeypatch):
    from mestereo.stereo.sgbm import SGBMStereo

    def exhausted(self, pair):
        raise RuntimeError("[enforce fail at alloc_cpu.cpp:117] DefaultCPUAllocator: not enough memory: "
                           "you tried to allocate 17000000000 bytes.")

    monkeypatch.setattr(SGBMStereo, "forward", exhausted)
    assert_user_error(infer(scene, tmp_path / "o"), "out of memory", "infer.tile=true")


def test_images_above_the_limit_are_refused_with_the_estimate_or_tiled(scene, tmp_path):
    limit = "infer.max_megapixels=0.01"  # the tiny scene is 185 x 125 = 0.023 Mpx
    line = assert_user_error(infer(scene, tmp_path / "o", limit), "185x125 images", "need about",
                             "infer.tile=true")
    assert "GB" in line
    # SGBM's strips hold 16 rows and 64 rows of context on each side: all 125 rows, more than the limit allows
    assert_user_error(infer(scene, tmp_path / "small", limit, "infer.tile=true"),
                      "infer.max_megapixels=0.01 is below the smallest window", "at least 0.0231")
    # twice as tall (the rows stay rectified): 185 x 250 px, strips of 34 rows in windows of 162 rows
    tall = tmp_path / "tall"
    for view in ("left", "right"):
        (tall / view).mkdir(parents=True)
        for path in sorted((scene / view).iterdir()):
            image = skio.imread(path)
            skio.imsave(tall / view / path.name, np.concatenate([image, image]), check_contrast=False)
    (tall / "calib.txt").write_text(calib_text(185, 250))
    scene, limit = tall, "infer.max_megapixels=0.03"
    whole = infer(scene, tmp_path / "whole")
    tiled = infer(scene, tmp_path / "tiled", limit, "infer.tile=true")
    assert whole.code == tiled.code == 0, tiled.err
    a, b = read_pfm(tmp_path / "whole" / "fused_disparity.pfm"), read_pfm(tmp_path / "tiled" / "fused_disparity.pfm")
    both = np.isfinite(a) & np.isfinite(b)
    assert both.mean() > 0.95
    # SGBM in 16-row strips with 64 rows of context, then the fusion: within a pixel of the whole map
    assert (np.abs(a[both] - b[both]) <= 1).mean() > 0.98


# --- config values --------------------------------------------------------------------------------------

def test_a_fusion_value_that_is_not_a_number_names_the_key(tmp_path):
    assert_user_error(run_app("evaluate", *FAST, "fusion.sigma=abc", f"hydra.run.dir={tmp_path}"),
                      "fusion.sigma must be a real number", "'abc'")
    assert_user_error(run_app("evaluate", *FAST, "fusion=confident", "fusion.contrast=nan",
                              f"hydra.run.dir={tmp_path}"),
                      "fusion.contrast must be finite")


def test_an_exposure_value_that_is_not_a_number_names_its_key(tmp_path):
    assert_user_error(run_app("evaluate", *FAST, "data.dataset.exposure.evs=abc", f"hydra.run.dir={tmp_path}"),
                      "data.dataset.exposure.evs must be a sequence", "'abc'")
    assert_user_error(run_app("evaluate", *FAST, "data.dataset.exposure.stops=abc", f"hydra.run.dir={tmp_path}"),
                      "data.dataset.exposure.stops must be a number")


def test_one_image_given_as_a_string_is_one_line(scene, tmp_path):
    image = sorted((scene / "left").iterdir())[0]
    run = run_app("infer", *FAST, "data.root=null", f"data.dataset.left={image}", f"data.dataset.right=[{image}]",
                  f"hydra.run.dir={tmp_path / 'o'}")
    assert_user_error(run, "left must be a list of image files", f"left=[{image}]")


def test_an_unquoted_non_ascii_path_says_to_quote_it(tmp_path):
    line = assert_user_error(run_app("infer", *FAST, "data.root=/tmp/caméra", f"hydra.run.dir={tmp_path}"), "quote")
    assert "data.root=" in line


def test_images_too_small_for_the_method_are_refused_with_the_minimum(tmp_path):
    for view in ("left", "right"):
        (tmp_path / "narrow" / view).mkdir(parents=True)
        skio.imsave(tmp_path / "narrow" / view / "0.png", np.full((48, 3, 3), 128, np.uint8), check_contrast=False)
    assert_user_error(infer(tmp_path / "narrow", tmp_path / "o"), "3x48 px", "at least 16x16")


# --- calibration ----------------------------------------------------------------------------------------

def with_calib(scene, old: str, new: str):
    calib = scene / "calib.txt"
    text = calib.read_text()
    assert old in text
    calib.write_text(text.replace(old, new))
    return calib


@pytest.mark.parametrize(("field", "value", "words"), [
    ("baseline", "-193.001", ["baseline must be positive"]),
    ("baseline", "0", ["baseline must be positive"]),
    ("baseline", "nan", ["baseline must be finite"]),
    ("baseline", "inf", ["baseline must be finite"]),
    ("doffs", "nan", ["doffs must be finite"]),
    ("doffs", "-1000", ["doffs=-1000.0 makes d + doffs <= 0"]),
])
def test_a_calibration_that_gives_no_depth_is_one_line(scene, tmp_path, field, value, words):
    line = next(x for x in (scene / "calib.txt").read_text().splitlines() if x.startswith(f"{field}="))
    calib = with_calib(scene, line, f"{field}={value}")
    if field == "doffs" and value == "-1000":
        calib.write_text("\n".join(x for x in calib.read_text().splitlines() if not x.startswith("ndisp")))
        words = [*words, "scene scene: calibration"]  # found once the disparities are known
    else:
        words = [*words, calib]
    assert_user_error(infer(scene, tmp_path / "o"), *words)
    assert not (tmp_path / "o" / "depth.pfm").exists()


@pytest.mark.parametrize("focal", ["-248.7", "0"])
def test_a_focal_length_that_is_not_positive_is_one_line(scene, tmp_path, focal):
    calib = scene / "calib.txt"
    text = calib.read_text()
    f = text.split("cam0=[")[1].split()[0]
    calib.write_text(text.replace(f"cam0=[{f} ", f"cam0=[{focal} "))
    assert_user_error(infer(scene, tmp_path / "o"), calib, "focal must be positive")


def test_a_calibration_of_the_full_size_images_is_scaled_to_them(scene, tmp_path):
    from mestereo.data.calib import parse_calib

    width, height = 185, 125
    small = parse_calib(calib_text(width, height))
    (scene / "calib.txt").write_text(  # the same camera, calibrated at twice the size of these images
        f"focal={2 * small['focal']}\ndoffs={2 * small['doffs']}\nbaseline={small['baseline']}\n"
        f"width={2 * width}\nheight={2 * height}\n")
    run = infer(scene, tmp_path / "o")
    assert run.code == 0, run.err
    note = f"calibrated for {2 * width}x{2 * height} images, scaled by 0.5 to the {width}x{height} images"
    assert note in run.out + run.err
    disparity, depth = read_pfm(tmp_path / "o" / "fused_disparity.pfm"), read_pfm(tmp_path / "o" / "depth.pfm")
    known = np.isfinite(disparity) & (disparity > 0)
    expected = small["baseline"] * small["focal"] / (disparity[known] + small["doffs"])
    np.testing.assert_allclose(depth[known], expected, rtol=1e-5)


def test_a_calibration_of_cropped_images_is_refused(scene, tmp_path):
    calib = with_calib(scene, "width=185", "width=300")
    assert_user_error(infer(scene, tmp_path / "o"), calib, "another aspect ratio")


# --- the console script, for real ------------------------------------------------------------------------

def test_the_console_script_reports_a_bad_calibration_in_one_line(scene, tmp_path):
    calib = with_calib(scene, "baseline=193.001", "baseline=-1")
    run = run_command("infer", *FAST, f"data.root={scene}", f"hydra.run.dir={tmp_path / 'o'}")
    assert_user_error(run, calib, "baseline must be positive")


def test_write_exposure_folder_without_calibration_still_runs(tmp_path):
    scene = write_exposure_folder(tmp_path / "plain", calib=False)
    run = infer(scene, tmp_path / "o")
    assert run.code == 0 and "no calibration" in run.out
