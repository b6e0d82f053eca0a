"""A missing optional dependency is a user's environment fault: one line naming the extra, found through
Hydra's wrapping, and no traceback."""

import subprocess
import sys

from mestereo.apps.errors import error_message


def test_an_import_error_with_its_install_line_is_one_line_even_when_wrapped():
    from hydra.errors import InstantiationException

    try:
        try:
            raise ImportError('SGBMStereo needs OpenCV; install the cv extra: pip install "mestereo[cv]"')
        except ImportError as missing:
            raise InstantiationException("Error in call to target 'SGBMStereo'") from missing
    except InstantiationException as wrapped:
        assert error_message(wrapped) == 'SGBMStereo needs OpenCV; install the cv extra: pip install "mestereo[cv]"'
    assert "pip install" not in str(error_message(ImportError("No module named 'yaml'")))  # not ours: no hint


def test_evaluate_without_opencv_says_what_to_install(tmp_path):
    code = ("import sys; sys.modules['cv2'] = None; from mestereo.apps.cli import main; "
            f"sys.exit(main(['evaluate', 'backend=sgbm', 'hydra.run.dir={tmp_path / 'out'}']))")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert run.returncode == 2, run.stderr[-2000:]
    errors = [line for line in run.stderr.splitlines() if "error:" in line]  # the rest is the progress bar
    assert len(errors) == 1 and 'pip install "mestereo[cv]"' in errors[0] and "Traceback" not in run.stderr
