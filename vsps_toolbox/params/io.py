"""Reading and writing unit parameter files (TOML), and the stock sets.

Files are read with :mod:`tomllib` and written with ``tomli_w``, atomically
(a temporary file in the same folder, then :func:`os.replace`); an existing
file is never overwritten unless ``overwrite=True``.
"""

from __future__ import annotations

import os
import tempfile
import tomllib
from importlib import resources
from pathlib import Path

import tomli_w

from ..errors import ParameterError, ParameterFileError
from .unit import UnitParameters

__all__ = ["load_unit", "save_unit", "stock_units", "write_atomic"]

_STOCK_PACKAGE = "vsps_toolbox.params"


def stock_units() -> list[str]:
    """Names of the stock parameter sets shipped with the toolbox."""
    folder = resources.files(_STOCK_PACKAGE) / "stock"
    return sorted(p.name.removesuffix(".toml") for p in folder.iterdir()
                  if p.name.endswith(".toml"))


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
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def save_unit(unit: UnitParameters, path: str | os.PathLike[str], *,
              overwrite: bool = False) -> Path:
    """Save a unit parameter set as TOML, atomically.

    The file round-trips: ``load_unit(save_unit(u, p)) == u`` up to ``source``.
    """
    return write_atomic(path, tomli_w.dumps(unit.to_dict()).encode("utf-8"),
                        overwrite=overwrite)
