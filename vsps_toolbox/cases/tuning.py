"""Tuning the AMPC and the VIC on the case study by pattern search (paper Sec. IV, Fig. 5).

Both controllers are tuned by the same code, on the same objective, so that the comparison is
fair (the paper tunes VIC "to minimize the maximum grid frequency deviation as much as possible
within the constraints"): the closed-loop maximum frequency deviation in Hz, plus
``penalty`` Hz per unit of limit overrun (the largest of ``I_r``, ``I_s``, ``U_r`` beyond
their limits, the rotor speed below its floor, as fractions), and :data:`FAILED` plus the
time left when a run fails (a stalled rotor, an integrator failure): a later failure is
less bad, which gives the search a direction out of a region where every run fails.

The settings shipped for the stock unit (``vsps_toolbox/cases/tuned/<system>-<controller>
.toml``) were written by ``vsps tune ieee24 --system SYSTEM --controller ampc|vic --out
FILE``; :func:`tuned_settings` reads them.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib import resources

import tomli_w

from ..errors import ParameterError
from ..params import UnitParameters
from ..search import Dimension, SearchResult, pattern_search

__all__ = ["SPACES", "FAILED", "TuningObjective", "tune", "tuned_settings", "settings_toml"]

#: The objective of a run that fails, Hz (worse than any run that finishes).
FAILED = 100.0

#: The search space per controller: the paper's (N, Nc, p_pcc, p_i) for the AMPC (weights in
#: decades), the gains for VIC.
SPACES: dict[str, tuple[Dimension, ...]] = {
    "ampc": (Dimension("N", 10, 80, step=10, integer=True),
             Dimension("Nc", 2, 40, step=4, integer=True),
             Dimension("p_pcc", 1e2, 1e8, step=1.0, log=True),
             Dimension("p_i", 1e-4, 1e2, step=1.0, log=True)),
    "vic": (Dimension("k_vi", 0.0, 30.0, step=3.0),
            Dimension("k_d", 0.0, 20.0, step=1.5)),
}


def _settings_class(controller: str):
    from ..controllers import AMPCSettings, VICSettings

    try:
        return {"ampc": AMPCSettings, "vic": VICSettings}[controller]
    except KeyError:
        raise ParameterError(f"controller = {controller!r}: tuning applies to 'ampc' or "
                             "'vic'") from None


@dataclass(frozen=True)
class TuningObjective:
    """The tuning objective (picklable, for a process pool): one closed-loop run per call.

    Parameters
    ----------
    controller : {"ampc", "vic"}
    system : {"rts", "calibrated"}
    unit : UnitParameters, optional
    duration : float
        Simulated time, s.
    penalty : float
        Hz per unit of limit overrun.
    base : dict
        Settings held fixed (the search's coordinates override them).
    """

    controller: str
    system: str = "rts"
    unit: UnitParameters | None = None
    duration: float = 30.0
    penalty: float = 10.0
    base: tuple = ()

    def __call__(self, x: dict) -> tuple[float, dict]:
        from ..simulation import simulate
        from ..simulation.metrics import frequency_metrics, limit_utilization
        from .ieee24 import ieee24

        cls = _settings_class(self.controller)
        try:
            settings = cls.from_mapping({**dict(self.base), **x})
        except ParameterError as exc:  # e.g. Nc > N: not a valid design
            return FAILED, {"error": str(exc)}
        case = ieee24("vsps", self.controller, unit=self.unit, settings=settings,
                      system=self.system)
        from ..simulation.engine import SimulationError

        try:
            res = simulate(case.plant, case.controllers, case.scenario, self.duration,
                           progress=False)
        except SimulationError as exc:  # a stalled rotor, an unstable loop
            left = self.duration - (exc.t if exc.t is not None else 0.0)
            return FAILED + left, {"error": str(exc).splitlines()[0][:200], "failed_at_s": exc.t}
        m = frequency_metrics(res)
        lim = limit_utilization(res, case.plant.units, "vsps")
        over = 0.0
        for u, v in zip(case.plant.units, lim.values(), strict=True):
            over = max(over, v["i_r"] - 1, v["i_s"] - 1, v["u_r"] - 1,
                       (u.dfim.speed_min - v["omega_r_min"]) / u.dfim.speed_min)
        over = max(over, 0.0)
        value = m["max_deviation_hz"] + self.penalty * over
        return value, {"max_deviation_hz": m["max_deviation_hz"], "overrun": over,
                       "i_r": max(v["i_r"] for v in lim.values()),
                       "omega_r_min": min(v["omega_r_min"] for v in lim.values())}


def tune(controller: str, *, system: str = "rts", unit: UnitParameters | None = None,
         x0: dict | None = None, duration: float = 30.0, penalty: float = 10.0,
         m1: float = 2.0, m2: float = 0.5, epsilon: float = 0.05, max_evaluations: int = 60,
         executor=None, progress: bool | None = None) -> tuple[object, SearchResult]:
    """Tune a controller's settings by pattern search; returns ``(settings, search)``.

    ``x0`` defaults to the shipped (or default) settings' values of the coordinates in
    :data:`SPACES`. The returned settings are the best point's, the other fields as shipped.
    """
    cls = _settings_class(controller)
    start = tuned_settings(controller, system)
    space = SPACES[controller]
    x0 = {d.name: getattr(start, d.name) for d in space} | dict(x0 or {})
    base = tuple((k, v) for k, v in start.to_dict().items()
                 if k not in x0 and not isinstance(v, dict | list | tuple))
    obj = TuningObjective(controller, system, unit, duration, penalty, base)
    res = pattern_search(obj, x0, space, m1=m1, m2=m2, epsilon=epsilon,
                         max_evaluations=max_evaluations, executor=executor, progress=progress)
    best = cls.from_mapping({**dict(base), **{k: res.x[k] for k in x0}})
    if res.value >= FAILED:
        raise ParameterError(f"tuning {controller}: no evaluated setting gave a run that "
                             "finishes; start from other settings (x0)")
    return best, res


def settings_toml(controller: str, settings, search: SearchResult | None = None,
                  note: str = "") -> str:
    """The settings as a TOML document (``[ampc]`` or ``[vic]``), with the search's outcome
    as comments."""
    data = {k: v for k, v in settings.to_dict().items()
            if not isinstance(v, dict | list | tuple)}
    head = [f"# {controller} settings tuned by pattern search (vsps tune)"]
    if note:
        head.append(f"# {note}")
    if search is not None:
        info = search.info
        head.append(f"# objective {search.value:.6g} Hz after {search.evaluations} "
                    f"evaluations, {search.iterations} iterations "
                    f"({'converged' if search.converged else 'budget spent'}); "
                    f"max deviation {info.get('max_deviation_hz', math.nan):.6g} Hz, "
                    f"overrun {info.get('overrun', math.nan):.3g}")
    return "\n".join(head) + "\n" + tomli_w.dumps({controller: data})


def read_settings(controller: str, text: str):
    """Settings from a TOML document written by :func:`settings_toml`."""
    doc = tomllib.loads(text)
    if controller not in doc:
        raise ParameterError(f"no [{controller}] table in the settings file; tables: "
                             + ", ".join(doc))
    return _settings_class(controller).from_mapping(doc[controller])


def tuned_settings(controller: str, system: str = "rts"):
    """The settings shipped for the stock unit on ``system`` (the defaults where none are
    shipped)."""
    cls = _settings_class(controller)
    path = resources.files(__package__) / "tuned" / f"{system}-{controller}.toml"
    if not path.is_file():
        return cls()
    return read_settings(controller, path.read_text(encoding="utf-8"))
