"""What the commands share: the argument parser's look, shared options, and the mapping of
library errors onto the options that caused them."""

from __future__ import annotations

import argparse
import contextlib
import math
import re
from pathlib import Path

from ..errors import VSPSError

EXIT_USAGE = 2
FORCE_HINT = "pass --force to replace it"
#: Options whose value may start with a minus sign (a range of numbers).
_RANGE_OPTIONS = ("--power", "--speed")
_NUMBERS = re.compile(r"^-?(\d+\.?\d*|\.\d+)(e-?\d+)?(:-?(\d+\.?\d*|\.\d+)(e-?\d+)?){0,2}$")


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


class _Help(argparse.HelpFormatter):
    """Help that shows every default an option has (an unset option's help says what
    happens without it)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        d = action.default
        if (not action.option_strings or "%(default)" in text or d is argparse.SUPPRESS
                or d is None or d is False or d == "" or d == []):
            return text
        return text + " (default: %(default)s)"


def _controller_arguments(parser: argparse.ArgumentParser, default: str,
                          note: str = "") -> None:
    parser.add_argument("--controller", default=default, metavar="NAME",
                        help="controller of the VSPS units: a registered controller (vsps "
                        "controllers lists them)" + note)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a setting of the controller (repeatable), typed and checked by "
                        "its settings class, e.g. --set N=30 --set prediction=lti")


def _kind_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--kind", "--units", dest="kind", choices=["fsps", "vsps"],
                        default="vsps", help="kind of pumped-storage unit: fixed-speed "
                        "(synchronous machine, with its governor) or variable-speed (doubly-"
                        "fed); --units is the same option")


def _grid_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--grid", metavar="FILE", default=None,
                        help="your grid (TOML: GridParameters.to_toml, vsps grid import) in "
                        "place of the modified IEEE 24-bus system; the pumped-storage plant is "
                        "connected to it")


def _grid_of(args: argparse.Namespace):
    """The grid of ``--grid FILE`` (None without it), read and validated."""
    if getattr(args, "grid", None) is None:
        return None
    from ..models.grid import GridParameters

    if getattr(args, "system", "rts") != "rts":
        raise VSPSError(f"--system {args.system} is a variant of the IEEE 24-bus system: leave "
                        "it out with --grid")
    if not Path(args.grid).is_file():
        raise VSPSError(f"--grid {args.grid}: no such file")
    return GridParameters.from_toml(args.grid)


def _system_argument(parser: argparse.ArgumentParser, default: str = "rts") -> None:
    parser.add_argument("--system", choices=["rts", "calibrated"], default=default,
                        help="variant of the test system: rts (the RTS data as modified, its "
                        "battery in fast frequency response at 2 %% droop) or calibrated (the "
                        "battery in primary control, 5 %% droop and a 3.67 s lag, so that "
                        "fixed-speed units see the paper's 0.05 pu nadir)")


def _with_negative_ranges(argv: list[str]) -> list[str]:
    """``--power -0.2:0.5:3`` as ``--power=-0.2:0.5:3`` (argparse reads a leading minus as
    an option)."""
    out: list[str] = []
    k = 0
    while k < len(argv):
        a = argv[k]
        if a in _RANGE_OPTIONS and k + 1 < len(argv) and _NUMBERS.match(argv[k + 1]):
            out.append(f"{a}={argv[k + 1]}")
            k += 2
            continue
        out.append(a)
        k += 1
    return out


def _jsonable(v):
    """numpy scalars and tuples in the report as JSON."""
    if hasattr(v, "item"):
        return v.item()
    if isinstance(v, tuple):
        return list(v)
    raise TypeError(f"{type(v).__name__} is not JSON serializable")


def _settings(controller: str, items: list[str]):
    """Controller settings from ``--set KEY=VALUE`` items, typed and checked by the
    settings' :class:`~vsps_toolbox.params.Spec` (:meth:`Settings.from_text`)."""
    from ..controllers import registry

    spec = registry.get(controller)
    if spec.settings is None:
        if items:
            raise VSPSError(f"--set: the {controller} controller takes no settings")
        return None
    text: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise VSPSError(f"--set {item!r}: expected KEY=VALUE with KEY one of "
                            + ", ".join(spec.settings.field_names()))
        text[key.strip()] = value
    try:
        return spec.settings.from_text(text)
    except VSPSError as exc:
        raise VSPSError(f"--set {exc.parameter}={text.get(exc.parameter, '')}: {exc}"
                        if exc.parameter in text else f"--set: {exc}") from None

