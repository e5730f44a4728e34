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
from ..models.signals import unit_signals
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
        Model, scenario, wall time, real-time factor, unit names and bases, controllers.
    diagnostics : dict of str to list of dict
        Per controller (by name), the record of each of its steps, each with its sample time
        ``t`` (s) first; see :meth:`diagnostics_frame`.
    """

    t: np.ndarray
    signals: dict[str, np.ndarray]
    meta: dict = field(default_factory=dict)
    diagnostics: dict[str, list[dict]] = field(default_factory=dict)

    @classmethod
    def from_arrays(cls, t, states, X, inputs, U, outputs, Y, meta,
                    diagnostics: dict[str, list[dict]] | None = None) -> SimulationResult:
        """Build from the simulator's arrays (columns in the order of the name lists)."""
        sig: dict[str, np.ndarray] = {}
        for names, A in ((states, X), (inputs, U), (outputs, Y)):
            for i, n in enumerate(names):
                sig[n] = np.asarray(A[:, i], float)
        return cls(np.asarray(t, float), sig, dict(meta), dict(diagnostics or {}))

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

    def to_pandas(self) -> pd.DataFrame:
        """A ``pandas.DataFrame`` of every signal, indexed by time (``t_s``), then the
        controllers' diagnostics as columns ``<controller>.<key>``.

        A diagnostic holds, like the controller's output, from its sample instant to the next
        one: each row shows the last record at or before its time (records between two rows
        of a coarser recording grid are in :meth:`diagnostics_frame`).
        """
        df = pd.DataFrame(self.signals, index=pd.Index(self.t, name="t_s"))
        parts = [df]
        for name in self.diagnostics:
            d = self.diagnostics_frame(name)
            d.columns = [f"{name}.{c}" for c in d.columns]
            k = np.searchsorted(d.index.to_numpy(), self.t + 1e-9, side="right") - 1
            held = d.iloc[np.clip(k, 0, None)].set_axis(df.index)
            held[k < 0] = np.nan
            parts.append(held)
        return pd.concat(parts, axis=1) if len(parts) > 1 else df

    def diagnostics_frame(self, controller: str | None = None) -> pd.DataFrame:
        """One controller's records as a ``DataFrame`` indexed by sample time (``t_s``); without
        a name, every controller's, with a ``controller`` column."""
        if controller is None:
            frames = [self.diagnostics_frame(n).assign(controller=n) for n in self.diagnostics]
            return pd.concat(frames).sort_index(kind="stable") if frames else pd.DataFrame()
        if controller not in self.diagnostics:
            raise ParameterError(f"no diagnostics of controller {controller!r}; recorded: "
                                 f"{', '.join(self.diagnostics) or 'none'}")
        d = pd.DataFrame(self.diagnostics[controller])
        return d.set_index(pd.Index(d.pop("t"), name="t_s"))

    def plot(self, names: list[str] | None = None) -> Figure:
        """Stacked time plots of ``names`` (default: grid frequency and each unit's power,
        speed and gate); returns the figure."""
        if names is None:
            n = len(self.meta.get("units", []))
            names = ["omega_pcc"]
            for group in ("P_e", "P_m", "omega_r", "G"):
                names += unit_signals(group, n)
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
        doc = {"meta": self.meta, "signals": list(self.signals),
               "diagnostics": self.diagnostics}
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
        return cls(t, sig, doc.get("meta", {}), doc.get("diagnostics", {}))


def _base(path) -> Path:
    """``path`` without a ``.npz``/``.json`` suffix (other dots are part of the name)."""
    p = Path(path)
    return p.with_suffix("") if p.suffix in (".npz", ".json") else p
