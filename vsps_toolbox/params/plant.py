"""Parameter tables of the nonlinear plant (issue 3): servo, hydraulics, turbine, shaft,
converter, governors. Each is an optional table of the unit file; a table that is absent takes
the documented defaults below (their sources: docs/models.md, "Sources of the models and the stock values").
All values per unit on the machine base unless a unit is given.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ParameterError
from .specs import Spec, param

__all__ = ["ServoParameters", "HydraulicParameters", "TurbineParameters", "ShaftParameters",
           "ConverterParameters", "FSPSParameters", "SpeedGovernorParameters", "PLANT_TABLES"]


def _pos(unit: str, meaning: str, high: float = 1e3) -> Spec:
    return Spec(unit, meaning, 0.0, high, high_open=False)


@dataclass(frozen=True)
class ServoParameters:
    """Guide-vane servo: velocity lag ``k_a/(t_a s + 1)`` on the gate error, rate and travel limits
    (Sandia SAND2022-12375: 5/(0.05 s + 1), +-0.1 pu/s, [0.075, 1.2])."""

    k_a: float = param(_pos("1/s", "servo gain (gate velocity per gate error)"), 5.0)
    t_a: float = param(_pos("s", "servo velocity lag"), 0.05)
    rate_max: float = param(_pos("pu/s", "gate rate limit (both directions)"), 0.1)
    g_min: float = param(Spec("pu", "lowest gate opening", 0.0, 2.0, low_open=False), 0.075)
    g_max: float = param(_pos("pu", "highest gate opening", 2.0), 1.2)

    def __post_init__(self) -> None:
        if self.g_min >= self.g_max:
            raise ParameterError(f"[servo] g_min = {self.g_min:g} must be below g_max = "
                                 f"{self.g_max:g}")


@dataclass(frozen=True)
class HydraulicParameters:
    """Rigid water column on a shared penstock (common-conduit form, assumed; docs/models.md, "Sources")."""

    t_w: float = param(_pos("s", "water starting time of the unit's own tunnel"), 1.29)
    t_wc: float = param(Spec("s", "water starting time of the shared conduit", 0.0, 100.0,
                             low_open=False, high_open=False), 0.43)
    f_p: float = param(Spec("pu", "head loss coefficient of the unit's tunnel, h_loss = f_p q^2",
                            0.0, 1.0, low_open=False, high_open=False), 0.02)
    f_pc: float = param(Spec("pu", "head loss coefficient of the shared conduit", 0.0, 1.0,
                             low_open=False, high_open=False), 0.0)
    h_0: float = param(Spec("pu", "static head", 0.3, 1.5, high_open=False), 1.0)
    a_t: float = param(_pos("", "turbine gain A_t (gate to net gate)"), 1.0)
    q_nl: float = param(Spec("pu", "no-load flow", 0.0, 0.5, low_open=False), 0.0)


@dataclass(frozen=True)
class TurbineParameters:
    """Pump-turbine efficiency surface (assumed, smooth, optimum on the optimal-point law)."""

    d_t: float = param(Spec("pu", "turbine damping D_t (speed deviation)", 0.0, 5.0,
                            low_open=False, high_open=False), 0.0)
    k_eta: float = param(Spec("1/pu^2", "efficiency loss per squared speed error from optimum",
                              0.0, 50.0, low_open=False, high_open=False), 1.5)
    hill_chart: str = param(Spec("", "tabulated hill chart, CSV with columns power,head,omega_r,"
                                 "eta (path relative to the unit file); empty: the analytic "
                                 "surface", kind=str, empty_ok=True), "")


@dataclass(frozen=True)
class ShaftParameters:
    """Shaft swing: ``2H d omega_r/dt = (P_m - P_e)/omega_r - d_f omega_r`` (Sandia: H = 2.7 s)."""

    h: float = param(_pos("s", "inertia constant on the machine base", 50.0), 2.7)
    d_f: float = param(Spec("pu", "friction torque coefficient", 0.0, 0.2, low_open=False,
                            high_open=False), 0.01)


@dataclass(frozen=True)
class ConverterParameters:
    """Power limits of the converter-fed power loop (assumed)."""

    p_min: float = param(Spec("pu", "lowest power command", 0.0, 2.0, low_open=False), 0.1)
    p_max: float = param(_pos("pu", "highest power command", 2.0), 1.05)


@dataclass(frozen=True)
class SpeedGovernorParameters:
    """VSPS speed governor: PI on ``omega_r - omega_r*`` plus the optimizer's G* feedforward.

    Sandia's values (K_p = 0.001, T_i = 0.01) act as an almost pure integrator on the shaft's
    double integrator with the water column's non-minimum-phase zero, which is unstable in this
    model. The defaults follow the classical hydro-governor rule for a unit without
    self-regulation (transient droop r_t = 2.6 T_w / T_m, reset time T_r = 5 T_w) with the
    water starting time of both units moving together, T_w = t_w + 2 t_wc = 2.15 s, and
    T_m = 2H = 5.4 s: k_p = 1/r_t ~ 0.97, rounded down to 0.8; t_i = T_r ~ 10.75, to 10 s."""

    k_p: float = param(Spec("pu/pu", "proportional gain", 0.0, 1e3, low_open=False), 0.8)
    t_i: float = param(_pos("s", "integral time"), 10.0)


@dataclass(frozen=True)
class FSPSParameters:
    """Fixed-speed unit: synchronous machine and PID governor with permanent droop
    (MATLAB hydraulic turbine and governor defaults)."""

    h: float = param(_pos("s", "inertia constant (machine base)", 50.0), 3.5)
    d: float = param(Spec("pu", "damping of the swing equation", 0.0, 100.0, low_open=False), 2.0)
    p_max_sync: float = param(_pos("pu", "synchronizing power (E V / X)", 20.0), 2.5)
    r_p: float = param(_pos("pu", "permanent droop", 1.0), 0.05)
    k_p: float = param(Spec("pu", "PID proportional gain", 0.0, 100.0, low_open=False), 1.163)
    k_i: float = param(Spec("1/s", "PID integral gain", 0.0, 100.0, low_open=False), 0.105)


#: Optional plant tables of a unit file, with their classes.
PLANT_TABLES: dict[str, type] = {
    "servo": ServoParameters, "hydraulics": HydraulicParameters, "turbine": TurbineParameters,
    "shaft": ShaftParameters, "converter": ConverterParameters,
    "speed_governor": SpeedGovernorParameters, "fsps": FSPSParameters,
}
