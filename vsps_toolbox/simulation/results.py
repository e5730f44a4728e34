"""Simulation results: every named signal, tables, plots, and atomic save/load."""

from __future__ import annotations

import io
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ..errors import ParameterError, ParameterFileError
from ..params import write_atomic

__all__ = ["SimulationResult"]


@dataclass
class SimulationResult:
    """Time series of every state, input and output, by name.

    Attributes
    ----------
    t : ndarray
        Times, s.
    signals : dict of str to ndarray
        Outputs, inputs and states (outputs win where names coincide).
    meta : dict
        Model, scenario, wall time, real-time factor, unit names and bases.
    """

    t: np.ndarray
    signals: dict[str, np.ndarray]
    meta: dict = field(default_factory=dict)

    @classmethod
    def from_arrays(cls, t, states, X, inputs, U, outputs, Y, meta) -> SimulationResult:
        sig: dict[str, np.ndarray] = {}
        for names, A in ((states, X), (inputs, U), (outputs, Y)):
            for i, n in enumerate(names):
                sig[n] = np.asarray(A[:, i], float)
        return cls(np.asarray(t, float), sig, dict(meta))

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.signals[name]
        except KeyError:
            raise ParameterError(f"no signal {name!r}; signals: {', '.join(self.signals)}") \
                from None

    @property
    def names(self) -> list[str]:
        """Signal names."""
        return list(self.signals)

    def to_pandas(self):
        """A ``pandas.DataFrame`` of every signal, indexed by time (``t_s``)."""

        return pd.DataFrame(self.signals, index=pd.Index(self.t, name="t_s"))

    def plot(self, names: list[str] | None = None) -> Figure:
        """Stacked time plots of ``names`` (default: grid frequency and each unit's power,
        speed and gate); returns the figure."""
        if names is None:
            n = len(self.meta.get("units", []))
            names = ["omega_pcc"]
            for group in ("P_e", "P_m", "omega_r", "G"):
                names += [f"{group}[{i + 1}]" for i in range(n)]
        groups: dict[str, list[str]] = {}
        for name in names:
            self[name]
            groups.setdefault(name.split("[")[0], []).append(name)
        fig = Figure(figsize=(8, 2.0 * len(groups)), layout="constrained")
        axes = fig.subplots(len(groups), 1, sharex=True, squeeze=False)[:, 0]
        for ax, (g, members) in zip(axes, groups.items(), strict=True):
            for name in members:
                ax.plot(self.t, self.signals[name], label=name)
            ax.set_ylabel(f"{g} (pu)")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8, loc="best")
        axes[-1].set_xlabel("t (s)")
        fig.suptitle(f"{self.meta.get('model', '')}: {self.meta.get('scenario', '')}")
        return fig

    def save(self, path: str | os.PathLike[str], *, overwrite: bool = False) -> Path:
        """Save as ``PATH.npz`` (arrays) and ``PATH.json`` (metadata), atomically."""
        base = _base(path)
        npz, meta = base.parent / f"{base.name}.npz", base.parent / f"{base.name}.json"
        for f in (npz, meta):
            if f.exists() and not overwrite:
                raise ParameterFileError(f"{f}: exists; pass overwrite=True to replace it")
        buf = io.BytesIO()
        np.savez_compressed(buf, t=self.t, **{f"s{i}": v for i, v in
                                              enumerate(self.signals.values())})
        write_atomic(npz, buf.getvalue(), overwrite=overwrite)
        doc = {"meta": self.meta, "signals": list(self.signals)}
        write_atomic(meta, json.dumps(doc, indent=2, default=float).encode(), overwrite=overwrite)
        return npz

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> SimulationResult:
        """Load what :meth:`save` wrote."""
        base = _base(path)
        try:
            doc = json.loads((base.parent / f"{base.name}.json").read_text())
            with np.load(base.parent / f"{base.name}.npz") as z:
                t = z["t"]
                sig = {n: z[f"s{i}"] for i, n in enumerate(doc["signals"])}
        except (OSError, KeyError, ValueError, TypeError) as exc:
            raise ParameterFileError(f"{base}: cannot load result ({exc})") from None
        return cls(t, sig, doc.get("meta", {}))


def _base(path) -> Path:
    """``path`` without a ``.npz``/``.json`` suffix (other dots are part of the name)."""
    p = Path(path)
    return p.with_suffix("") if p.suffix in (".npz", ".json") else p
