"""The transfer functions users ask for, as python-control systems with poles, zeros, DC gains."""

from __future__ import annotations

import control
import numpy as np

from ..errors import ParameterError
from ..models.grid import GridParameters
from ..models.plant import Plant, build_plant
from ..models.signals import unit_signals
from ..params import UnitParameters
from ..symbolic import EquivalentConstraints, OperatingPoint
from .linearize import as_inputs, linearize
from .loops import LinearEquivalent, closed_loop

__all__ = ["describe", "rotor_voltage_to_power", "power_command_to_power", "gate_to_power",
           "load_to_frequency", "unit_controllers"]


def describe(sys) -> dict:
    """Poles, zeros (SISO) and DC gain of a system, as plain numbers."""
    poles = np.sort_complex(control.poles(sys))
    out = {"poles": poles, "dcgain": np.asarray(control.dcgain(sys))}
    if sys.ninputs == 1 and sys.noutputs == 1:
        out["zeros"] = np.sort_complex(control.zeros(sys))
    return out


def rotor_voltage_to_power(unit: UnitParameters, P_e: float, omega_r: float,
                           omega_pcc: float = 1.0) -> control.TransferFunction:
    """Eq. (12), derived: ``dP_e/du_rd = K_Ur2P / (T_r s + 1)`` at an operating point."""
    ex = EquivalentConstraints(unit, r_ur=1.0).exact(OperatingPoint(P_e, omega_r, omega_pcc))
    return control.tf([ex["K_Ur2P"]], [ex["T_r"], 1.0], inputs="u_rd", outputs="P_e",
                      name="eq12")


def power_command_to_power(unit: UnitParameters, grid: GridParameters,
                           dispatch_mw: float = 200.0,
                           omega_r: float | None = None) -> control.StateSpace:
    """``P_ref[1] -> P_e[1]`` of the detailed DFIM with vector control (the closed power loop),
    linearized at a dispatch (and optionally a held speed). The rotor speeds and the grid
    frequency are cut out as held inputs: without its governor the shaft integrates any power
    mismatch, and the electrical loop is what this transfer function is about."""
    speeds = None if omega_r is None else [omega_r, omega_r]
    plant = build_plant(grid, [unit, unit], [dispatch_mw, dispatch_mw], "vsps", "detailed",
                        speeds=speeds)
    lin = linearize(plant, outputs=["P_e[1]"])
    held = as_inputs(lin, ["omega_r[1]", "omega_r[2]", "omega_pcc"])
    k = held.input_labels.index("P_ref[1]")
    return control.ss(held.A, held.B[:, [k]], held.C, held.D[:, [k]],
                      states=list(held.state_labels), inputs=["P_ref[1]"], outputs=["P_e[1]"],
                      name="power_loop")


def gate_to_power(plant: Plant) -> control.StateSpace:
    """Gate positions ``G[i]`` to mechanical powers ``P_m[j]`` of the hydraulics alone (the servo
    cut out), with the coupling between units on the shared penstock; the speeds are held by
    cutting them out too, so this is the water column and turbine (non-minimum phase)."""
    n = plant.n_units
    lin = linearize(plant, outputs=unit_signals("P_m", n))
    cut = unit_signals("G", n)
    sys = as_inputs(lin, cut + unit_signals("omega_r", n) + ["omega_pcc"])
    keep_in = [sys.input_labels.index(c) for c in cut]
    hyd = [k for k, s in enumerate(sys.state_labels) if s.startswith("q[")]
    return control.ss(sys.A[np.ix_(hyd, hyd)], sys.B[np.ix_(hyd, keep_in)], sys.C[:, hyd],
                      sys.D[:, keep_in], states=[sys.state_labels[k] for k in hyd],
                      inputs=cut, outputs=list(sys.output_labels), name="gate_to_power")


def unit_controllers(plant: Plant, controllers, x=None, u=None) -> list[control.StateSpace]:
    """The linear equivalents of ``controllers`` at an operating point of ``plant``.

    Parameters
    ----------
    plant : Plant
    controllers : sequence
        Controller objects (anything with ``linear_equivalent(plant, x, u)``, such as
        :class:`vsps_toolbox.controllers.Controller`) or ready ``control.StateSpace`` systems,
        which are passed through.
    x, u : ndarray, optional
        The operating point (default the plant's steady state).

    Returns
    -------
    list of control.StateSpace
        Named, each with its timebase (``dt = 0`` continuous, ``dt > 0`` discrete).
    """
    out = []
    for c in controllers:
        if isinstance(c, control.StateSpace):
            out.append(c)
        elif isinstance(c, LinearEquivalent):
            out.append(c.linear_equivalent(plant, x, u))
        else:
            raise ParameterError(f"{c!r} is neither a controller with linear_equivalent() nor a "
                                 "control.StateSpace")
    return out


def load_to_frequency(plant: Plant, controllers) -> control.StateSpace:
    """``P_load -> omega_pcc`` in closed loop with ``controllers`` (objects or their linear
    equivalents; e.g. ``vsps_toolbox.controllers.baseline(plant)``). Discrete if a controller
    is discrete (the plant then sampled with a zero-order hold)."""
    return closed_loop(linearize(plant), unit_controllers(plant, controllers), ["P_load"],
                       ["omega_pcc"])
