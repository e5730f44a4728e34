"""The numbers the toolbox printed before a change, held against what it prints now.

``tests/data/landed/`` keeps reports of the landed code (the case study on both variants of
the test system, the sensitivity study's rows), written by the commit named in its README;
:func:`differences` lists every number that moved by more than ``rtol`` relative.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

LANDED = Path(__file__).parent / "data" / "landed"
#: Keys whose values are measurements of the machine, not of the physics.
SKIP = ("wall_time_s", "realtime_factor")


def load(name: str):
    """A landed record by file name."""
    return json.loads((LANDED / name).read_text(encoding="utf-8"))


def differences(landed, now, rtol: float = 1e-9, path: str = "") -> list[str]:
    """Every number of ``landed`` that differs in ``now`` by more than ``rtol`` relative (or
    is missing there), and every non-number that is not equal, as readable lines."""
    out: list[str] = []
    if isinstance(landed, dict):
        if not isinstance(now, dict):
            return [f"{path}: {type(now).__name__} for a mapping"]
        for k, v in landed.items():
            if k in SKIP:
                continue
            if k not in now:
                out.append(f"{path}/{k}: missing")
                continue
            out += differences(v, now[k], rtol, f"{path}/{k}")
        return out
    if isinstance(landed, list | tuple):
        now = list(now) if isinstance(now, list | tuple) else now
        if not isinstance(now, list) or len(now) != len(landed):
            return [f"{path}: {now!r} for {landed!r}"]
        for i, (a, b) in enumerate(zip(landed, now, strict=True)):
            out += differences(a, b, rtol, f"{path}[{i}]")
        return out
    if isinstance(landed, bool) or not isinstance(landed, int | float):
        return [] if landed == now else [f"{path}: {now!r} for {landed!r}"]
    if isinstance(now, bool) or not isinstance(now, int | float):
        return [f"{path}: {now!r} for {landed!r}"]
    if math.isnan(landed) and math.isnan(now):
        return []
    if not math.isclose(landed, now, rel_tol=rtol, abs_tol=0.0) and landed != now:
        return [f"{path}: {now!r} for {landed!r} (relative {abs(now - landed) / abs(landed):.2e})"]
    return []


def jsonable(obj):
    """``obj`` through JSON, as the reports are written (numpy scalars as numbers)."""
    return json.loads(json.dumps(obj, default=lambda o: o.tolist() if hasattr(o, "tolist")
                                 else str(o)))


def regenerate(which=("rts", "calibrated", "sensitivity"), workers: int = 2) -> dict:
    """Write the landed records anew from the code as it is (only for an intended change of
    numbers, said so in the commit that carries them): the case study's report per variant,
    the sensitivity rows :data:`tests.test_landed.PICKS`, on ``workers`` processes as the
    tests run them. Returns each case study's maximum deviations (Hz) by controller."""
    from concurrent.futures import ProcessPoolExecutor

    from tests.test_landed import PICKS
    from vsps_toolbox.params.io import write_atomic
    from vsps_toolbox.studies.case_study import case_study
    from vsps_toolbox.studies.sensitivity import VARIATIONS, sensitivity

    out = {}
    with ProcessPoolExecutor(workers) as ex:
        for system in ("rts", "calibrated"):
            if system in which:
                rep = jsonable(case_study(system=system, executor=ex, progress=False).report)
                write_atomic(LANDED / f"case-study-{system}.json",
                             (json.dumps(rep, indent=2) + "\n").encode(), overwrite=True)
                out[system] = {k: v.get("max_deviation_hz")
                               for k, v in rep["controllers"].items()}
        if "sensitivity" in which:
            rows = sensitivity([VARIATIONS[i] for i in PICKS], executor=ex,
                               progress=False).rows
            write_atomic(LANDED / "sensitivity.json",
                         (json.dumps(jsonable(rows), indent=2) + "\n").encode(), overwrite=True)
            out["sensitivity"] = len(rows)
    return out


if __name__ == "__main__":  # python -m tests.landed [rts] [calibrated] [sensitivity]
    import sys

    print(regenerate(tuple(sys.argv[1:]) or ("rts", "calibrated", "sensitivity")))
