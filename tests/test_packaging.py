"""A non-editable install must ship the Hydra configs and find them without the source tree."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_non_editable_install_finds_the_configs(tmp_path):
    target = tmp_path / "site"
    build = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
         "--target", str(target), str(ROOT)],
        capture_output=True, text=True, cwd=tmp_path,
    )
    assert build.returncode == 0, build.stderr[-2000:]
    assert (target / "mestereo" / "conf" / "config.yaml").is_file()
    assert (target / "mestereo" / "conf" / "fusion" / "learnable.yaml").is_file()
    probe = (
        "import mestereo.config as c, pathlib;"
        "d = c.config_dir(); print(d);"
        "cfg = c.compose(['fusion=learnable']); print(cfg.fusion.learnable)"
    )
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(target)
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    conf_dir, learnable = out.stdout.split()
    assert Path(conf_dir).resolve() == (target / "mestereo" / "conf").resolve()
    assert learnable == "True"
    # every module of the source tree is in the installed copy (a folder without __init__.py would be left out)
    names = sorted(".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
                   for p in (ROOT / "mestereo").rglob("*.py"))
    probe = (f"import importlib; [importlib.import_module(n) for n in {names!r}]; "
             "import mestereo; print(mestereo.__file__)")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    assert Path(out.stdout.strip()).resolve().is_relative_to(target.resolve())
