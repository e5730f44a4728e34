"""Robustness Monte Carlo: a controller design over an uncertain plant, noisy measurements and
uncertain disturbances, as distributions.

A :class:`RobustnessStudy` names distributions (:class:`Distribution`) over the quantities of
:data:`PARAMETERS`: the **plant's** parameters (the unit's water starting time, gate rate,
hill-chart curvature and head; the grid's inertia and load damping; the battery's droop and
lag), the **measurement noise** (per signal, in its physical unit) and the **disturbance**
(its size and time, a second step and a generation trip, each with a probability). The
samples are drawn by Latin hypercube or Sobol (:mod:`scipy.stats.qmc`) from a seed: the same
seed gives the same samples, and the same results.

Each sample runs every compared controller on the **same** perturbed plant, scenario and noise
(a paired comparison). The controllers are built on the **nominal** plant (their models, the
AMPC's prediction model and its Kalman filter, the optimizer's hill chart stay nominal) and run
on the perturbed one: the model error is the controller's to cope with. Each run is assessed
as in the validation set (:func:`~vsps_toolbox.studies.validation.assess_run`: the maximum
frequency deviation, the fallbacks, every exact limit on the perturbed plant). A sample is a
task of the study runner (:func:`~vsps_toolbox.studies.runner.run`): any executor (a process
pool, a Dask client), one progress bar, a resumable store; a run that fails is a row with its
error, never a crash of the study.

:class:`Robustness` reports per controller the success rate (no error, no fallback, every
limit kept), the violation rate per limit, the distribution of the maximum deviation (median,
p5, p95, worst), the paired improvement over each controller before it in the list (median,
p5, the share of samples where it is better), the worst samples, and the rank correlation
(Spearman) of the deviation and of the improvement with each uncertain quantity.

Per-unit conventions: the parameters of :data:`PARAMETERS` are in the units they state (MW,
s, Hz, factors of the nominal value); inside, as everywhere, per unit on the machine base
(noise on ``P_e`` in pu of the unit's rated apparent power, on ``omega_pcc`` in pu of the
rated frequency).
"""

from __future__ import annotations

import math
import time
import tomllib
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ParameterError

__all__ = ["PARAMETERS", "Distribution", "RobustnessStudy", "Robustness", "robustness",
           "run_sample", "read_sample", "perturbed_case_kwargs", "sample_scenario", "EXAMPLE",
           "LIMITS"]

#: The uncertain quantities a study may name: ``(what it changes, unit, nominal value)``.
PARAMETERS: dict[str, tuple[str, str, float]] = {
    "t_w": ("the units' water starting time, as a factor of the nominal", "factor", 1.0),
    "rate_max": ("the gate's rate limit, as a factor of the nominal", "factor", 1.0),
    "k_eta": ("the hill chart's efficiency curvature k_eta, as a factor", "factor", 1.0),
    "h_0": ("the static head", "pu", 1.0),
    "inertia": ("the grid's inertia, as a factor of the nominal", "factor", 1.0),
    "d_sys": ("the grid's load damping", "pu on 100 MVA", 0.2),
    "battery_droop": ("the battery's droop r", "pu", float("nan")),
    "battery_lag_s": ("the battery's lag t_b", "s", float("nan")),
    "step_mw": ("the load step at each of buses 5, 8 and 14", "MW", 100.0),
    "step_time_s": ("the time of the load step", "s", 0.0),
    "second_probability": ("the probability of a second load step at bus 5", "1", 0.0),
    "second_mw": ("the second step's size", "MW", 50.0),
    "second_time_s": ("the second step's time", "s", 5.0),
    "trip_probability": ("the probability of a generation trip at bus 14 (a load step: the "
                         "lost unit's output)", "1", 0.0),
    "trip_mw": ("the tripped unit's output", "MW", 100.0),
    "trip_time_s": ("the trip's time", "s", 3.0),
    "noise_omega_hz": ("the standard deviation of the noise on the PCC frequency measurement",
                       "Hz", 0.0),
    "noise_p_mw": ("the standard deviation of the noise on each unit's power measurement",
                   "MW", 0.0),
    "delay_s": ("the measurement delay: each sampled controller reads what its sensors "
                "measured this long before (rounded up to a whole number of its own "
                "samples)", "s", 0.0),
    "dropout_probability": ("the probability that a sampled controller's sample is dropped "
                            "(it holds its last command and does not step)", "1", 0.0),
    "solver_failure_probability": ("the probability that the AMPC's solve fails at a step "
                                   "(its fallback acts: a fallback it causes is not a failure "
                                   "of the design)", "1", 0.0),
}
#: The quantities that are probabilities (fixed, in [0, 1]).
PROBABILITIES = ("second_probability", "trip_probability", "dropout_probability",
                 "solver_failure_probability")
#: The limits whose violation rates are reported (the keys of ``assess_run``'s ``limits``).
LIMITS = ("i_r", "i_s", "u_r", "g_rate", "omega_r", "g")


