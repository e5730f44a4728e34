"""A sweep's results on disk as they come: its definition and chunks of results, each written
atomically, so that a killed sweep resumes without recomputing its finished points.

Layout of a store folder::

    sweep.json            the sweep's definition (unit, grid, controller factory, points)
    chunk-000000.jsonl    results, one JSON line each: {"index": i, "result": {...}}
    chunk-000001.jsonl    ...

A chunk is written (through a temporary file and a rename) when ``chunk_size`` results are in,
and the last partial chunk when the sweep ends or is interrupted; a killed process loses at
most the results of one unwritten chunk. Floats are written by ``repr`` (exactly as computed;
NaN and infinity as JSON's ``NaN`` and ``Infinity`` tokens), so a resumed sweep's results are
the same numbers as an uninterrupted one's.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ..params.io import write_atomic

__all__ = ["SweepStore", "stored_indices"]

#: The store's format, in its definition file.
SCHEMA = "vsps-sweep/1"


def _plain(v):
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if isinstance(v, np.ndarray):
        return _plain(v.tolist())
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, complex):
        return {"real": v.real, "imag": v.imag}
    return v


_INDEX = re.compile(r'\{"index": (\d+),')


def stored_indices(path: str | os.PathLike[str]) -> set[int]:
    """The indices of the points a sweep's store holds, without reading their results (each
    line's leading ``{"index": N`` only): a fast look at what a resume has left to do.

    Parameters
    ----------
    path : str or os.PathLike
        The store's folder (no folder: none).

    Returns
    -------
    set of int
        The points' indices in the sweep's definition.

    Examples
    --------
    >>> from vsps_toolbox.linear.store import SweepStore, stored_indices
    >>> store = SweepStore("my-sweep-2", {"points": [1, 2, 3]}, chunk_size=1)
    >>> _ = store.add(0, {"ok": True}), store.add(2, {"ok": True})
    >>> sorted(stored_indices("my-sweep-2")), stored_indices("no-such-folder")
    ([0, 2], set())
    """
    out: set[int] = set()
    for chunk in sorted(Path(path).glob("chunk-*.jsonl")):
        for line in chunk.read_text(encoding="utf-8").splitlines():
            m = _INDEX.match(line)
            if m:
                out.add(int(m.group(1)))
            elif line.strip():  # another layout: read it in full
                out.add(int(json.loads(line)["index"]))
    return out


class SweepStore:
    """The results of one sweep in a folder, written as they come.

    Parameters
    ----------
    path : str or os.PathLike
        The store's folder (created if missing).
    definition : dict
        What defines the sweep (JSON-serializable: the unit, the grid, the controller factory
        and the points); an existing store must have the same definition, or it belongs to
        another sweep.
    chunk_size : int, optional
        Results per chunk file (default 200).

    Raises
    ------
    ParameterError
        If the folder holds a store of another sweep, or ``chunk_size < 1``.

    Examples
    --------
    >>> from vsps_toolbox.linear.store import SweepStore
    >>> store = SweepStore("my-sweep", {"points": [1, 2, 3]}, chunk_size=2)
    >>> store.add(0, {"ok": True, "x": (0.1, 0.2)})                 # as stored: a list
    {'ok': True, 'x': [0.1, 0.2]}
    >>> _ = store.add(2, {"ok": False, "error": "no steady state"})  # a chunk is written
    >>> sorted(SweepStore("my-sweep", {"points": [1, 2, 3]}).done())
    [0, 2]
    """

    def __init__(self, path: str | os.PathLike[str], definition: dict, *,
                 chunk_size: int = 200) -> None:
        if chunk_size < 1:
            raise ParameterError(f"chunk_size = {chunk_size!r}: must be >= 1")
        self.path = Path(path)
        self.chunk_size = int(chunk_size)
        self.definition = {"schema": SCHEMA, **_plain(definition)}
        self.path.mkdir(parents=True, exist_ok=True)
        head = self.path / "sweep.json"
        text = json.dumps(self.definition, indent=1, sort_keys=True)
        if head.exists():
            if json.loads(head.read_text(encoding="utf-8")) != json.loads(text):
                raise ParameterError(f"{self.path}: holds the results of another sweep (its "
                                     "sweep.json differs); use another folder, or remove it")
        else:
            write_atomic(head, text.encode())
        self._buffer: list[str] = []
        self._next = len(self._chunks())

    def _chunks(self) -> list[Path]:
        return sorted(self.path.glob("chunk-*.jsonl"))

    def done(self) -> dict[int, dict]:
        """The results already in the store.

        Returns
        -------
        dict of int to dict
            By the point's index in the sweep's definition.
        """
        out: dict[int, dict] = {}
        for chunk in self._chunks():
            for line in chunk.read_text(encoding="utf-8").splitlines():
                if line.strip():
                    rec = json.loads(line)
                    out[int(rec["index"])] = rec["result"]
        return out

    def indices(self) -> set[int]:
        """The indices of the points already in the store (:func:`stored_indices`).

        Returns
        -------
        set of int
            The points' indices in the sweep's definition.
        """
        return stored_indices(self.path)

    def add(self, index: int, result: dict) -> dict:
        """Keep one point's result; write a chunk when ``chunk_size`` results are waiting.

        Parameters
        ----------
        index : int
            The point's index in the sweep.
        result : dict
            Its result (:func:`vsps_toolbox.linear.analyze_point`).

        Returns
        -------
        dict
            The result as the store holds it (and :meth:`done` gives it back): through JSON,
            tuples as lists, NaN and infinity kept.
        """
        line = json.dumps({"index": int(index), "result": _plain(result)})
        self._buffer.append(line)
        if len(self._buffer) >= self.chunk_size:
            self.flush()
        return json.loads(line)["result"]

    def flush(self) -> None:
        """Write the waiting results as one chunk (atomically); nothing if none wait."""
        if not self._buffer:
            return
        path = self.path / f"chunk-{self._next:06d}.jsonl"
        write_atomic(path, ("\n".join(self._buffer) + "\n").encode())
        self._next += 1
        self._buffer = []


def definition(unit, grid, factory, points, **options) -> dict:
    """What defines a sweep, for its store.

    Parameters
    ----------
    unit : UnitParameters
        The unit.
    grid : GridParameters
        The grid.
    factory : callable
        The controller factory (named by its module and qualified name).
    points : sequence of AnalysisPoint
        The points, in order.
    **options
        Whatever else changes the results (``participation``).

    Returns
    -------
    dict
        JSON-serializable: ``unit``, ``grid``, ``factory``, ``points`` and the options.
    """
    from .. import __version__

    name = getattr(factory, "__qualname__", repr(factory))
    return {"toolbox": __version__, "unit": unit.to_dict(), "grid": dataclasses.asdict(grid),
            "factory": f"{getattr(factory, '__module__', '?')}.{name}",
            "points": [dataclasses.asdict(p) for p in points], "options": options}
