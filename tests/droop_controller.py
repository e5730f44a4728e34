"""A controller of a user's own, defined and registered outside the package: a proportional
frequency droop on each unit's power command, over the unit's speed governor.

Block diagram, per unit ``i``::

    omega_pcc -> [ -k_f ] -> dP* --(+ P_set, clip)--> P_ref[i] -> speed governor -> G_ref[i]

It touches no file of ``vsps_toolbox/``: importing this module registers it, and every
command, study, tuner and plot then has it (docs/add_your_controller.md walks through it).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import control

from vsps_toolbox.controllers import (
    Controller,
    ControllerSpec,
    Settings,
    VSPSSpeedGovernor,
    register,
    steady_input,
)
from vsps_toolbox.linear import vsps_speed_governor
from vsps_toolbox.params import Spec
from vsps_toolbox.params.specs import param
from vsps_toolbox.search import Dimension


@dataclass(frozen=True)
class DroopSettings(Settings):
    """The droop's gain: power command (pu of the machine base) per pu of frequency."""

    k_f: float = param(Spec("pu/pu", "frequency droop gain, dP*/domega", 0.0, 100.0,
                            low_open=False), 2.0)


class FrequencyDroop(Controller):
    """``P_ref[i] = P_set - k_f (omega_pcc - 1)``, clipped, over unit ``i``'s speed governor."""

    def __init__(self, unit, index: int, p_set: float, settings: DroopSettings,
                 sample_time: float = 0.01) -> None:
        super().__init__(sample_time)
        self.unit, self.index, self.settings = unit, index, settings
        self.governor = VSPSSpeedGovernor(unit, index, p_set, sample_time)
        self.name = f"droop[{index}]"
        self.outputs = (f"P_ref[{index}]", f"G_ref[{index}]")
        self.measurements = ("omega_pcc", f"omega_r[{index}]")

    def reset(self, y0: Mapping[str, float], u0: Mapping[str, float]) -> None:
        self.governor.reset(y0, u0)
        self.diagnostics = {}

    def step(self, t: float, y: Mapping[str, float]) -> dict[str, float]:
        dp = -self.settings.k_f * (y["omega_pcc"] - 1.0)
        self.diagnostics = {"dP_star": dp}
        return self.governor.command(y, dp)

    def linear_equivalent(self, plant=None, x=None, u=None) -> control.StateSpace:
        gain = control.ss([], [], [], [[-self.settings.k_f]], inputs=["omega_pcc"],
                          outputs=[self.outputs[0]], name=f"droop_gain[{self.index}]")
        gov = vsps_speed_governor(self.unit, self.index, p0=self.governor.p_set)
        return control.interconnect([gain, gov], inplist=list(self.measurements),
                                    outlist=list(self.outputs), inputs=list(self.measurements),
                                    outputs=list(self.outputs), name=self.name)


def build(plant, settings: DroopSettings, sample_time: float, unit: int) -> FrequencyDroop:
    """One unit's droop at its dispatched power command."""
    return FrequencyDroop(plant.units[unit - 1], unit, steady_input(plant, f"P_ref[{unit}]"),
                          settings, sample_time)


SPEC = register(ControllerSpec(
    "droop", "proportional frequency droop on the power command over the speed governor",
    build, settings=DroopSettings, label="VSPS + droop", color="C5", title="droop",
    tuning_space=(Dimension("k_f", 0.0, 20.0, step=2.0),)))
