import importlib
import subprocess
import sys
from pathlib import Path

import pytest
from app_helpers import assert_user_error, run_app

from mestereo.apps import cli


def test_help_lists_every_app_via_the_console_script():
    script = Path(sys.executable).with_name("mestereo")  # installed with the package (pyproject's scripts)
    done = subprocess.run([str(script), "--help"], capture_output=True, text=True)
    assert done.returncode == 0
    for name in ("demo", "evaluate", "infer"):
        assert f"  {name} " in done.stdout


def test_every_registered_app_has_a_hydra_main():
    for name, (module, about) in cli.APPS.items():
        assert callable(importlib.import_module(module).main), name
        assert about


def test_no_app_prints_usage_and_fails():
    run = run_app()
    assert run.code == 2
    assert "usage: mestereo <app>" in run.err


@pytest.mark.parametrize("args", [["trian"], ["--bogus"]])
def test_unknown_app_is_one_line(args):
    run = run_app(*args)
    assert_user_error(run, f"unknown app {args[0]!r} (choose from {', '.join(cli.APPS)})")
    assert run.err_lines == [f"mestereo: error: unknown app {args[0]!r} (choose from {', '.join(cli.APPS)})"]


def test_app_help_is_hydras_and_exits_zero():
    run = run_app("evaluate", "--help")
    assert run.code == 0
    assert "evaluate" in run.out and "Powered by Hydra" in run.out
