"""One study runner: configurations x variations as tasks, on any executor, with one progress
bar and a resumable store.

A study is a list of :class:`Task` (a key, a module-level function and its arguments: what a
process pool or a Dask worker can receive). :func:`run` computes every task's result, one after
another or on an executor (anything with ``submit``: a :mod:`concurrent.futures` executor, a
Dask client), in one progress bar, and returns a :class:`StudyResults` in the tasks' order,
whatever order they finished in. With a ``store``, each result is written to the store's
folder as it comes (atomically, by the study's :class:`Codec`); a killed study run again with
the same store computes only what is missing. The case study, the sensitivity study and the
grid-strength study run on it.

Layout of a store folder::

    study.json                 the study's definition and its tasks' keys
    results/000000.json        a finished task's result (the JSON codec), or the files
    results/000001.npz, ...    another codec writes for it
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import ParameterError
from ..params.io import write_atomic
from .cache import ResultCache, from_environment

__all__ = ["Task", "Codec", "JSON", "StudyStore", "StudyResults", "run"]

#: The store's format, in its definition file.
SCHEMA = "vsps-study/1"


@dataclass(frozen=True)
class Task:
    """One run of a study: ``fn(*args)``, known by ``key``.

    Parameters
    ----------
    key : str
        Unique within the study (``"ampc"``, ``"T_w x 2"``): the result's key.
    fn : callable
        A module-level function (picklable by reference, for worker processes).
    args : tuple, optional
        Its positional arguments (picklable), default none.

    Examples
    --------
    >>> from vsps_toolbox.studies.runner import Task, run
    >>> results = run([Task("a", pow, (2, 3)), Task("b", pow, (3, 2))], progress=False)
    >>> dict(results)
    {'a': 8, 'b': 9}
    """

    key: str
    fn: Callable[..., Any]
    args: tuple = ()

    def __call__(self) -> Any:
        return self.fn(*self.args)


@dataclass(frozen=True)
class Codec:
    """How a study's results are written to and read from its store.

    Parameters
    ----------
    dump : callable
        ``dump(result, base)`` writes the result to files named ``base`` plus suffixes
        (atomically), returns nothing.
    load : callable
        ``load(base)`` reads them back; it must give a result equal to the one dumped (the
        numbers exactly: a resumed study equals an uninterrupted one).
    suffix : str
        The suffix of the file whose presence marks a finished task (``".json"``).

    Examples
    --------
    A codec of numpy arrays (the default one, :data:`JSON`, keeps JSON data):

    >>> import numpy as np, tempfile
    >>> from pathlib import Path
    >>> from vsps_toolbox.studies import Codec
    >>> npy = Codec(dump=lambda a, base: np.save(base.with_suffix(".npy"), a),
    ...             load=lambda base: np.load(base.with_suffix(".npy")), suffix=".npy")
    >>> base = Path(tempfile.mkdtemp()) / "0"
    >>> npy.dump(np.arange(3.0), base)
    >>> npy.load(base).tolist()
    [0.0, 1.0, 2.0]
    """

    dump: Callable[[Any, Path], None]
    load: Callable[[Path], Any]
    suffix: str = ".json"


def _plain(v):
    """A result as JSON data (numpy scalars and arrays as numbers and lists)."""
    if isinstance(v, Mapping):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if hasattr(v, "tolist"):
        return _plain(v.tolist())
    return v


def _dump_json(result, base: Path) -> None:
    # floats by repr: exactly as computed; NaN and infinity as JSON's tokens
    write_atomic(base.with_suffix(".json"), json.dumps(_plain(result)).encode(),
                 overwrite=True)


def _load_json(base: Path):
    return json.loads(base.with_suffix(".json").read_text(encoding="utf-8"))


#: Results that are JSON data (rows of numbers and strings), the default codec.
JSON = Codec(_dump_json, _load_json, ".json")


class StudyStore:
    """The finished results of one study in a folder.

    Parameters
    ----------
    path : str or os.PathLike
        The store's folder (created if missing).
    definition : dict
        What defines the study (JSON data: its kind, its options, the tasks' keys); an
        existing store must hold the same definition, or it belongs to another study.
    codec : Codec, optional
        How results are written (default :data:`JSON`).

    Raises
    ------
    ParameterError
        If the folder holds a store of another study.

    Examples
    --------
    >>> from vsps_toolbox.studies.runner import StudyStore
    >>> store = StudyStore("my-study", {"kind": "demo", "keys": ["a", "b"]})
    >>> store.put(1, {"x": 0.5})
    >>> StudyStore("my-study", {"kind": "demo", "keys": ["a", "b"]}).done()
    {1: {'x': 0.5}}
    """

    def __init__(self, path: str | os.PathLike[str], definition: dict,
                 codec: Codec = JSON) -> None:
        self.path = Path(path)
        self.codec = codec
        self.definition = {"schema": SCHEMA, **_plain(definition)}
        (self.path / "results").mkdir(parents=True, exist_ok=True)
        head = self.path / "study.json"
        text = json.dumps(self.definition, indent=1, sort_keys=True)
        if head.exists():
            if json.loads(head.read_text(encoding="utf-8")) != json.loads(text):
                raise ParameterError(f"{self.path}: holds the results of another study (its "
                                     "study.json differs); use another folder, or remove it",
                                     parameter="store", value=str(self.path))
        else:
            write_atomic(head, text.encode())

    def _base(self, index: int) -> Path:
        return self.path / "results" / f"{index:06d}"

    def done(self) -> dict[int, Any]:
        """The results in the store, by task index.

        Returns
        -------
        dict of int to object
            The finished tasks' results (read by the store's codec), keyed by the task's
            position in the study.
        """
        out = {}
        for f in sorted((self.path / "results").glob(f"*{self.codec.suffix}")):
            if f.stem.isdigit():
                out[int(f.stem)] = self.codec.load(f.with_suffix(""))
        return out

    def put(self, index: int, result: Any) -> None:
        """Write one task's result (its marker file last, so a killed write counts as
        missing).

        Parameters
        ----------
        index : int
            The task's index in the study.
        result : object
            Its result.
        """
        self.codec.dump(result, self._base(index))


@dataclass
class StudyResults(Mapping):
    """A study's results by task key, in the tasks' order, as a table with a JSON form.

    Parameters
    ----------
    names : list of str
        The tasks' keys, in order.
    outcomes : list
        Their results, in the same order.
    wall_time_s : float, optional
        Wall-clock time of the run (the tasks computed, not those read from a store), s.
    resumed : int, optional
        How many results came from the store.
    cached : int, optional
        How many came from a result cache (:mod:`vsps_toolbox.studies.cache`).

    Examples
    --------
    >>> from vsps_toolbox.studies.runner import StudyResults
    >>> r = StudyResults(["a", "b"], [{"x": 1.0}, {"x": 2.5, "y": "n/a"}])
    >>> r["b"], r.rows()
    ({'x': 2.5, 'y': 'n/a'}, [{'key': 'a', 'x': 1.0}, {'key': 'b', 'x': 2.5, 'y': 'n/a'}])
    >>> print(r.table())
    key  x    y
    a    1
    b    2.5  n/a
    """

    names: list[str]
    outcomes: list[Any]
    wall_time_s: float = 0.0
    resumed: int = 0
    cached: int = 0
    _index: dict = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        self._index = {k: i for i, k in enumerate(self.names)}

    def __getitem__(self, key: str) -> Any:
        return self.outcomes[self._index[key]]

    def __iter__(self) -> Iterator[str]:
        return iter(self.names)

    def __len__(self) -> int:
        return len(self.names)

    def rows(self) -> list[dict]:
        """One row per task: ``key`` and the result's fields (a result that is not a mapping
        as ``result``).

        Returns
        -------
        list of dict
            In the tasks' order.
        """
        return [{"key": k, **(v if isinstance(v, Mapping) else {"result": v})}
                for k, v in zip(self.names, self.outcomes, strict=True)]

    def to_json(self) -> str:
        """The rows as a JSON array (floats exactly, NaN as JSON's token).

        Returns
        -------
        str
            The JSON text of :meth:`rows` (numpy numbers and arrays as JSON numbers and lists).
        """
        return json.dumps(_plain(self.rows()), indent=1)

    def table(self) -> str:
        """The rows as a plain-text table (numbers to 4 significant digits).

        Returns
        -------
        str
            A header line of the columns (every field of any row) and one line per row.
        """
        rows = self.rows()
        cols: list[str] = []
        for r in rows:
            cols += [c for c in r if c not in cols]

        def fmt(v):
            if isinstance(v, float):
                return "nan" if math.isnan(v) else f"{v:.4g}"
            return "" if v is None else str(v)

        cells = [[fmt(r.get(c)) for c in cols] for r in rows]
        widths = [max([len(c)] + [len(row[j]) for row in cells]) for j, c in enumerate(cols)]
        lines = ["  ".join(c.ljust(w) for c, w in zip(cols, widths, strict=True)).rstrip()]
        lines += ["  ".join(v.ljust(w) for v, w in zip(row, widths, strict=True)).rstrip()
                  for row in cells]
        return "\n".join(lines)


def run(tasks: Sequence[Task], *, executor: Executor | None = None,
        progress: bool | None = None, desc: str = "study",
        store: StudyStore | None = None, cache: ResultCache | bool | None = None,
        postfix: Callable[[list], Mapping] | None = None) -> StudyResults:
    """Run a study's tasks; returns their results in the tasks' order.

    Parameters
    ----------
    tasks : sequence of Task
        The runs (unique keys).
    executor : Executor, optional
        Runs the tasks in parallel (anything with ``submit``: a process pool, a Dask
        client); default None: one after another in this process.
    progress : bool, optional
        One progress bar on stderr over the tasks unless False (default None: shown).
    desc : str, optional
        The progress bar's label (default ``"study"``).
    store : StudyStore, optional
        Keep each result as it comes and take the finished ones from it (default None:
        nothing written).
    cache : ResultCache or bool, optional
        Take results of identical tasks (the same function, arguments and toolbox code)
        from a :class:`~vsps_toolbox.studies.cache.ResultCache` and keep new ones there;
        default None: the folder the environment variable ``VSPS_STUDY_CACHE`` names, if
        set; False: none.
    postfix : callable, optional
        ``postfix(results)`` of the finished results (in the order they came) gives what the
        progress bar shows after its count (a mapping: a running success rate), default none.

    Returns
    -------
    StudyResults
        By key, in the tasks' order.

    Raises
    ------
    ParameterError
        If two tasks share a key.
    Exception
        The first exception a task raised (the finished results are in the store).

    Examples
    --------
    >>> from concurrent.futures import ThreadPoolExecutor
    >>> from vsps_toolbox.studies.runner import Task, run
    >>> tasks = [Task(f"x={x}", pow, (x, 2)) for x in range(4)]
    >>> with ThreadPoolExecutor(2) as ex:
    ...     results = run(tasks, executor=ex, progress=False)
    >>> list(results.values())
    [0, 1, 4, 9]
    """
    keys = [t.key for t in tasks]
    if len(set(keys)) != len(keys):
        dup = next(k for k in keys if keys.count(k) > 1)
        raise ParameterError(f"task key {dup!r} appears twice: keys must be unique",
                             parameter="tasks", value=dup)
    done = store.done() if store is not None else {}
    done = {i: v for i, v in done.items() if i < len(tasks)}
    values: list[Any] = [done.get(i) for i in range(len(tasks))]
    todo = [i for i in range(len(tasks)) if i not in done]
    rc = from_environment() if cache is None else (cache or None)
    ckeys = {i: rc.key(tasks[i]) for i in todo} if rc is not None else {}
    with (rc.lock(_study_key(ckeys.values())) if rc is not None and todo
          else contextlib.nullcontext()):
        return _run(tasks, keys, executor, progress, desc, store, rc, ckeys, done, values,
                    todo, postfix)


def _study_key(keys) -> str:
    return hashlib.sha256("".join(k or "-" for k in keys).encode()).hexdigest()[:32]


def _run(tasks, keys, executor, progress, desc, store, rc, ckeys, done, values, todo,
         postfix=None):
    import time
    from concurrent.futures import as_completed

    from tqdm.auto import tqdm

    bar = tqdm(total=len(tasks), initial=len(done), desc=desc, unit="run",
               disable=progress is False)
    t0 = time.perf_counter()
    cached = 0
    finished: list = [values[i] for i in sorted(done)]

    def take(i: int, result: Any, computed: bool = True) -> None:
        if rc is not None and computed:
            rc.put(ckeys[i], result)
        if store is not None:
            store.put(i, result)
            result = store.codec.load(store._base(i))  # as a resumed study would see it
        values[i] = result
        finished.append(result)
        if postfix is not None:
            bar.set_postfix(postfix(finished), refresh=False)
        bar.update(1)

    if rc is not None:  # identical work done before (or by another process, while we waited)
        for i in list(todo):
            hit, result = rc.get(ckeys[i])
            if hit:
                take(i, result, computed=False)
                todo.remove(i)
                cached += 1
    try:
        if executor is None:
            for i in todo:
                take(i, tasks[i]())
        else:  # submit/result: concurrent.futures executors and Dask clients alike
            futures = {executor.submit(_one_thread, tasks[i].fn, *tasks[i].args): i
                       for i in todo}
            try:
                for f in _completed(futures, as_completed):
                    take(futures[f], f.result())
            except BaseException:
                for f in futures:
                    f.cancel()
                raise
    finally:
        bar.close()
    return StudyResults(keys, values, time.perf_counter() - t0, len(done), cached)


def _completed(futures, as_completed):
    """Futures as they finish: concurrent.futures's as_completed, or a Dask client's."""
    from concurrent.futures import Future

    if all(isinstance(f, Future) for f in futures):
        return as_completed(futures)
    from distributed import as_completed as dask_completed  # a Dask client's futures

    return dask_completed(list(futures))


def _one_thread(fn, *args):
    """``fn(*args)`` with BLAS on one thread: the workers of a pool share the machine's cores,
    and each one's small matrices gain nothing from threads (measured: two 30 s AMPC runs on
    two processes took 135 s each with OpenBLAS's default threads, 30 s on one thread)."""
    from ..linear.sweep import _one_blas_thread

    with _one_blas_thread():
        return fn(*args)
