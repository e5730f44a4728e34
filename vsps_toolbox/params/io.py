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
import tomllib
from importlib import resources
from pathlib import Path

import tomli_w

from ..errors import ParameterError, ParameterFileError
from .unit import UnitParameters

__all__ = ["load_unit", "save_unit", "stock_units", "stock_unit_path", "write_atomic",
           "OutputSet"]

_STOCK_PACKAGE = "vsps_toolbox.params"


def stock_units() -> list[str]:
    """Names of the stock parameter sets shipped with the toolbox."""
    folder = resources.files(_STOCK_PACKAGE) / "stock"
    return sorted(p.name.removesuffix(".toml") for p in folder.iterdir()
                  if p.name.endswith(".toml"))


def stock_unit_path(name: str) -> Path:
    """The file of stock set ``name`` (to read or copy as a template)."""
    if name not in stock_units():
        raise ParameterFileError(f"{name!r} is not a stock unit; stock units are: "
                                 f"{', '.join(stock_units())}")
    return Path(str(resources.files(_STOCK_PACKAGE) / "stock" / f"{name}.toml"))


def load_unit(path_or_name: str | os.PathLike[str]) -> UnitParameters:
    """Load and validate a unit parameter set.

    Parameters
    ----------
    path_or_name : str or path
        A TOML file, or the name of a stock set (see :func:`stock_units`).

    Returns
    -------
    UnitParameters

    Raises
    ------
    ParameterFileError
        If the file does not exist, is not valid TOML, or the name is not a stock set.
    ParameterError
        If a table or key is unknown or missing, or a value is out of range.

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

    Raises
    ------
    ParameterFileError
        If the file exists and ``overwrite`` is false, or the folder cannot be written.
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


class OutputSet:
    """The files of one command, written all or nothing.

    Each destination is checked when it is added (before the work that produces it): an
    existing file is refused without ``force``, and a staging folder is created beside it
    (in its nearest existing folder), so a destination that cannot be written fails at once.
    The files are written into the staging folders (:meth:`add` returns where) and moved into
    place by :meth:`commit`; on any error before that, nothing is moved and the staging
    folders are removed (:meth:`abort`), so a failed command leaves no file behind and an
    existing result set untouched. Use it as a context manager: commit on success, abort on
    an exception.

    Parameters
    ----------
    force : bool
        Replace existing files.
    hint : str
        How the user allows replacing, for the message (``"pass --force to replace it"``).
    """

    def __init__(self, force: bool = False, hint: str = "pass overwrite=True to replace it"
                 ) -> None:
        self.force, self.hint = force, hint
        self._staged: dict[Path, Path] = {}
        self._stages: dict[Path, Path] = {}

    def add(self, dest: str | os.PathLike[str]) -> Path:
        """Register ``dest``; return the staging path to write it to.

        A refused destination aborts the whole set (the staging folders made so far are
        removed) before the error is raised.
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
            try:
                stage = Path(tempfile.mkdtemp(prefix=".vsps-staging-", dir=anchor))
            except OSError as exc:
                raise ParameterFileError(f"{dest}: cannot write in {anchor} "
                                         f"({exc.strerror or exc})") from None
            self._stages[anchor] = stage
        staged = stage / f"{len(self._staged)}" / dest.name
        staged.parent.mkdir()
        self._staged[dest] = staged
        return staged

    def commit(self) -> list[Path]:
        """Move every staged file into place (each by :func:`os.replace`); return the files.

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
        self._stages.clear()
        self._staged.clear()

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

    The file round-trips: ``load_unit(save_unit(u, p)) == u`` up to ``source``.
    """
    return write_atomic(path, tomli_w.dumps(unit.to_dict()).encode("utf-8"),
                        overwrite=overwrite)
