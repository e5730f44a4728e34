"""Linear analysis: linearization, transfer functions, modes, margins, sweeps."""

from .linearize import as_inputs, linearize
from .loops import (
    LoopMargins,
    closed_loop,
    fsps_governor,
    loop_margins,
    loop_transfer,
    vsps_speed_governor,
)
from .modes import Mode, modes, track_modes
from .sweep import AnalysisPoint, SweepResult, analyze_point, analyze_points, grid_points, sweep
from .transfer import (
    describe,
    gate_to_power,
    load_to_frequency,
    power_command_to_power,
    rotor_voltage_to_power,
    unit_controllers,
)

__all__ = ["as_inputs", "linearize", "LoopMargins", "closed_loop", "fsps_governor",
           "loop_margins", "loop_transfer", "vsps_speed_governor", "Mode", "modes",
           "track_modes", "AnalysisPoint", "SweepResult", "analyze_point", "analyze_points",
           "grid_points", "sweep",
           "describe", "gate_to_power", "load_to_frequency", "power_command_to_power",
           "rotor_voltage_to_power", "unit_controllers"]