@dataclass(frozen=True)
class Distribution:
    """One uncertain quantity's distribution.

    Parameters
    ----------
    kind : {"uniform", "normal", "fixed"}
        ``uniform`` on ``[low, high]``; ``normal`` with ``mean`` and ``std`` (truncated to
        ``[low, high]`` when given); ``fixed``: ``value`` in every sample.
    low, high, mean, std, value : float, optional
        Its parameters, in the quantity's unit (:data:`PARAMETERS`).

    Raises
    ------
    ParameterError
        If ``kind`` is unknown or its parameters are missing, not finite or out of order.

    Examples
    --------
    >>> from vsps_toolbox.studies.robustness import Distribution
    >>> d = Distribution("uniform", low=0.8, high=1.2)
    >>> [round(float(v), 3) for v in d.ppf([0.0, 0.5, 1.0])]
    [0.8, 1.0, 1.2]
    >>> round(float(Distribution("normal", mean=1.0, std=0.1).ppf([0.975])[0]), 4)
    1.196
    """

    kind: str
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: float | None = None
    value: float | None = None

    def __post_init__(self) -> None:
        need = {"uniform": ("low", "high"), "normal": ("mean", "std"), "fixed": ("value",)}
        if self.kind not in need:
            raise ParameterError(f"distribution kind = {self.kind!r}: expected one of "
                                 f"{', '.join(need)}", parameter="kind", value=self.kind)
        for k in need[self.kind] + tuple(k for k in ("low", "high")
                                         if getattr(self, k) is not None):
            v = getattr(self, k)
            if v is None or isinstance(v, bool) or not isinstance(v, int | float) \
                    or not math.isfinite(v):
                raise ParameterError(f"{self.kind} distribution: {k} = {v!r} must be a finite "
                                     "number", parameter=k, value=v)
        if self.low is not None and self.high is not None and not self.low < self.high:
            raise ParameterError(f"distribution: low = {self.low!r} must be below high = "
                                 f"{self.high!r}", parameter="low", value=self.low)
        if self.kind == "normal" and not self.std > 0:
            raise ParameterError(f"normal distribution: std = {self.std!r} must be > 0",
                                 parameter="std", value=self.std)

    @property
    def random(self) -> bool:
        """Whether it varies between samples (not ``fixed``)."""
        return self.kind != "fixed"

    def ppf(self, q) -> np.ndarray:
        """The quantiles ``q`` in ``[0, 1]`` (the inverse of the distribution function).

        Parameters
        ----------
        q : array_like
            Probabilities.

        Returns
        -------
        ndarray
            The values, in the quantity's unit.
        """
        from scipy.stats import norm

        q = np.asarray(q, float)
        if self.kind == "fixed":
            return np.full(q.shape, float(self.value))
        if self.kind == "uniform":
            return self.low + q * (self.high - self.low)
        lo = -np.inf if self.low is None else norm.cdf((self.low - self.mean) / self.std)
        hi = np.inf if self.high is None else norm.cdf((self.high - self.mean) / self.std)
        a = 0.0 if self.low is None else lo
        b = 1.0 if self.high is None else hi
        p = np.clip(a + q * (b - a), 1e-12, 1.0 - 1e-12)  # truncated at low/high if given
        return self.mean + self.std * norm.ppf(p)

    def to_dict(self) -> dict:
        """The distribution as a TOML/JSON table.

        Returns
        -------
        dict
            ``dist`` and the parameters that are set.
        """
        return {k: v for k, v in (("dist", self.kind), ("low", self.low), ("high", self.high),
                                  ("mean", self.mean), ("std", self.std),
                                  ("value", self.value)) if v is not None}

    @classmethod
    def from_dict(cls, name: str, table: Mapping) -> Distribution:
        """A distribution from its table (``dist = "uniform"``, ``low``, ``high``, ...).

        Parameters
        ----------
        name : str
            The quantity it belongs to (for the error message).
        table : mapping
            ``dist`` and the parameters of that kind.

        Returns
        -------
        Distribution
        """
        if not isinstance(table, Mapping):
            raise ParameterError(f"uncertainty.{name}: expected a table (dist = ..., ...), got "
                                 f"{table!r}", parameter=name, value=table)
        extra = set(table) - {"dist", "low", "high", "mean", "std", "value"}
        if extra:
            raise ParameterError(f"uncertainty.{name}: unknown key(s) {sorted(extra)}; "
                                 "expected dist, low, high, mean, std, value",
                                 parameter=name, value=sorted(extra))
        try:
            return cls(table.get("dist", ""), table.get("low"), table.get("high"),
                       table.get("mean"), table.get("std"), table.get("value"))
        except ParameterError as exc:
            raise ParameterError(f"uncertainty.{name}: {exc}", parameter=name,
                                 value=dict(table)) from None


