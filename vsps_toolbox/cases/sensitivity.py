"""Sensitivity of the case study to the assumptions the paper's figures rest on.

One assumption changes at a time (:data:`VARIATIONS`): the dispatch (and with it the initial
rotor speed the optimizer gives), the water inertia ``T_w``, the gate rate limit, the grid's
inertia and droop mix, the rotor-speed floor, and the controllers' sample time. For each, the
three improvements of the paper (VIC and AMPC over FSPS, AMPC over VIC) and the bound's.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field

from ..params import UnitParameters
from .strength import GridChange

__all__ = ["Variation", "VARIATIONS", "Sensitivity", "sensitivity"]


@dataclass(frozen=True)
class Variation:
    """One changed assumption of the case study.

    Parameters
    ----------
    group : str
        What is varied (``"T_w"``), for the table and the figure.
    label : str
        The value, as a reader wants it (``"T_w x 2 (2.58 s)"``).
    unit : dict
        Unit parameters to replace (:meth:`UnitParameters.replace` keys).
    dispatch_mw : float, optional
    grid : GridChange, optional
    sample_time : float, optional
        The AMPC's and the VIC's sample time, s.
    """

    group: str
    label: str
    unit: dict = field(default_factory=dict)
    dispatch_mw: float | None = None
    grid: GridChange | None = None
    sample_time: float | None = None


#: The default study.
VARIATIONS: tuple[Variation, ...] = (
    Variation("stock", "the stock case"),
    Variation("dispatch", "150 MW per unit", dispatch_mw=150.0),
    Variation("dispatch", "225 MW per unit", dispatch_mw=225.0),
    Variation("T_w", "T_w x 0.5", unit={"t_w": 0.5}),
    Variation("T_w", "T_w x 2", unit={"t_w": 2.0}),
    Variation("gate rate", "gate rate x 0.5", unit={"rate_max": 0.5}),
    Variation("gate rate", "gate rate x 2", unit={"rate_max": 2.0}),
    Variation("grid inertia", "H_sys x 0.5", grid=GridChange("h05", "H_sys x 0.5",
                                                             inertia_factor=0.5)),
    Variation("grid inertia", "H_sys x 2", grid=GridChange("h2", "H_sys x 2",
                                                           inertia_factor=2.0)),
    Variation("droop mix", "battery at 5 % droop", grid=GridChange(
        "bat5", "battery at 5 % droop", {"battery": {"params": {"r": 0.05}}})),
    Variation("droop mix", "nuclear governors blocked", grid=GridChange(
        "nuc", "nuclear blocked", {"nuclear": {"frequency_response": False}})),
    Variation("speed floor", "speed_min 0.80 pu", unit={"speed_min": 0.80}),
    Variation("speed floor", "speed_min 0.88 pu", unit={"speed_min": 0.88}),
    Variation("sample time", "AMPC at 0.05 s", sample_time=0.05),
    Variation("sample time", "AMPC at 0.2 s", sample_time=0.2),
)
#: Keys of :data:`VARIATIONS` whose ``unit`` values are factors of the stock value.
_FACTORS = ("t_w", "rate_max")


def _unit_for(base: UnitParameters, v: Variation) -> UnitParameters:
    if not v.unit:
        return base
    data = base.to_dict()
    changes = {}
    for k, val in v.unit.items():
        if k in _FACTORS:
            cur = next(data[t][k] for t in data if isinstance(data[t], dict) and k in data[t])
            changes[k] = cur * val
        else:
            changes[k] = val
    return base.replace(**changes)


def _one(v: Variation, system: str, unit: UnitParameters | None, duration: float,
         bound_horizon: float, bound: bool) -> dict:
    from ..params import load_unit
    from ..simulation import simulate
    from ..simulation.metrics import frequency_metrics
    from .bound import BoundSettings, performance_bound
    from .ieee24 import ieee24
    from .study import improvements, shares_of_bound
    from .tuning import tuned_settings

    u = _unit_for(unit or load_unit("paper-250MW"), v)
    disp = v.dispatch_mw or 200.0
    ampc = tuned_settings("ampc", system)
    if v.sample_time is not None:
        ampc = ampc.replace(sample_time=v.sample_time)
    common = {"unit": u, "dispatch_mw": disp, "system": system, "grid_change": v.grid}
    dev, row = {}, {"group": v.group, "variation": v.label}
    errors = []
    runs = [("fsps", "fsps", "governor", None),
            ("vic", "vsps", "vic", tuned_settings("vic", system)),
            ("ampc", "vsps", "ampc", ampc)]
    for key, kind, ctrl, st in runs + ([("bound", "vsps", "governor", None)] if bound else []):
        try:  # a variation may leave a configuration without a feasible run: say which
            case = ieee24(kind, ctrl, settings=st, **common)
            if key == "bound":
                dev[key] = performance_bound(case, BoundSettings(horizon_s=bound_horizon),
                                             progress=False).max_deviation_hz
            else:
                res = simulate(case.plant, case.controllers, case.scenario, duration,
                               progress=False)
                dev[key] = frequency_metrics(res)["max_deviation_hz"]
            row[f"{key}_hz"] = dev[key]
        except Exception as exc:  # noqa: BLE001
            msg = str(exc).splitlines()[0]
            if "integrator failed" in msg:
                msg = msg.split(" (")[0] + " (the rotor stalls or the loop is unstable)"
            errors.append(f"{key}: {msg[:160]}")
    if errors:
        row["error"] = "; ".join(errors)
    if {"fsps", "vic", "ampc"} <= set(dev):
        row.update({f"{k}_pct": val for k, val in improvements(dev).items()})
        if "bound" in dev:
            row.update({f"share_{k}": val for k, val in shares_of_bound(dev).items()})
    return row


@dataclass
class Sensitivity:
    """Rows of :func:`sensitivity` (one per variation) and their table and figure."""

    rows: list[dict]

    def table(self) -> str:
        head = (f"{'variation':32s} {'FSPS Hz':>8s} {'VIC %':>7s} {'AMPC %':>7s} "
                f"{'AMPC/VIC %':>10s} {'bound %':>8s}")
        lines = [head, "paper" + " " * 37 + f"{35.28:7.2f} {49.07:7.2f} {21.30:10.2f}"]
        for r in self.rows:
            if "vic_vs_fsps_pct" not in r:
                lines.append(f"{r['variation']:32s} failed: {r['error']}")
                continue
            lines.append(f"{r['variation']:32s} {r['fsps_hz']:8.3f} {r['vic_vs_fsps_pct']:7.2f} "
                         f"{r['ampc_vs_fsps_pct']:7.2f} {r['ampc_vs_vic_pct']:10.2f} "
                         + (f"{r['bound_vs_fsps_pct']:8.2f}" if "bound_vs_fsps_pct" in r
                            else ""))
        return "\n".join(lines)

    def plot(self):
        """The improvements per variation, with the paper's as lines."""
        import numpy as np
        from matplotlib.figure import Figure

        ok = [r for r in self.rows if "vic_vs_fsps_pct" in r]
        fig = Figure(figsize=(10, 0.45 * len(ok) + 2), layout="constrained")
        ax = fig.subplots()
        y = np.arange(len(ok))
        keys = [("vic_vs_fsps_pct", "VIC vs FSPS", "C1"), ("ampc_vs_fsps_pct", "AMPC vs FSPS",
                                                             "C2"),
                ("ampc_vs_vic_pct", "AMPC vs VIC", "C4"), ("bound_vs_fsps_pct", "bound vs FSPS",
                                                            "k")]
        for j, (k, lab, c) in enumerate(keys):
            vals = [r.get(k, np.nan) for r in ok]
            ax.barh(y + (j - 1.5) * 0.2, vals, height=0.2, color=c, label=lab)
        for val, c in ((35.28, "C1"), (49.07, "C2"), (21.30, "C4")):
            ax.axvline(val, color=c, ls="--", lw=1)
        ax.set_yticks(y, [r["variation"] for r in ok])
        ax.invert_yaxis()
        ax.set_xlabel("reduction of the maximum frequency deviation (%); dashed: the paper's")
        ax.grid(axis="x", alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
        fig.suptitle("Sensitivity of the case study (one assumption changed at a time)",
                     fontsize=10)
        return fig


def sensitivity(variations: Sequence[Variation] = VARIATIONS, *, system: str = "rts",
                unit: UnitParameters | None = None, duration: float = 30.0,
                bound: bool = True, bound_horizon: float = 10.0,
                executor: Executor | None = None, progress: bool | None = None) -> Sensitivity:
    """Run the case study once per variation (FSPS, VIC, AMPC and the bound).

    Rows: ``group``, ``variation``, ``fsps_hz``, ``vic_hz``, ``ampc_hz``, ``bound_hz``, the
    improvements ``vic_vs_fsps_pct``, ``ampc_vs_fsps_pct``, ``ampc_vs_vic_pct``,
    ``bound_vs_fsps_pct``, the shares ``share_vic``, ``share_ampc``; ``error`` instead when a
    variation has no feasible run.
    """
    from tqdm.auto import tqdm

    args = [(v, system, unit, duration, bound_horizon, bound) for v in variations]
    if executor is None:
        it = (_one(*a) for a in args)
    else:  # submit/result: concurrent.futures executors and Dask clients alike
        futures = [executor.submit(_one, *a) for a in args]
        it = (f.result() for f in futures)
    rows = list(tqdm(it, total=len(args), desc="sensitivity", disable=progress is False))
    return Sensitivity(rows)
