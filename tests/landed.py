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
