"""The ``vsps`` command: a thin layer over the library, one module per command.

Errors the user can cause print one line on stderr and exit with status 2. Every command's
files are written all or nothing (:class:`~vsps_toolbox.params.OutputSet`): each destination
is checked before the work starts, the files are staged and moved into place at the end, and
nothing the user has is replaced without ``--force``. The numerical libraries are imported by
the commands that use them, so ``vsps --help`` and ``vsps units`` start at once.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence

from .. import __version__
from ..errors import VSPSError
from . import analyze, derive, grid, robustness, simulate, study, units, validate
from .common import EXIT_USAGE, _Help, _Parser, _with_negative_ranges

__all__ = ["main"]

#: Each command: the module function that adds its parser, and the one that runs it.
COMMANDS = {
    "derive": (derive.add_derive, derive._derive),
    "simulate": (simulate.add_simulate, simulate._simulate),
    "analyze": (analyze.add_analyze, analyze._analyze),
    "case-study": (study.add_case_study, study._case_study),
    "tune": (study.add_tune, study._tune),
    "validate": (validate.add_validate, validate._validate),
    "robustness": (robustness.add_robustness, robustness._robustness),
    "controllers": (units.add_controllers, units._controllers),
    "units": (units.add_units, units._units),
    "grid": (grid.add_grid, grid._grid),
}


def _parser():
    p = _Parser(prog="vsps", formatter_class=_Help,
                description="vsps-toolbox: variable-speed pumped storage in primary frequency "
                "control. Everything inside is per unit on the machine base; powers given to "
                "the commands say their base.")
    p.add_argument("--version", action="version", version=f"vsps-toolbox {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for add, _ in COMMANDS.values():
        add(sub)
    return p


#: The environment variables that set the threads of the numeric libraries' BLAS (NumPy's,
#: and the OpenBLAS under CasADi's IPOPT and MUMPS, read when they are loaded).
BLAS_THREADS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def _single_threaded_workers(args) -> None:
    """One BLAS thread per process when a command runs local worker processes (``--workers``
    above 1), unless the user set the variables: the parallelism is over
    processes, and each process's BLAS threads would compete with the other workers for the
    cores (``benchmarks/bound.py`` measures two bounds solved side by side both ways, its
    ``parallel`` record). Set before NumPy or CasADi is imported (the parser imports
    neither)."""
    if getattr(args, "workers", 1) > 1:
        for name in BLAS_THREADS:
            os.environ.setdefault(name, "1")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``vsps`` command; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(_with_negative_ranges(list(sys.argv[1:] if argv is None
                                                        else argv)))
    _single_threaded_workers(args)
    try:
        return COMMANDS[args.command][1](args)
    except VSPSError as exc:
        print(f"vsps {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # output piped into a command that stopped reading (head)
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115
        return 0
    except (OSError, ValueError, ArithmeticError) as exc:
        # not a VSPSError: a case our validation did not foresee; still one line, exit 2
        print(f"vsps {args.command}: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