@dataclass(frozen=True)
class RobustnessStudy:
    """What a robustness study varies, and how its runs are made.

    Parameters
    ----------
    uncertainty : mapping of str to Distribution
        Per quantity of :data:`PARAMETERS`, its distribution (the others stay nominal).
    name : str, optional
        The study's name (default ``"robustness"``).
    system : {"rts", "calibrated"}, optional
        The test system's variant (default ``"rts"``).
    duration_s : float, optional
        Each run's length after t = 0, s (default 12; from 2 to 600).
    sampling : {"lhs", "sobol"}, optional
        Latin hypercube (default) or scrambled Sobol.
    dispatch_mw : float, optional
        Each unit's output before the disturbance, MW (default 200).

    Raises
    ------
    ParameterError
        On an unknown quantity, a duration or a sampling out of range.

    Examples
    --------
    >>> from vsps_toolbox.studies.robustness import Distribution, RobustnessStudy
    >>> st = RobustnessStudy({"t_w": Distribution("uniform", low=0.8, high=1.2)})
    >>> s = st.samples(4, seed=1)
    >>> len(s), sorted(s[0])[:3], all(0.8 <= x["t_w"] <= 1.2 for x in s)
    (4, ['battery_droop', 'battery_lag_s', 'd_sys'], True)
    >>> st.samples(4, seed=1) == s
    True
    """

    uncertainty: Mapping[str, Distribution]
    name: str = "robustness"
    system: str = "rts"
    duration_s: float = 12.0
    sampling: str = "lhs"
    dispatch_mw: float = 200.0

    def __post_init__(self) -> None:
        bad = sorted(set(self.uncertainty) - set(PARAMETERS))
        if bad:
            raise ParameterError(f"uncertainty: unknown quantit{'ies' if len(bad) > 1 else 'y'}"
                                 f" {', '.join(bad)}; expected some of {', '.join(PARAMETERS)}",
                                 parameter="uncertainty", value=bad)
        if self.system not in ("rts", "calibrated"):
            raise ParameterError(f"system = {self.system!r}: expected 'rts' or 'calibrated'",
                                 parameter="system", value=self.system)
        if not (isinstance(self.duration_s, int | float) and 2.0 <= self.duration_s <= 600.0):
            raise ParameterError(f"duration_s = {self.duration_s!r}: valid range [2, 600] s",
                                 parameter="duration_s", value=self.duration_s)
        if self.sampling not in ("lhs", "sobol"):
            raise ParameterError(f"sampling = {self.sampling!r}: expected 'lhs' or 'sobol'",
                                 parameter="sampling", value=self.sampling)
        if not (isinstance(self.dispatch_mw, int | float) and self.dispatch_mw > 0):
            raise ParameterError(f"dispatch_mw = {self.dispatch_mw!r} must be > 0 MW",
                                 parameter="dispatch_mw", value=self.dispatch_mw)
        for k in PROBABILITIES:
            d = self.uncertainty.get(k)
            if d is not None and (d.kind != "fixed" or not 0.0 <= d.value <= 1.0):
                raise ParameterError(f"uncertainty.{k}: a probability, expected dist = "
                                     "\"fixed\" with a value in [0, 1]", parameter=k,
                                     value=d.to_dict())

    @classmethod
    def from_toml(cls, path: str | Path) -> RobustnessStudy:
        """A study from its TOML file (``[study]`` and one ``[uncertainty.NAME]`` table each).

        Parameters
        ----------
        path : str or Path
            The file.

        Returns
        -------
        RobustnessStudy

        Raises
        ------
        ParameterError
            If the file cannot be read or holds an unknown key or a bad value.
        """
        try:
            data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise ParameterError(f"{path}: cannot read the study ({exc})", parameter="study",
                                 value=str(path)) from None
        return cls.from_dict(data, str(path))

    @classmethod
    def from_dict(cls, data: Mapping, where: str = "study") -> RobustnessStudy:
        """A study from its TOML data (as :meth:`to_dict` gives).

        Parameters
        ----------
        data : mapping
            ``study`` (name, system, duration_s, sampling, dispatch_mw) and ``uncertainty``.
        where : str, optional
            Where it came from, for the error messages.

        Returns
        -------
        RobustnessStudy
        """
        extra = set(data) - {"study", "uncertainty"}
        if extra:
            raise ParameterError(f"{where}: unknown table(s) {sorted(extra)}; expected [study] "
                                 "and [uncertainty.NAME]", parameter="study", value=sorted(extra))
        head = dict(data.get("study", {}))
        known = {"name", "system", "duration_s", "sampling", "dispatch_mw"}
        if set(head) - known:
            raise ParameterError(f"{where}: [study] has unknown key(s) "
                                 f"{sorted(set(head) - known)}; expected {sorted(known)}",
                                 parameter="study", value=sorted(set(head) - known))
        unc = {k: Distribution.from_dict(k, v) for k, v in data.get("uncertainty", {}).items()}
        return cls(unc, **head)

    def to_dict(self) -> dict:
        """The study as TOML/JSON data.

        Returns
        -------
        dict
            ``study`` (its options) and ``uncertainty`` (one table per quantity): what
            :meth:`from_dict` reads.
        """
        return {"study": {"name": self.name, "system": self.system,
                          "duration_s": float(self.duration_s), "sampling": self.sampling,
                          "dispatch_mw": float(self.dispatch_mw)},
                "uncertainty": {k: d.to_dict() for k, d in self.uncertainty.items()}}

    @property
    def random(self) -> list[str]:
        """The quantities that vary between samples, in :data:`PARAMETERS`' order."""
        return [k for k in PARAMETERS if k in self.uncertainty and self.uncertainty[k].random]

    def nominal(self) -> dict[str, float]:
        """Every quantity at its nominal value.

        Returns
        -------
        dict of str to float
            Per quantity of :data:`PARAMETERS`, its nominal value (the battery's from the
            test system's variant).
        """
        from ..cases.ieee24 import ieee24_grid

        out = {k: v[2] for k, v in PARAMETERS.items()}
        bat = next(g for g in ieee24_grid(system=self.system).groups if g.name == "battery")
        out["battery_droop"] = float(bat.value("r"))
        out["battery_lag_s"] = float(bat.value("t_b"))
        return out

    def samples(self, n: int, seed: int = 0) -> list[dict[str, float]]:
        """``n`` samples: every quantity of :data:`PARAMETERS` per sample, the uncertain ones
        drawn (Latin hypercube or Sobol over the uncertain ones and one uniform per event
        with a probability), the others nominal.

        Parameters
        ----------
        n : int
            Samples, 1 to 100 000.
        seed : int, optional
            The generator's seed (default 0): the same seed gives the same samples.

        Returns
        -------
        list of dict
            Per sample, each quantity's value, plus ``second`` and ``trip`` (0 or 1: whether
            the event happens).
        """
        from scipy.stats import qmc

        if isinstance(n, bool) or not isinstance(n, int | np.integer) or not 1 <= n <= 100_000:
            raise ParameterError(f"samples = {n!r}: valid range 1 to 100000", parameter="samples",
                                 value=n)
        names = self.random
        d = len(names) + 2  # and one uniform each for the events' occurrence
        engine = (qmc.LatinHypercube(d, seed=seed) if self.sampling == "lhs"
                  else qmc.Sobol(d, scramble=True, seed=seed))
        with np.errstate(all="ignore"):
            import warnings

            with warnings.catch_warnings():  # Sobol warns for a count that is no power of 2
                warnings.simplefilter("ignore")
                U = engine.random(int(n))
        base = self.nominal()
        for k, dist in self.uncertainty.items():
            if not dist.random:
                base[k] = float(dist.value)
        out = []
        for row in U:
            s = dict(base)
            for j, k in enumerate(names):
                s[k] = float(self.uncertainty[k].ppf(row[j]))
            s["second"] = float(row[-2] < s["second_probability"])
            s["trip"] = float(row[-1] < s["trip_probability"])
            out.append(s)
        return out


def _checked(sample: Mapping[str, float]) -> None:
    """A drawn sample's values inside their physical ranges (a clear error otherwise)."""
    positive = ("t_w", "rate_max", "k_eta", "h_0", "inertia", "battery_droop", "battery_lag_s")
    for k in positive:
        if not sample.get(k, 1.0) > 0:
            raise ParameterError(f"sample: {k} = {sample[k]!r} must be > 0 (narrow its "
                                 "distribution)", parameter=k, value=sample[k])
    for k in ("d_sys", "noise_omega_hz", "noise_p_mw", "step_time_s", "second_time_s",
              "trip_time_s", "delay_s"):  # a record older than a quantity lacks it: nominal
        if not sample.get(k, 0.0) >= 0:
            raise ParameterError(f"sample: {k} = {sample[k]!r} must be >= 0", parameter=k,
                                 value=sample[k])


