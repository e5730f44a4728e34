"""A content-addressed cache of study results: the same task, by the same toolbox code,
computed once.

A task's cache key is the SHA-256 of its pickled function and arguments (functions by
reference, arguments by value: the case, the settings, the duration), the toolbox's version
and a hash of its source files, so a change of any argument or of the toolbox's code is a miss,
never a stale hit. (A function from outside the toolbox is keyed by its module and name
only: clear the cache when you change it.) Each result is written atomically as a pickle; a
study run by several processes at once (a test session's workers, two terminals) computes
each result once: the others wait for it on a file lock.

Where it is used: :func:`vsps_toolbox.studies.runner.run` reads and fills a cache when given
one, or when the environment variable ``VSPS_STUDY_CACHE`` names a folder. The test suite
sets it for its session, so the stock case study that the docs build, the docs pages, the
command-line tests and the case study's own tests all use is computed once.

Layout::

    <sha256>.pkl     a task's result
    <study>.lock     held while a study fills its missing results
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import pickle
from collections.abc import Iterator
from functools import cache
from pathlib import Path
from typing import Any

from ..params.io import write_atomic

__all__ = ["ResultCache", "ENVIRONMENT", "source_hash", "from_environment"]

#: The environment variable that names the default cache folder (unset: no cache).
ENVIRONMENT = "VSPS_STUDY_CACHE"


@cache
def source_hash() -> str:
    """SHA-256 of the toolbox's version and its Python sources (names and contents).

    Returns
    -------
    str
        Hex digest; it changes with any edit of the installed toolbox's code.

    Examples
    --------
    >>> from vsps_toolbox.studies.cache import source_hash
    >>> len(source_hash())
    64
    """
    from .. import __version__

    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256(__version__.encode())
    for f in sorted(root.rglob("*.py")):
        h.update(str(f.relative_to(root)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


class ResultCache:
    """Task results by content, in a folder.

    Parameters
    ----------
    path : str or os.PathLike
        The cache's folder (created if missing).

    Examples
    --------
    >>> from vsps_toolbox.studies.cache import ResultCache
    >>> from vsps_toolbox.studies.runner import Task
    >>> c = ResultCache("cache")
    >>> task = Task("a", pow, (2, 10))
    >>> key = c.key(task)
    >>> c.get(key)
    (False, None)
    >>> c.put(key, 1024)
    >>> c.get(key)
    (True, 1024)
    >>> c.key(Task("b", pow, (2, 10))) == key  # the key is the work, not its label
    True
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.path.mkdir(parents=True, exist_ok=True)

    def key(self, task) -> str | None:
        """The task's content key, or ``None`` if its function or arguments cannot be
        pickled (such a task is never cached).

        Parameters
        ----------
        task : Task
            The task.

        Returns
        -------
        str or None
            Hex digest.
        """
        try:
            data = pickle.dumps((source_hash(), task.fn, task.args), protocol=5)
        except (pickle.PicklingError, TypeError, AttributeError):
            return None
        return hashlib.sha256(data).hexdigest()

    def get(self, key: str | None) -> tuple[bool, Any]:
        """``(True, result)`` if the cache holds the key, else ``(False, None)``.

        Parameters
        ----------
        key : str or None
            A key from :meth:`key`.

        Returns
        -------
        tuple
            Whether it was found, and the result.
        """
        if key is None:
            return False, None
        f = self.path / f"{key}.pkl"
        try:
            with f.open("rb") as fh:
                return True, pickle.load(fh)
        except FileNotFoundError:
            return False, None
        except (pickle.UnpicklingError, EOFError, AttributeError, ImportError):
            return False, None  # unreadable (another version's classes): computed again

    def put(self, key: str | None, result: Any) -> None:
        """Keep a result (atomically; a key of ``None`` is ignored).

        Parameters
        ----------
        key : str or None
            A key from :meth:`key`.
        result : object
            The task's result (picklable; an unpicklable one is not kept).
        """
        if key is None:
            return
        try:
            data = pickle.dumps(result, protocol=5)
        except (pickle.PicklingError, TypeError, AttributeError):
            return
        write_atomic(self.path / f"{key}.pkl", data, overwrite=True)

    @contextlib.contextmanager
    def lock(self, name: str) -> Iterator[None]:
        """Hold the cache's lock ``name`` (an exclusive file lock; where the platform has
        none, a no-op).

        Parameters
        ----------
        name : str
            The lock's name (a study's key).

        Yields
        ------
        None
            While held.
        """
        try:
            import fcntl
        except ImportError:  # Windows: no lock (a result may be computed twice)
            yield
            return
        with open(self.path / f"{name}.lock", "a+b") as fh:
            fcntl.flock(fh, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(fh, fcntl.LOCK_UN)


def from_environment() -> ResultCache | None:
    """The cache the environment names, or ``None``.

    Returns
    -------
    ResultCache or None
        A cache in the folder ``VSPS_STUDY_CACHE`` names, if the variable is set and not
        empty.

    Examples
    --------
    >>> import os
    >>> from vsps_toolbox.studies.cache import ENVIRONMENT, from_environment
    >>> saved = os.environ.get(ENVIRONMENT)
    >>> os.environ[ENVIRONMENT] = "my-cache"
    >>> from_environment().path.name
    'my-cache'
    >>> os.environ[ENVIRONMENT] = ""
    >>> from_environment() is None
    True
    >>> os.environ[ENVIRONMENT] = saved or ""  # as it was
    """
    path = os.environ.get(ENVIRONMENT)
    return ResultCache(path) if path else None
