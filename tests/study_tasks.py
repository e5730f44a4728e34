"""Cheap tasks for the study runner's tests (module-level: picklable for worker processes)."""

import os
import time
from pathlib import Path


def square(x: float, log: str | None = None, pause: float = 0.0) -> dict:
    """``{"x": x, "y": x**2}``; each call leaves a file in ``log`` (to count the calls)."""
    if log is not None:
        Path(log).mkdir(parents=True, exist_ok=True)
        (Path(log) / f"{x}-{os.getpid()}-{time.monotonic_ns()}").touch()
    time.sleep(pause)
    return {"x": x, "y": x * x, "half": x / 3.0}


def fail_at(x: float, bad: float) -> dict:
    """A task that raises for ``x == bad``."""
    if x == bad:
        raise ValueError(f"task {x} failed")
    return {"x": x}