def perturbed_case_kwargs(sample: Mapping[str, float], system: str = "rts",
                          dispatch_mw: float = 200.0) -> dict:
    """The keyword arguments of :func:`~vsps_toolbox.cases.ieee24` of a sample's **plant**:
    the stock unit with the sample's water starting time, gate rate, hill chart and head, the
    grid with its inertia, damping and battery.

    Parameters
    ----------
    sample : mapping
        One of :meth:`RobustnessStudy.samples`.
    system : str, optional
        The test system's variant.
    dispatch_mw : float, optional
        Each unit's output before the disturbance, MW.

    Returns
    -------
    dict
        ``unit``, ``grid_change``, ``load_step_mw``, ``dispatch_mw``, ``system``.

    Examples
    --------
    >>> from vsps_toolbox.studies.robustness import RobustnessStudy, perturbed_case_kwargs
    >>> kw = perturbed_case_kwargs({**RobustnessStudy({}).nominal(), "t_w": 1.2})
    >>> round(kw["unit"].hydraulics.t_w, 3), kw["grid_change"].inertia_factor
    (1.548, 1.0)
    """
    from ..models.grid import GridChange
    from ..params import load_unit

    _checked(sample)
    base = load_unit("paper-250MW")
    d = base.to_dict()
    unit = base.replace(t_w=d["hydraulics"]["t_w"] * sample["t_w"],
                        rate_max=d["servo"]["rate_max"] * sample["rate_max"],
                        k_eta=d["turbine"]["k_eta"] * sample["k_eta"], h_0=sample["h_0"])
    change = GridChange("robustness", "a robustness sample",
                        {"battery": {"params": {"r": sample["battery_droop"],
                                                "t_b": sample["battery_lag_s"]}}},
                        d_sys=sample["d_sys"], inertia_factor=sample["inertia"])
    return {"unit": unit, "grid_change": change, "load_step_mw": sample["step_mw"],
            "dispatch_mw": dispatch_mw, "system": system}


def sample_scenario(sample: Mapping[str, float]):
    """The sample's disturbance: the load steps at buses 5, 8 and 14 at ``step_time_s``, the
    second step at bus 5 and the trip (a step of the lost output at bus 14) when they happen.

    Parameters
    ----------
    sample : mapping
        One of :meth:`RobustnessStudy.samples`.

    Returns
    -------
    Scenario
        Its load steps.

    Examples
    --------
    >>> from vsps_toolbox.studies.robustness import RobustnessStudy, sample_scenario
    >>> s = {**RobustnessStudy({}).nominal(), "trip": 1.0, "second": 0.0}
    >>> [(e.t, e.mw, e.bus) for e in sample_scenario(s).events]
    [(0.0, 100.0, 5), (0.0, 100.0, 8), (0.0, 100.0, 14), (3.0, 100.0, 14)]
    """
    from ..simulation import LoadStep, Scenario

    t0, mw = float(sample["step_time_s"]), float(sample["step_mw"])
    ev = [LoadStep(t0, mw, bus) for bus in (5, 8, 14)]
    name = f"+{3 * mw:.4g} MW at t = {t0:.3g} s"
    if sample.get("second"):
        ev.append(LoadStep(float(sample["second_time_s"]), float(sample["second_mw"]), 5))
        name += f", +{sample['second_mw']:.4g} MW at {sample['second_time_s']:.3g} s"
    if sample.get("trip"):
        ev.append(LoadStep(float(sample["trip_time_s"]), float(sample["trip_mw"]), 14))
        name += f", trip of {sample['trip_mw']:.4g} MW at {sample['trip_time_s']:.3g} s"
    return Scenario(name, tuple(ev))


def _noise(sample: Mapping[str, float], plant, seed: int):
    from ..simulation import Noise

    std = {}
    if sample["noise_omega_hz"] > 0:
        std["omega_pcc"] = sample["noise_omega_hz"] / plant.frequency_hz
    if sample["noise_p_mw"] > 0:
        for i, u in enumerate(plant.units):
            std[f"P_e[{i + 1}]"] = sample["noise_p_mw"] / u.unit.rated_apparent_power_mva
    return Noise(std, seed=seed) if std else None


def _inject_faults(controllers, sample: Mapping[str, float], seed: int) -> dict:
    """Dropped samples and failed QP solves, drawn per controller and step from generators
    seeded by ``seed`` (the same in every run of the sample); returns the counters the run
    fills (``dropped``, ``injected_failures``)."""
    p_drop = float(sample.get("dropout_probability", 0.0))
    p_fail = float(sample.get("solver_failure_probability", 0.0))
    delay = float(sample.get("delay_s", 0.0))
    count = {"dropped": 0, "injected_failures": 0}
    for j, c in enumerate(controllers):
        if delay > 0:
            seen: list = []  # (t, y) of the samples so far

            def delayed(t, y, step=c.step, seen=seen):
                seen.append((t, dict(y)))
                # the latest measurement at least `delay` old (the first one until then)
                k = max((i for i, (ti, _) in enumerate(seen) if ti <= t - delay + 1e-9),
                        default=0)
                del seen[:k]  # older ones are not needed again
                return step(t, seen[0][1])

            c.step = delayed
        if p_drop > 0:
            rng = np.random.default_rng([seed, j, 1])
            step, last = c.step, {}

            def dropped(t, y, step=step, last=last, rng=rng):
                if last and rng.random() < p_drop:
                    count["dropped"] += 1
                    return dict(last)  # the sample is lost: the command is held
                last.clear()
                last.update(step(t, y))
                return dict(last)

            c.step = dropped
        solve = getattr(c, "_iterate", None)  # the AMPC's QPs of one step
        if p_fail > 0 and solve is not None:
            rng_f = np.random.default_rng([seed, j, 2])

            def failing(*args, solve=solve, rng=rng_f):
                if rng.random() < p_fail:
                    count["injected_failures"] += 1
                    return None, "injected failure"
                return solve(*args)

            c._iterate = failing
    return count


