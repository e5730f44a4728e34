"""Every code block of the documentation and every example in the docstrings runs in the suite.

Collected by Sybil (https://sybil.readthedocs.io):

* ``docs/*.md``: each ```` ```python ```` block (a script, or a doctest when it starts with
  ``>>>``), in order, in one namespace per page, in a fresh working directory; each
  ```` ```bash ```` block's ``vsps ...`` commands run in-process and must exit 0 (``pip``
  lines are what the suite's own set-up did). A page can prepare files with an
  ``% invisible-code-block: python`` comment (not rendered) and leave a block out with
  ``% skip: next`` (and says why next to it).
* ``vsps_toolbox/**/*.py``: the ``Examples`` sections of the docstrings, as doctests.
"""

from __future__ import annotations

import contextlib
import doctest
import io
import os
import shlex
import tempfile

import matplotlib
import pytest

matplotlib.use("Agg")

from sybil import Sybil  # noqa: E402
from sybil.parsers.myst import CodeBlockParser, PythonCodeBlockParser, SkipParser  # noqa: E402
from sybil.parsers.rest import DocTestParser  # noqa: E402

FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def _enter_tmp(namespace):
    from vsps_toolbox.controllers import registry

    # a page may register a controller of its own: the registry is restored after it (loaded
    # first: the toolbox's own entries are part of what is restored)
    registry.names()
    namespace["_registry"] = (dict(registry._REGISTRY), dict(registry._SEQUENCE))
    namespace.setdefault("__name__", "__main__")  # a page's script runs as a user's script would
    namespace["_cwd"] = os.getcwd()
    namespace["_tmp"] = tempfile.TemporaryDirectory(prefix="vsps-docs-")
    os.chdir(namespace["_tmp"].name)


def _leave_tmp(namespace):
    import matplotlib.pyplot as plt

    from vsps_toolbox.controllers import registry

    saved, seq = namespace["_registry"]
    registry._REGISTRY.clear()
    registry._REGISTRY.update(saved)
    registry._SEQUENCE.clear()
    registry._SEQUENCE.update(seq)
    plt.close("all")
    os.chdir(namespace["_cwd"])
    namespace["_tmp"].cleanup()


def _run_shell(example) -> str | None:
    """Run the ``vsps`` commands of a bash block in-process; a failure message or ``None``."""
    from vsps_toolbox.cli import main

    for line in example.parsed.splitlines():
        line = line.split(" #")[0].strip()
        for command in filter(None, (c.strip() for c in line.split("&&"))):
            words = shlex.split(command)
            if words[0] in ("pip", "python3", ".", "source", "cd") or words[:2] == ["python", "-m"]:
                continue  # set-up the suite has done (installation, the venv, the test run)
            if words[0] != "vsps":
                return f"a bash block runs {words[0]!r}: only vsps commands are run by the suite"
            out = io.StringIO()
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
                try:
                    status = main(words[1:])
                except SystemExit as exc:  # --help exits through argparse
                    status = exc.code or 0
            if status != 0:
                return f"{command!r} exited {status}:\n{out.getvalue()}"
    return None


_markdown = Sybil(
    parsers=[PythonCodeBlockParser(doctest_optionflags=FLAGS),
             CodeBlockParser(language="bash", evaluator=_run_shell), SkipParser()],
    patterns=["*.md"], path="docs", setup=_enter_tmp, teardown=_leave_tmp, name="docs")

_docstrings = Sybil(
    parsers=[DocTestParser(optionflags=FLAGS), SkipParser()],
    patterns=["*.py"], excludes=["cli/*.py"], path="vsps_toolbox", setup=_enter_tmp,
    teardown=_leave_tmp, name="docstrings")

pytest_collect_file = (_markdown + _docstrings).pytest()

#: A page whose blocks run for minutes (the main job on a unit of the reader's) says so with
#: this comment line; its blocks are then marked slow (run by ``pytest -m slow``, in CI).
SLOW_PAGE = "% test: slow"


@pytest.hookimpl(tryfirst=True)  # before -m selects on the markers
def pytest_collection_modifyitems(config, items):
    pages: dict[str, bool] = {}
    for item in items:
        path = str(getattr(item, "path", ""))
        if path.endswith(".md"):
            if path not in pages:
                with open(path, encoding="utf-8") as fh:
                    pages[path] = any(line.startswith(SLOW_PAGE) for line in fh)
            if pages[path]:
                item.add_marker(pytest.mark.slow)


def pytest_configure(config):
    """One study-result cache for the session (``VSPS_STUDY_CACHE``, inherited by the xdist
    workers and the subprocesses): the stock case study that the docs build, the docs pages,
    the CLI tests and the case study's tests all run is computed once. Not under mutmut (its
    mutants share the sources' hash) and not when the variable is already set (then yours)."""
    if (hasattr(config, "workerinput") or "VSPS_STUDY_CACHE" in os.environ
            or "MUTANT_UNDER_TEST" in os.environ):
        return
    config._vsps_cache = tempfile.TemporaryDirectory(prefix="vsps-study-cache-",
                                                    ignore_cleanup_errors=True)
    os.environ["VSPS_STUDY_CACHE"] = config._vsps_cache.name


def pytest_unconfigure(config):
    tmp = getattr(config, "_vsps_cache", None)
    if tmp is not None:
        os.environ.pop("VSPS_STUDY_CACHE", None)
        tmp.cleanup()