#: The library's parameter names and the options that set them.
_OPTIONS = {"units_online": "--units-online", "dispatch_mw": "--dispatch",
            "load_step_mw": "--step", "step_mw": "--step", "system": "--system",
            "controllers": "--controllers", "controller": "--controller",
            "bound_horizon": "--bound-horizon", "plant": "--plant",
            "bound_starts": "--bound-starts"}


def _as_option(exc: VSPSError, args: argparse.Namespace) -> VSPSError:
    """A library error as the option that caused it, by the error's type and ``parameter``
    (never by its text)."""
    from ..models.plant import InfeasibleDispatchError

    if isinstance(exc, InfeasibleDispatchError):
        return VSPSError(f"--dispatch {args.dispatch:g}: {exc}")
    option = _OPTIONS.get(exc.parameter or "")
    if option is None:
        return exc
    return VSPSError(f"{option} {exc.value}: {exc.reason()}")


def _controller(name: str, kind: str = "vsps") -> str:
    """``--controller NAME`` checked against the registry (one line if not registered)."""
    from ..controllers import registry

    try:
        spec = registry.get(name)
    except VSPSError:
        raise VSPSError(f"--controller {name}: not registered; registered: "
                        + ", ".join(registry.names())) from None
    if spec.plant_kind != kind and not spec.baseline:
        raise VSPSError(f"--controller {name} controls {spec.plant_kind.upper()} units: use "
                        f"--kind {spec.plant_kind}")
    return name


def _range(text: str, name: str) -> list[float]:
    parts = text.split(":")
    try:
        if len(parts) == 1:
            a, b, n = float(parts[0]), float(parts[0]), 1
        elif len(parts) == 3:
            a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
        else:
            raise ValueError
    except ValueError:
        raise VSPSError(f"{name} {text!r}: expected START:STOP:N or one value") from None
    if not 1 <= n <= 200 or not all(map(math.isfinite, (a, b))):
        raise VSPSError(f"{name} {text!r}: N must be in [1, 200] and the ends finite")
    return [a + (b - a) * k / (n - 1) for k in range(n)] if n > 1 else [a]


def _has_tabulate() -> bool:
    import importlib.util

    return importlib.util.find_spec("tabulate") is not None


@contextlib.contextmanager
def _local_workers(workers: int, quiet: bool = False):
    """``workers`` single-threaded worker processes on this machine: a Dask LocalCluster if
    Dask is installed (the ``[cluster]`` extra; its dashboard off), else a process pool."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        from concurrent.futures import ProcessPoolExecutor

        if not quiet:
            print(f"workers: {workers} processes (a process pool; with "
                  "'vsps-toolbox[cluster]' installed, a Dask LocalCluster)")
        with ProcessPoolExecutor(workers) as ex:
            yield ex
        return
    import logging

    logging.getLogger("distributed").setLevel(logging.ERROR)
    if not quiet:
        print(f"workers: a Dask LocalCluster of {workers} single-threaded processes")
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        yield client


def _executor(workers: int):
    if not 1 <= workers <= 64:
        raise VSPSError(f"--workers {workers}: valid range [1, 64]")
    if workers == 1:
        return None
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(workers)


def _common_case_checks(args: argparse.Namespace) -> None:
    if not (math.isfinite(args.duration) and 2.0 <= args.duration <= 3600):
        raise VSPSError(f"--duration {args.duration:g}: valid range [2, 3600] s")
    if not 1 <= getattr(args, "units_online", 1) <= 8:
        raise VSPSError(f"--units-online {args.units_online}: valid range [1, 8]")


def _settings_file(path: str, allowed: list[str]) -> dict:
    """``--settings FILE``: one settings table per compared controller."""
    import tomllib

    from ..studies.tuning import read_settings

    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise VSPSError(f"--settings {path}: cannot read ({exc.strerror})") from None
    try:
        tables = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise VSPSError(f"--settings {path}: not TOML ({exc})") from None
    unknown = sorted(set(tables) - set(allowed))
    if unknown:
        raise VSPSError(f"--settings {path}: unknown table [{unknown[0]}]; valid: "
                        + ", ".join(f"[{k}]" for k in allowed))
    return {k: read_settings(k, text) for k in tables}