def run_sample(sample: Mapping[str, float], controllers: Sequence[str], *,
               system: str = "rts", duration_s: float = 12.0, dispatch_mw: float = 200.0,
               seed: int = 0, keep=None) -> dict:
    """Every controller on one sample's perturbed plant, scenario and noise (paired).

    Parameters
    ----------
    sample : mapping
        One of :meth:`RobustnessStudy.samples`.
    controllers : sequence of str
        Registered controller names (``"fsps"``, ``"vic"``, ``"ampc"``, ...).
    system : str, optional
        The test system's variant.
    duration_s : float, optional
        The runs' length, s.
    dispatch_mw : float, optional
        Each unit's output before the disturbance, MW.
    seed : int, optional
        The noise's seed (the same for every controller of the sample).
    keep : dict, optional
        If given, filled with each controller's ``(case, controllers, result)`` (for a
        replay's figures and the tests).

    Returns
    -------
    dict
        Per controller the record of
        :func:`~vsps_toolbox.studies.validation.assess_run` plus ``success`` (no error, no
        fallback, every limit kept) and ``wall_s``, or ``error`` (with ``success`` False).

    Examples
    --------
    The nominal plant with 1 mHz of noise on the frequency, FSPS and VIC over 3 s:

    >>> from vsps_toolbox.studies.robustness import RobustnessStudy, run_sample
    >>> s = {**RobustnessStudy({}).nominal(), "noise_omega_hz": 1e-3}
    >>> r = run_sample(s, ["fsps", "vic"], duration_s=3.0)
    >>> r["vic"]["success"], r["vic"]["max_deviation_hz"] < r["fsps"]["max_deviation_hz"]
    (True, True)
    """
    from ..cases.ieee24 import ieee24
    from ..controllers import registry
    from ..simulation import simulate
    from .tuning import tuned_settings
    from .validation import assess_run

    kw = perturbed_case_kwargs(sample, system, dispatch_mw)
    scenario = sample_scenario(sample)
    out: dict = {}
    for name in controllers:
        tic = time.perf_counter()
        try:
            spec = registry.get(name)
            st = tuned_settings(name, system) if spec.settings is not None else None
            # the controllers see the nominal plant; the run is on the perturbed one
            nominal = ieee24(spec.plant_kind, name, settings=st, system=system,
                             dispatch_mw=dispatch_mw)
            true = ieee24(spec.plant_kind, name, settings=st, **kw)
            faults = _inject_faults(nominal.controllers, sample, seed)
            res = simulate(true.plant, nominal.controllers, scenario, float(duration_s),
                           noise=_noise(sample, true.plant, seed), progress=False)
            rec = assess_run(res, true, event_t=float(sample["step_time_s"]))
            rec.update(faults)
            # a fallback an injected failure caused is the fault's, not the design's
            rec["own_fallbacks"] = max(rec["fallbacks"] - faults["injected_failures"], 0)
            rec["success"] = bool(rec["own_fallbacks"] == 0 and rec.get("limits_kept", True))
            if keep is not None:
                keep[name] = (true, nominal.controllers, res)
        except Exception as exc:  # noqa: BLE001 - a sample may defeat a controller: a row
            rec = {"error": f"{type(exc).__name__}: {str(exc).splitlines()[0][:200]}",
                   "success": False}
        rec["wall_s"] = time.perf_counter() - tic
        out[name] = rec
    return out


def _noise_seed(seed: int, index: int) -> int:
    """The noise's seed of sample ``index`` of a study seeded ``seed``."""
    return int(seed) * 100_003 + int(index)


def read_sample(path: str | Path) -> dict:
    """A sample's replay file (:meth:`Robustness.write_worst`).

    Parameters
    ----------
    path : str or Path
        The file (``DIR/sample-17.toml``).

    Returns
    -------
    dict
        ``index``, ``controllers``, ``options`` (the keyword arguments of
        :func:`run_sample`), ``sample`` and ``result`` (the stored record).

    Raises
    ------
    ParameterError
        If the file cannot be read or lacks a table.

    Examples
    --------
    >>> from vsps_toolbox.studies.robustness import read_sample
    >>> try:
    ...     read_sample("no-such-sample.toml")
    ... except ValueError as exc:  # a ParameterError
    ...     print(str(exc)[:48])
    no-such-sample.toml: cannot read the sample ([Er
    """
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ParameterError(f"{path}: cannot read the sample ({exc})", parameter="replay",
                             value=str(path)) from None
    missing = [k for k in ("controllers", "options", "sample") if k not in data]
    if missing:
        raise ParameterError(f"{path}: not a sample file (no {', '.join(missing)})",
                             parameter="replay", value=str(path))
    sample = {**RobustnessStudy({}).nominal(), "second": 0.0, "trip": 0.0, **data["sample"]}
    return {**data, "sample": sample, "index": data.get("index")}


def _task(index: int, sample: dict, controllers: tuple, system: str, duration_s: float,
          dispatch_mw: float, seed: int) -> dict:
    res = run_sample(sample, controllers, system=system, duration_s=duration_s,
                     dispatch_mw=dispatch_mw, seed=_noise_seed(seed, index))
    for r in res.values():
        r.pop("wall_s", None)  # the record is the same whatever the machine
    return {"index": index, "sample": sample, "runs": res}


def _violations(rec: dict, plant_units) -> dict[str, bool]:
    lim = rec.get("limits")
    if not lim:
        return {}
    tol = 1e-6
    u = plant_units
    return {"i_r": lim["i_r"] > 1 + tol, "i_s": lim["i_s"] > 1 + tol, "u_r": lim["u_r"] > 1 + tol,
            "g_rate": lim["g_rate"] > 1 + tol,
            "omega_r": lim["omega_r_min"] < u["speed_min"] - tol
            or lim["omega_r_max"] > u["speed_max"] + tol,
            "g": lim["g_min"] < u["g_min"] - tol or lim["g_max"] > u["g_max"] + tol}


def _rank(xs, ys) -> float | None:
    """Spearman's rank correlation of the pairs where ``y`` is known (None below three
    pairs or for a constant side)."""
    from scipy.stats import spearmanr

    pairs = [(x, y) for x, y in zip(xs, ys, strict=True) if y is not None]
    if len(pairs) < 3 or len({p[0] for p in pairs}) < 2 or len({p[1] for p in pairs}) < 2:
        return None
    return float(spearmanr(*zip(*pairs, strict=True)).statistic)


