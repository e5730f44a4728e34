"""The ``vsps`` command run in this process, as a subprocess would run it.

``run(*args, cwd=...)`` calls :func:`vsps_toolbox.cli.main` with stdout and stderr captured
(argparse's usage errors exit 2 through ``SystemExit``, as in a process) and returns what
:func:`subprocess.run` would: ``returncode``, ``stdout``, ``stderr``. It spares each call the
interpreter's start-up and the numerical stack's imports (about 5 s); the tests that need a
real process (the installed entry point, start-up imports, signals) use one.
"""

from __future__ import annotations

import contextlib
import io
import os
from dataclasses import dataclass


@dataclass
class Completed:
    args: list
    returncode: int
    stdout: str
    stderr: str


def run(*args, cwd=None, timeout=None, **_):
    import matplotlib.pyplot as plt

    from vsps_toolbox.cli import main
    from vsps_toolbox.controllers import registry

    out, err = io.StringIO(), io.StringIO()
    here = os.getcwd()
    registry.names()
    saved = (dict(registry._REGISTRY), dict(registry._SEQUENCE))
    try:
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main([str(a) for a in args])
            except SystemExit as exc:  # argparse: --help exits 0, a usage error 2
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    finally:
        os.chdir(here)
        plt.close("all")
        registry._REGISTRY.clear()
        registry._REGISTRY.update(saved[0])
        registry._SEQUENCE.clear()
        registry._SEQUENCE.update(saved[1])
    return Completed(list(args), int(code or 0), out.getvalue(), err.getvalue())
