"""The ``mestereo`` command: ``mestereo <app> [hydra overrides...]`` runs one of the Hydra apps.

Each app is a module with a Hydra ``main()``; :data:`APPS` maps its name to the module, so adding an
app is one line. User errors (see :mod:`mestereo.apps.errors`) and configuration errors (an unknown
override, a missing config option) are printed as one line on stderr with exit status 2; a bug keeps
its full traceback. Hydra's flags (``-m``, ...) may come anywhere among the overrides.

Example:
    mestereo demo
    mestereo evaluate -m fusion=fixed,contrast_only,exposure_only,no_pyramid
    mestereo infer data.root=my_scene
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
from collections.abc import Sequence

from mestereo.apps.errors import USER_ERROR_STATUS, error_message, report

# app name -> (module with a Hydra ``main()``, what it does)
APPS: dict[str, tuple[str, str]] = {
    "demo": ("mestereo.apps.demo", "the method on the embedded sample: pictures and a table"),
    "evaluate": ("mestereo.apps.evaluate", "every scene, exposure and fused result vs ground truth"),
    "infer": ("mestereo.apps.infer", "your own images -> fused disparity, depth, point cloud"),
    "train": ("mestereo.apps.train", "train MEStereo-Du2CNN; resume, DDP (torchrun), multirun ablations"),
    "fit_fusion": ("mestereo.apps.fit_fusion", "fit a confidence-aware fusion preset on procedural scenes"),
}

# flags of Hydra's command line that take no value: accepted anywhere, moved in front of the overrides
HYDRA_FLAGS = ("-m", "--multirun", "-h", "--help", "--hydra-help", "--resolve")


def usage() -> str:
    width = max(len(name) for name in APPS)
    lines = [
        "usage: mestereo <app> [hydra overrides...]   (mestereo <app> --help for the app's options)",
        "",
        "apps:",
        *(f"  {name:<{width}}  {about}" for name, (_, about) in APPS.items()),
    ]
    return "\n".join(lines)


def run_app(name: str, args: Sequence[str]) -> int:
    """Run app ``name`` with Hydra command-line ``args``; returns the exit status."""
    prog = f"mestereo {name}"
    module = importlib.import_module(APPS[name][0])
    flags = [a for a in args if a in HYDRA_FLAGS]
    saved_argv, saved_full_error = sys.argv, os.environ.get("HYDRA_FULL_ERROR")
    sys.argv = [prog, *flags, *(a for a in args if a not in HYDRA_FLAGS)]
    # Let Hydra's own errors (an unknown override, a missing config option) reach us instead of being
    # printed with a traceback, so that they come out as one line; the apps report theirs themselves.
    os.environ["HYDRA_FULL_ERROR"] = "1"
    try:
        module.main()
    except SystemExit as done:
        return done.code if isinstance(done.code, int) else (0 if done.code is None else 1)
    except KeyboardInterrupt:
        sys.stderr.write(f"{prog}: interrupted\n")
        forget_unhandled_interrupt()
        return 130
    except Exception as error:
        message = error_message(error)
        if message is None:
            raise
        return report(prog, message)
    finally:
        sys.argv = saved_argv
        if saved_full_error is None:
            os.environ.pop("HYDRA_FULL_ERROR", None)
        else:
            os.environ["HYDRA_FULL_ERROR"] = saved_full_error
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``mestereo`` console script."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args:
        sys.stderr.write(usage() + "\n")
        return USER_ERROR_STATUS
    if args[0] in ("-h", "--help"):
        print(usage())
        return 0
    name, rest = args[0], args[1:]
    if name not in APPS:
        return report("mestereo", f"unknown app {name!r} (choose from {', '.join(APPS)})")
    status = run_app(name, rest)
    if status == 130:
        # interrupted, and the app has said what it kept: a second Ctrl-C while the process winds down
        # must not turn the clean exit into a death by signal
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    return status


def forget_unhandled_interrupt() -> None:
    """Clear CPython's record that a KeyboardInterrupt went unhandled, which the caught one can leave set.

    A KeyboardInterrupt that leaves code compiled from a string (``eval``/``exec`` of source: ``namedtuple``,
    ``dataclass`` and ``typing`` build functions that way, also during a lazy import) marks the interpreter
    as interrupted even when it is caught further out; ``python -m`` then ends the process by SIGINT once
    it has exited with 130. Running any such code clears the mark again.
    """
    exec("pass")


if __name__ == "__main__":
    sys.exit(main())