def _num(v, w: int = 8, p: int = 4) -> str:
    return f"{v:>{w}.{p}f}" if v is not None else f"{'-':>{w}}"


def _pct(values, q) -> float | None:
    v = [x for x in values if x is not None and math.isfinite(x)]
    return float(np.percentile(v, q)) if v else None


@dataclass
class Robustness:
    """The outcome of :func:`robustness`: one row per sample, and its report.

    Parameters
    ----------
    study : RobustnessStudy
        What was varied.
    controllers : list of str
        The compared controllers (the references first).
    seed : int
        The samples' seed.
    rows : list of dict
        Per sample: ``index``, ``sample`` (every quantity) and ``runs`` (per controller the
        record of :func:`run_sample`).
    wall_time_s : float, optional
        Wall-clock time of the run, s.

    Examples
    --------
    >>> from vsps_toolbox.studies.robustness import Robustness, RobustnessStudy
    >>> r = Robustness(RobustnessStudy({}), ["fsps"], 0, [])
    >>> r.report()["samples"], r.FILES[0]
    (0, 'robustness.json')
    """

    study: RobustnessStudy
    controllers: list[str]
    seed: int
    rows: list[dict]
    wall_time_s: float | None = None

    #: What :meth:`write` puts in its folder.
    FILES = ("robustness.json", "robustness.txt", "robustness.png")

    def report(self) -> dict:
        """The study's statistics (the JSON record's ``report``).

        Returns
        -------
        dict
            ``samples``; per controller (``controllers``): ``success_rate``, ``error_rate``,
            ``violation_rate`` per limit (of :data:`LIMITS`), ``max_deviation_hz``
            (``median``, ``p5``, ``p95``, ``worst``), ``improvement_over`` per controller
            before it in the list (in percent of that one's deviation: ``median``, ``p5``,
            ``better_share``), ``worst_samples`` (the indices of the three largest deviations)
            ``lowest_speed_pu`` (the lowest rotor speed of any sample, pu; None without
            variable-speed units), ``still_falling_share`` (the samples whose largest
            deviation is in the run's last 0.1 s: the frequency still falls, the disturbance
            exceeding what the grid recovers within the run) and ``sensitivity`` (per
            uncertain quantity, Spearman's rank correlation with it of the deviation
            (``deviation``), of the improvement over the first reference (``improvement``)
            and of the lowest rotor speed (``lowest_speed``)).
        """
        from ..params import load_unit

        d = load_unit("paper-250MW").to_dict()
        lims = {"speed_min": d["dfim"]["speed_min"], "speed_max": d["dfim"]["speed_max"],
                "g_min": d["servo"]["g_min"], "g_max": d["servo"]["g_max"]}
        n = len(self.rows)
        refs = list(self.controllers)  # each controller against every one before it
        dev = {c: [r["runs"][c].get("max_deviation_hz") for r in self.rows]
               for c in self.controllers}
        out: dict = {"samples": n, "controllers": {}}
        for c in self.controllers:
            runs = [r["runs"][c] for r in self.rows]
            ok = [x for x in runs if "error" not in x]
            viol = {k: 0 for k in LIMITS}
            counted = 0
            for x in ok:
                v = _violations(x, lims)
                if v:
                    counted += 1
                    for k in LIMITS:
                        viol[k] += bool(v[k])
            dv = [x for x in dev[c] if x is not None]
            rec = {"success_rate": sum(bool(x.get("success")) for x in runs) / n if n else None,
                   "error_rate": (n - len(ok)) / n if n else None,
                   "fallback_rate": (sum(x.get("own_fallbacks", x.get("fallbacks", 0)) > 0
                                         for x in ok) / n if n else None),
                   "violation_rate": {k: (viol[k] / counted if counted else None)
                                      for k in LIMITS},
                   "max_deviation_hz": {"median": _pct(dv, 50), "p5": _pct(dv, 5),
                                        "p95": _pct(dv, 95),
                                        "worst": max(dv) if dv else None}}
            order = sorted((i for i, x in enumerate(dev[c]) if x is not None),
                           key=lambda i: -dev[c][i])
            rec["worst_samples"] = [self.rows[i]["index"] for i in order[:3]]
            rec["improvement_over"] = {}
            for ref in refs[:refs.index(c)]:  # the controllers before it in the list
                imp = [100.0 * (a - b) / a for a, b in zip(dev[ref], dev[c], strict=True)
                       if a is not None and b is not None and a > 0]
                rec["improvement_over"][ref] = {
                    "median": _pct(imp, 50), "p5": _pct(imp, 5),
                    "better_share": (sum(x > 0 for x in imp) / len(imp)) if imp else None}
            lowest = [x.get("limits", {}).get("omega_r_min") for x in runs]
            rec["lowest_speed_pu"] = min((v for v in lowest if v is not None), default=None)
            # the largest deviation in the run's last 0.1 s: the frequency still falls (the
            # disturbance exceeds what the grid's reserve recovers within the run)
            end = float(self.study.duration_s) - 0.1
            rec["still_falling_share"] = (sum(x.get("time_s", 0.0) >= end for x in ok) / n
                                          if n else None)
            sens = {}
            for k in self.study.random:
                xs = [r["sample"][k] for r in self.rows]
                entry = {"deviation": _rank(xs, dev[c]), "improvement": None,
                         "lowest_speed": _rank(xs, lowest)}
                if refs and refs[0] != c:
                    imp = [100.0 * (a - b) / a if a is not None and b is not None and a > 0
                           else None for a, b in zip(dev[refs[0]], dev[c], strict=True)]
                    entry["improvement"] = _rank(xs, imp)
                sens[k] = entry
            rec["sensitivity"] = dict(sorted(sens.items(), key=lambda kv: -abs(
                kv[1]["deviation"] if kv[1]["deviation"] is not None else 0.0)))
            out["controllers"][c] = rec
        return out

    def to_dict(self) -> dict:
        """The JSON record (schema ``vsps_toolbox/studies/robustness.schema.json``).

        Returns
        -------
        dict
            ``schema``, ``study``, ``controllers``, ``seed``, ``wall_time_s``, ``report``
            (:meth:`report`) and ``rows``.
        """
        return {"schema": "vsps-robustness/1", "study": self.study.to_dict(),
                "controllers": list(self.controllers), "seed": int(self.seed),
                "wall_time_s": self.wall_time_s, "report": self.report(), "rows": self.rows}

    def table(self) -> str:
        """The report as text.

        Returns
        -------
        str
            A header line, then one line per controller: success and error rates, the
            deviation's median, p95 and worst, the paired improvements.
        """
        rep = self.report()
        lines = [f"robustness study {self.study.name!r}: {rep['samples']} samples, seed "
                 f"{self.seed}, {', '.join(self.study.random) or 'nothing'} uncertain",
                 f"{'controller':<10} {'success':>8} {'errors':>7} {'median Hz':>10} "
                 f"{'p95 Hz':>8} {'worst Hz':>9}  improvement (median %, better share)"]
        for c, r in rep["controllers"].items():
            m = r["max_deviation_hz"]
            imp = ", ".join(f"over {k}: {v['median']:.1f} % ({v['better_share']:.0%})"
                            for k, v in r["improvement_over"].items()
                            if v["median"] is not None)
            lines.append(f"{c:<10} {r['success_rate']:>8.1%} {r['error_rate']:>7.1%} "
                         f"{_num(m['median'], 10)} {_num(m['p95'])} {_num(m['worst'], 9)}  {imp}")
        return "\n".join(lines)

    def figure(self):
        """The study in three panels.

        Returns
        -------
        matplotlib.figure.Figure
            The CDF of the maximum deviation per controller (Hz, p95 marked), the last
            controller's paired improvement over the references (histogram, %) and its
            sensitivity ranking (Spearman's rank correlations).
        """
        import matplotlib.pyplot as plt

        rep = self.report()
        fig, ax = plt.subplots(1, 3, figsize=(13, 3.8), layout="constrained")
        for c in self.controllers:
            v = np.sort([r["runs"][c]["max_deviation_hz"] for r in self.rows
                         if r["runs"][c].get("max_deviation_hz") is not None])
            if len(v):
                ax[0].step(v, np.arange(1, len(v) + 1) / len(v), where="post", label=c)
                p95 = rep["controllers"][c]["max_deviation_hz"]["p95"]
                ax[0].plot([p95], [0.95], "k.", ms=5)
        ax[0].set(xlabel="maximum frequency deviation (Hz)", ylabel="share of samples",
                  title="deviation CDF (dots: p95)")
        ax[0].legend()
        last = self.controllers[-1]
        refs = list(self.controllers[:-1])  # the controllers before the last
        for ref in refs:
            imp = [100.0 * (r["runs"][ref]["max_deviation_hz"] - r["runs"][last]
                            ["max_deviation_hz"]) / r["runs"][ref]["max_deviation_hz"]
                   for r in self.rows if r["runs"][ref].get("max_deviation_hz")
                   and r["runs"][last].get("max_deviation_hz") is not None]
            if imp:
                ax[1].hist(imp, bins=20, alpha=0.6, label=f"over {ref}")
        ax[1].axvline(0.0, color="k", lw=0.8)
        ax[1].set(xlabel=f"{last}'s improvement (% of the reference's deviation)",
                  ylabel="samples", title="paired improvement")
        if refs:
            ax[1].legend()
        sens = rep["controllers"][last]["sensitivity"]
        names = list(sens)[::-1]
        ax[2].barh(names, [sens[k]["deviation"] or 0.0 for k in names])
        ax[2].axvline(0.0, color="k", lw=0.8)
        ax[2].set(xlabel="Spearman rank correlation with the deviation", xlim=(-1, 1),
                  title=f"sensitivity ({last})")
        return fig

    def worst_files(self) -> list[str]:
        """The file names of the worst samples (each controller's three largest deviations,
        in the order of the controllers): ``sample-17.toml``, ...

        Returns
        -------
        list of str
            The names, without a folder.
        """
        rep = self.report()["controllers"]
        idx = list(dict.fromkeys(i for c in self.controllers for i in rep[c]["worst_samples"]))
        return [f"sample-{i}.toml" for i in idx]

    def sample_file(self, index: int) -> dict:
        """Sample ``index``'s replay file as TOML data (what :func:`read_sample` reads): the
        sample, the controllers, the run's options with the noise's seed, and the stored
        maximum deviation and success of each controller.

        Parameters
        ----------
        index : int
            The sample's index in the study.

        Returns
        -------
        dict
            ``index``, ``study``, ``controllers``, ``options``, ``sample``, ``result``.
        """
        row = next(r for r in self.rows if r["index"] == index)
        result = {c: {"max_deviation_hz": float(v["max_deviation_hz"]),
                      "success": bool(v["success"])} if "error" not in v else
                  {"error": v["error"], "success": False} for c, v in row["runs"].items()}
        return {"index": int(index), "study": self.study.name,
                "controllers": list(self.controllers),
                "options": {"system": self.study.system,
                            "duration_s": float(self.study.duration_s),
                            "dispatch_mw": float(self.study.dispatch_mw),
                            "seed": _noise_seed(self.seed, index)},
                "sample": {k: float(v) for k, v in {**self.study.nominal(), "second": 0.0,
                                                     "trip": 0.0, **row["sample"]}.items()},
                "result": result}

    def write_worst(self, out: str | Path, *, overwrite: bool = False, outputs=None
                    ) -> list[Path]:
        """Write the worst samples' replay files (:meth:`worst_files`) to ``out``.

        Parameters
        ----------
        out : str or Path
            The folder.
        overwrite : bool, optional
            Replace existing files (default False).
        outputs : OutputSet, optional
            Add the files to this set instead of committing them here.

        Returns
        -------
        list of pathlib.Path
            The files written.
        """
        import tomli_w

        from ..params import OutputSet

        def write(staged):
            for d, path in staged.items():
                text = tomli_w.dumps(self.sample_file(int(d.stem.split("-")[1])))
                path.write_text(text, encoding="utf-8")

        return OutputSet.written([Path(out) / name for name in self.worst_files()], write,
                                 overwrite=overwrite, outputs=outputs)

    def write(self, out: str | Path | None, *, json_file: str | Path | None = None,
              overwrite: bool = False, outputs=None) -> list[Path]:
        """Write the record, the table and the figure (:attr:`FILES`), all or nothing.

        Parameters
        ----------
        out : str or Path or None
            The folder of :attr:`FILES` (None: none of them).
        json_file : str or Path, optional
            The record as JSON elsewhere as well (default None).
        overwrite : bool, optional
            Replace existing files (default False: refuse them).
        outputs : OutputSet, optional
            Add the files to this set instead of committing them here.

        Returns
        -------
        list of pathlib.Path
            The destinations.
        """
        import json

        from ..params import OutputSet
        from .validation import _write_record

        dests = ([Path(out) / n for n in self.FILES] if out is not None else []) + \
            ([Path(json_file)] if json_file else [])
        text = json.dumps(self.to_dict(), indent=1, default=float)
        return OutputSet.written(dests, lambda staged: _write_record(
            staged, text, self.table, self.figure), overwrite=overwrite, outputs=outputs)


