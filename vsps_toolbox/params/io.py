"""Reading and writing unit parameter files (TOML), the stock sets, and atomic outputs.

Files are read with :mod:`tomllib` and written with ``tomli_w``, atomically
(a temporary file in the same folder, then :func:`os.replace`), with the permissions the
process's umask gives a new file; an existing file is never overwritten unless
``overwrite=True``. :class:`OutputSet` writes a command's whole result set all or nothing.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
import time
import tomllib
from importlib import resources
from pathlib import Path

import tomli_w

from ..errors import ParameterError, ParameterFileError
from .unit import UnitParameters

__all__ = ["load_unit", "save_unit", "stock_units", "stock_unit_path", "write_atomic",
           "OutputSet", "remove_stale_stages", "STALE_AFTER_S"]

_STOCK_PACKAGE = "vsps_toolbox.params"


def stock_units() -> list[str]:
    """Names of the stock parameter sets shipped with the toolbox.

    Returns
    -------
    list of str
        The names, sorted; each one is accepted by :func:`vsps_toolbox.load_unit`.

    Examples
    --------
    >>> from vsps_toolbox import stock_units
    >>> stock_units()
    ['paper-250MW']
    """
    folder = resources.files(_STOCK_PACKAGE) / "stock"
    return sorted(p.name.removesuffix(".toml") for p in folder.iterdir()
                  if p.name.endswith(".toml"))


def stock_unit_path(name: str) -> Path:
    """The file of stock set ``name`` (to read or copy as a template).

    Parameters
    ----------
    name : str
        A stock set's name (see :func:`vsps_toolbox.stock_units`).

    Returns
    -------
    pathlib.Path
        The TOML file inside the installed package (read it, do not edit it).

    Raises
    ------
    ParameterFileError
        If ``name`` is not a stock set.

    Examples
    --------
    >>> from vsps_toolbox import stock_unit_path
    >>> path = stock_unit_path("paper-250MW")
    >>> path.name, path.is_file()
    ('paper-250MW.toml', True)
    """
    if name not in stock_units():
        raise ParameterFileError(f"{name!r} is not a stock unit; stock units are: "
                                 f"{', '.join(stock_units())}")
    return Path(str(resources.files(_STOCK_PACKAGE) / "stock" / f"{name}.toml"))


def load_unit(path_or_name: str | os.PathLike[str]) -> UnitParameters:
    """Load and validate a unit parameter set.

    Parameters
    ----------
    path_or_name : str or os.PathLike
        A TOML file, or the name of a stock set (see :func:`vsps_toolbox.stock_units`); an
        existing file of that name takes precedence over the stock set.

    Returns
    -------
    UnitParameters
        The validated set; its ``source`` is the file's path or ``"stock:NAME"``.

    Raises
    ------
    ParameterFileError
        If the file does not exist, is a folder, cannot be read, is not valid TOML, or the
        name is neither a file nor a stock set.
    ParameterError
        If a table or key is unknown or missing, or a value is out of range (the message
        starts with the source); :class:`vsps_toolbox.InfeasibleUnitError` is not raised
        here (see :func:`vsps_toolbox.symbolic.check_rated_range`).

    Examples
    --------
    >>> from vsps_toolbox.params import load_unit
    >>> unit = load_unit("paper-250MW")
    >>> unit.dfim.l_m
    4.362
    """
    text, source = _read(path_or_name)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterFileError(f"{source}: not valid TOML ({exc})") from None
    try:
        return UnitParameters.from_dict(data, source=source)
    except ParameterError as exc:
        raise type(exc)(f"{source}: {exc}") from None


def _read(path_or_name: str | os.PathLike[str]) -> tuple[str, str]:
    name = os.fspath(path_or_name)
    path = Path(name)
    if path.is_dir():
        raise ParameterFileError(f"{name}: is a directory, expected a TOML unit file")
    if path.is_file():
        try:
            return path.read_text(encoding="utf-8"), str(path)
        except (OSError, UnicodeDecodeError) as exc:
            raise ParameterFileError(f"{path}: cannot read ({exc})") from None
    if name in stock_units():
        res = resources.files(_STOCK_PACKAGE) / "stock" / f"{name}.toml"
        return res.read_text(encoding="utf-8"), f"stock:{name}"
    if path.suffix == ".toml" or os.sep in name or path.exists():
        raise ParameterFileError(f"{name}: no such file")
    raise ParameterFileError(
        f"{name!r} is neither a file nor a stock unit; stock units are: {', '.join(stock_units())}"
    )


def write_atomic(path: str | os.PathLike[str], data: bytes, *, overwrite: bool = False) -> Path:
    """Write ``data`` to ``path`` atomically; refuse to replace a file unless ``overwrite``.

    The bytes go to a temporary file in the same folder (created with its parents if
    needed), synced, then moved onto ``path`` by :func:`os.replace`, with the permissions
    the process's umask gives a new file.

    Parameters
    ----------
    path : str or os.PathLike
        The file to write.
    data : bytes
        Its whole content.
    overwrite : bool, optional
        Replace an existing file (default ``False``: refuse).

    Returns
    -------
    pathlib.Path
        ``path``, as given (not made absolute).

    Raises
    ------
    ParameterFileError
        If ``path`` is a link or not a regular file, if the file exists and ``overwrite`` is
        false, or the folder cannot be written.

    Examples
    --------
    >>> from vsps_toolbox.params import write_atomic
    >>> write_atomic("notes.txt", b"hello").read_text()
    'hello'
    >>> write_atomic("notes.txt", b"again")
    Traceback (most recent call last):
    ...
    vsps_toolbox.errors.ParameterFileError: notes.txt: exists; pass overwrite=True to replace it
    """
    target = Path(path)
    if target.is_symlink() or (target.exists() and not target.is_file()):
        raise ParameterFileError(f"{target}: not a regular file; refusing to replace it")
    if target.exists() and not overwrite:
        raise ParameterFileError(f"{target}: exists; pass overwrite=True to replace it")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent)
    except OSError as exc:
        raise ParameterFileError(f"{target}: cannot write ({exc.strerror or exc})") from None
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600: give what open() would
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


try:  # a staging folder is locked by the process that writes it (released when it dies)
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None

#: A staging folder younger than this is never taken for a killed run's (s): it may be a
#: run's that is still creating its lock.
STALE_AFTER_S = 10.0


def _lock_stage(stage: Path):
    """Hold an exclusive lock on ``stage``'s lock file for as long as the process lives (or
    until it is closed); the file descriptor, or None where locks are not available."""
    if fcntl is None:
        return None
    fd = os.open(stage / ".lock", os.O_CREAT | os.O_RDWR, 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    return fd


def remove_stale_stages(folder: str | os.PathLike[str]) -> list[Path]:
    """Remove the staging folders a killed run left in ``folder``.

    A run's staging folder (``.vsps-staging-*``) holds a lock for as long as the run lives;
    a folder whose lock nobody holds, older than :data:`STALE_AFTER_S`, was left by a run
    killed before it could clean up (SIGKILL, a power cut), and is removed. Folders of
    running commands, and folders without a lock file, are kept.

    Parameters
    ----------
    folder : str or os.PathLike
        Where to look (not recursively).

    Returns
    -------
    list of pathlib.Path
        The folders removed.

    Examples
    --------
    >>> from vsps_toolbox.params.io import remove_stale_stages
    >>> remove_stale_stages(".")  # nothing was killed here
    []
    """
    if fcntl is None:
        return []
    removed = []
    now = time.time()
    for stage in Path(folder).glob(".vsps-staging-*"):
        lock = stage / ".lock"
        try:
            if not stage.is_dir() or now - stage.stat().st_mtime < STALE_AFTER_S:
                continue
            fd = os.open(lock, os.O_RDWR)
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:  # held: a running command's
            os.close(fd)
            continue
        try:
            shutil.rmtree(stage, ignore_errors=True)
            removed.append(stage)
        finally:
            os.close(fd)
    return removed


class OutputSet:
    """The files of one command, written all or nothing.

    Each destination is checked when it is added (before the work that produces it): an
    existing file is refused without ``force``, and a staging folder is created beside it
    (in its nearest existing folder), so a destination that cannot be written fails at once.
    The files are written into the staging folders (:meth:`add` returns where) and moved into
    place by :meth:`commit`; on any error before that, nothing is moved and the staging
    folders are removed (:meth:`abort`), so a failed command leaves no file behind and an
    existing result set untouched. Use it as a context manager: commit on success, abort on
    an exception. A staging folder that a killed run left where this set stages is removed
    (:func:`remove_stale_stages`).

    Parameters
    ----------
    force : bool, optional
        Replace existing files (default ``False``: refuse them when they are added).
    hint : str, optional
        How the user allows replacing, for the message (``"pass --force to replace it"``);
        default ``"pass overwrite=True to replace it"``.

    Examples
    --------
    >>> from vsps_toolbox.params import OutputSet
    >>> with OutputSet() as out:
    ...     n = out.add("result.txt").write_text("done")
    >>> open("result.txt").read()
    'done'
    """

    def __init__(self, force: bool = False, hint: str = "pass overwrite=True to replace it"
                 ) -> None:
        self.force, self.hint = force, hint
        self._staged: dict[Path, Path] = {}
        self._stages: dict[Path, Path] = {}
        self._locks: list[int] = []

    def add(self, dest: str | os.PathLike[str]) -> Path:
        """Register ``dest``; return the staging path to write it to.

        A refused destination aborts the whole set (the staging folders made so far are
        removed) before the error is raised. Adding the same destination again returns the
        same staging path.

        Parameters
        ----------
        dest : str or os.PathLike
            The file's final place (made absolute); its folder need not exist yet.

        Returns
        -------
        pathlib.Path
            Where to write the file now; :meth:`commit` moves it to ``dest``.

        Raises
        ------
        ParameterFileError
            If ``dest`` is a link or not a regular file, exists and ``force`` is false, lies
            under a path that is not a folder, or its folder cannot be written.
        """
        try:
            return self._add(Path(dest).absolute())
        except BaseException:
            self.abort()
            raise

    def _add(self, dest: Path) -> Path:
        if dest in self._staged:
            return self._staged[dest]
        if dest.is_symlink() or (dest.exists() and not dest.is_file()):
            raise ParameterFileError(f"{dest}: not a regular file; refusing to replace it")
        if dest.exists() and not self.force:
            raise ParameterFileError(f"{dest}: exists; {self.hint}")
        anchor = dest.parent
        while not anchor.exists():
            anchor = anchor.parent
        if not anchor.is_dir():
            raise ParameterFileError(f"{dest}: {anchor} is not a folder")
        stage = self._stages.get(anchor)
        if stage is None:
            remove_stale_stages(anchor)
            try:
                stage = Path(tempfile.mkdtemp(prefix=".vsps-staging-", dir=anchor))
            except OSError as exc:
                raise ParameterFileError(f"{dest}: cannot write in {anchor} "
                                         f"({exc.strerror or exc})") from None
            self._stages[anchor] = stage
            fd = _lock_stage(stage)
            if fd is not None:
                self._locks.append(fd)
        staged = stage / f"{len(self._staged)}" / dest.name
        staged.parent.mkdir()
        self._staged[dest] = staged
        return staged

    def commit(self) -> list[Path]:
        """Move every staged file into place (each by :func:`os.replace`); return the files.

        The staging folders are removed afterwards (and on failure).

        Returns
        -------
        list of pathlib.Path
            The destinations written, absolute, in the order they were added.

        Raises
        ------
        ParameterFileError
            If a file was not written, or a move fails (the files moved so far are put back).
        """
        missing = [d for d, s in self._staged.items() if not s.is_file()]
        if missing:
            self.abort()
            raise ParameterFileError(f"{missing[0]}: was not written")
        odd = [d for d in self._staged if d.is_symlink() or (d.exists() and not d.is_file())]
        if odd:  # appeared since add(): never move a folder or a link aside
            self.abort()
            raise ParameterFileError(f"{odd[0]}: not a regular file; refusing to replace it "
                                     "(nothing was changed)")
        done: list[tuple[Path, Path | None]] = []
        made: list[Path] = []  # folders this commit creates
        try:
            for dest, staged in self._staged.items():
                backup = None
                missing_dirs = [p for p in (dest.parent, *dest.parent.parents) if not p.exists()]
                dest.parent.mkdir(parents=True, exist_ok=True)
                made += missing_dirs
                if dest.exists():
                    backup = staged.with_name(staged.name + ".previous")
                    os.replace(dest, backup)
                os.replace(staged, dest)
                done.append((dest, backup))
        except OSError as exc:
            for dest, backup in reversed(done):
                if backup is not None:
                    os.replace(backup, dest)
                else:
                    dest.unlink(missing_ok=True)
            for folder in sorted(made, key=lambda p: len(p.parts), reverse=True):
                with contextlib.suppress(OSError):
                    folder.rmdir()
            self.abort()
            raise ParameterFileError(f"cannot move the results into place "
                                     f"({exc.strerror or exc}); nothing was changed") from None
        self.abort()
        return [d for d, _ in done]

    def abort(self) -> None:
        """Remove the staging folders and what they hold."""
        for stage in self._stages.values():
            shutil.rmtree(stage, ignore_errors=True)
        for fd in self._locks:
            with contextlib.suppress(OSError):
                os.close(fd)
        self._locks.clear()
        self._stages.clear()
        self._staged.clear()

    @classmethod
    def written(cls, dests, write, *, overwrite: bool = False, outputs: OutputSet | None = None
                ) -> list[Path]:
        """Stage ``dests`` and write them by ``write``, all or nothing: in a set of their
        own (committed here), or in ``outputs`` (committed by its owner).

        Parameters
        ----------
        dests : sequence of path-like
            The files' final places.
        write : callable
            ``write(staged)``, ``staged`` mapping each destination (a ``Path``) to the path
            to write it to now.
        overwrite : bool, optional
            With a set of their own: replace existing files (default False).
        outputs : OutputSet, optional
            Add the files to this set instead.

        Returns
        -------
        list of pathlib.Path
            The destinations.

        Examples
        --------
        >>> from pathlib import Path
        >>> from vsps_toolbox.params import OutputSet
        >>> def write(staged):
        ...     for dest, path in staged.items():
        ...         path.write_text(dest.name)
        >>> OutputSet.written([Path("a.txt")], write)[0].read_text()
        'a.txt'
        """
        own = outputs is None
        outputs = outputs or cls(overwrite)
        dests = [Path(d) for d in dests]
        staged = {d: outputs.add(d) for d in dests}
        if own:
            with outputs:
                write(staged)
        else:
            write(staged)
        return dests

    def __enter__(self) -> OutputSet:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.abort()


def save_unit(unit: UnitParameters, path: str | os.PathLike[str], *,
              overwrite: bool = False) -> Path:
    """Save a unit parameter set as TOML, atomically.

    The file round-trips: ``load_unit(save_unit(u, p)) == u`` up to ``source``. Every table
    is written, the plant tables included; comments of the original file are not kept.

    Parameters
    ----------
    unit : UnitParameters
        The set to save.
    path : str or os.PathLike
        The TOML file to write.
    overwrite : bool, optional
        Replace an existing file (default ``False``: refuse).

    Returns
    -------
    pathlib.Path
        ``path``, as given.

    Raises
    ------
    ParameterFileError
        If the file exists and ``overwrite`` is false, or it cannot be written (see
        :func:`vsps_toolbox.params.write_atomic`).

    Examples
    --------
    >>> from vsps_toolbox import load_unit, save_unit
    >>> unit = load_unit("paper-250MW").replace(u_r_max=0.2)
    >>> path = save_unit(unit, "my-unit.toml")
    >>> load_unit(path).dfim == unit.dfim
    True
    """
    return write_atomic(path, tomli_w.dumps(unit.to_dict()).encode("utf-8"),
                        overwrite=overwrite)