def robustness(study: RobustnessStudy, samples: int, *, seed: int = 0,
               controllers: Sequence[str] | None = None,
               executor: Executor | None = None, progress: bool | None = None,
               store: str | Path | None = None) -> Robustness:
    """Run a robustness study: ``samples`` samples, every controller on each.

    Parameters
    ----------
    study : RobustnessStudy
        What varies.
    samples : int
        How many samples (1 to 100 000).
    seed : int, optional
        The seed of the samples and of the noise (default 0).
    controllers : sequence of str, optional
        Registered controller names, each compared with every one before it (default None:
        the paper's comparison, the case study's, the fixed-speed reference first).
    executor : Executor, optional
        A process pool or a Dask client (default: serial in this process).
    progress : bool, optional
        A progress bar unless False.
    store : str or Path, optional
        A folder that keeps each sample's result as it comes: run again with it and a killed
        study computes only the samples it lacks.

    Returns
    -------
    Robustness
        The rows in the samples' order, whatever order they finished in.

    Raises
    ------
    ParameterError
        On an unknown controller or a bad sample count.

    Examples
    --------
    Two samples of the water starting time, FSPS against VIC over 3 s:

    >>> from vsps_toolbox.studies.robustness import Distribution, RobustnessStudy, robustness
    >>> st = RobustnessStudy({"t_w": Distribution("uniform", low=0.8, high=1.2)},
    ...                      duration_s=3.0)
    >>> r = robustness(st, 2, controllers=("fsps", "vic"), progress=False)
    >>> rep = r.report()["controllers"]
    >>> rep["vic"]["success_rate"], rep["vic"]["improvement_over"]["fsps"]["better_share"]
    (1.0, 1.0)
    """
    from ..controllers import registry
    from .case_study import study_controllers
    from .runner import StudyStore, Task, run

    names = (study_controllers(None) if controllers is None
             else list(dict.fromkeys(controllers)))
    if not names:
        raise ParameterError("controllers: name at least one", parameter="controllers",
                             value=list(controllers))
    for c in names:
        registry.get(c)  # an unknown name is a clear error here, not in every sample
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ParameterError(f"seed = {seed!r}: expected an integer >= 0", parameter="seed",
                             value=seed)
    drawn = study.samples(samples, seed)
    for s in drawn:
        _checked(s)
    tasks = [Task(f"sample-{i}", _task, (i, s, tuple(names), study.system,
                                         float(study.duration_s), float(study.dispatch_mw),
                                         int(seed)))
             for i, s in enumerate(drawn)]
    st = None
    if store is not None:
        st = StudyStore(store, {"kind": "robustness", "study": study.to_dict(),
                                "controllers": names, "seed": int(seed),
                                "keys": [t.key for t in tasks]})
    tic = time.perf_counter()
    def running(done: list) -> dict:
        """The progress bar's postfix: each controller's success rate so far."""
        return {c: f"{sum(d['runs'][c]['success'] for d in done) / len(done):.0%}"
                for c in names} if done else {}

    res = run(tasks, executor=executor, progress=progress, desc="robustness", store=st,
              cache=False, postfix=running)
    rows = [res[t.key] for t in tasks]
    return Robustness(study, names, int(seed), rows, wall_time_s=time.perf_counter() - tic)


#: The shipped example study (``vsps robustness --example``): the model error a unit's
#: commissioning tests leave (water starting time +-20 %, gate rate +-20 %, the hill chart's
#: curvature +-20 %, the head +-5 %), the grid's inertia (+-25 %) and damping, the battery's
#: droop and lag, sensor noise (1 mHz on the frequency, 1 MW on each unit's power), a
#: disturbance of 70 to 130 MW per bus between 0 and 1 s, a trip of 50 to 150 MW in one sample
#: of five, one sample in a hundred dropped and one QP solve of the AMPC in a hundred failed.
EXAMPLE = RobustnessStudy({
    "t_w": Distribution("uniform", low=0.8, high=1.2),
    "rate_max": Distribution("uniform", low=0.8, high=1.2),
    "k_eta": Distribution("uniform", low=0.8, high=1.2),
    "h_0": Distribution("uniform", low=0.95, high=1.05),
    "inertia": Distribution("uniform", low=0.75, high=1.25),
    "d_sys": Distribution("uniform", low=0.1, high=0.3),
    "battery_droop": Distribution("uniform", low=0.015, high=0.03),
    "battery_lag_s": Distribution("uniform", low=0.01, high=0.1),
    "step_mw": Distribution("uniform", low=70.0, high=130.0),
    "step_time_s": Distribution("uniform", low=0.0, high=1.0),
    "trip_probability": Distribution("fixed", value=0.2),
    "trip_mw": Distribution("uniform", low=50.0, high=150.0),
    "trip_time_s": Distribution("uniform", low=2.0, high=6.0),
    "noise_omega_hz": Distribution("fixed", value=1e-3),
    "noise_p_mw": Distribution("fixed", value=1.0),
    "dropout_probability": Distribution("fixed", value=0.01),
    "solver_failure_probability": Distribution("fixed", value=0.01),
}, name="example", duration_s=12.0)

