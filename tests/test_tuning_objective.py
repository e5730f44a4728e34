"""The tuning objective prices what the validation set asks: every exact limit and the
rotors' reserve 30 s after the disturbance, on top of the maximum frequency deviation."""

from types import SimpleNamespace as NS

import pytest

from vsps_toolbox.errors import ParameterError
from vsps_toolbox.studies.tuning import (TuningObjective, limit_overrun,
                                         reserve_shortfall)
from vsps_toolbox.studies.validation import BAR, assess_run

UNIT = NS(dfim=NS(speed_min=0.85, speed_max=1.10), servo=NS(g_min=0.075, g_max=1.2))
INSIDE = {"i_r": 0.9, "i_s": 0.8, "u_r": 0.7, "G_rate": 1.0, "omega_r_min": 0.86,
          "omega_r_max": 1.0, "G_min": 0.1, "G_max": 1.1}


@pytest.mark.parametrize("key, value, expected", [
    ("i_r", 1.05, 0.05), ("i_s", 1.02, 0.02), ("u_r", 1.1, 0.1), ("G_rate", 1.03, 0.03),
    ("omega_r_min", 0.8415, 0.01), ("omega_r_max", 1.111, 0.01),
    ("G_min", 0.075 - 0.01125, 0.01), ("G_max", 1.2 + 0.0225, 0.02)])
def test_limit_overrun_reads_every_limit_relative_to_it(key, value, expected):
    assert limit_overrun([UNIT], {"unit1": INSIDE}) == 0.0
    got = limit_overrun([UNIT, UNIT], {"unit1": INSIDE, "unit2": {**INSIDE, key: value}})
    assert got == pytest.approx(expected, rel=1e-9)


def test_limit_overrun_of_a_fixed_speed_plant_skips_the_converter_and_the_speed():
    lim = {**INSIDE, "i_r": None, "i_s": None, "u_r": None, "omega_r_min": 0.5}
    assert limit_overrun([UNIT], {"unit1": lim}, "fsps") == 0.0
    assert limit_overrun([UNIT], {"unit1": {**lim, "G_rate": 1.2}}, "fsps") == \
        pytest.approx(0.2)


def test_reserve_shortfall_is_the_worst_unit_short_of_the_fraction():
    assert reserve_shortfall({"unit1": 0.8, "unit2": 0.2}) == pytest.approx(0.3)
    assert reserve_shortfall({"unit1": -0.5}, 0.5) == pytest.approx(1.0)
    assert reserve_shortfall({"unit1": 2.0}) == 0.0 and reserve_shortfall({}) == 0.0
    with pytest.raises(ParameterError, match="fraction"):
        reserve_shortfall({"unit1": 1.0}, 1.5)
    for bad in ({"penalty": -1.0}, {"reserve_penalty": float("nan")}):
        with pytest.raises(ParameterError, match=next(iter(bad))):
            TuningObjective("vic", **bad)


def test_the_objective_prices_a_rotor_left_below_its_reserve():
    """VIC at k_vi 30, k_d 20 runs the rotors below their floor and leaves them there at
    30 s: the objective is the deviation plus 10 Hz per unit of overrun plus 1 Hz per unit of
    reserve shortfall, the shortfall read as the validation set reads the reserve."""
    x = {"k_vi": 30.0, "k_d": 20.0}
    value, info = TuningObjective("vic", duration=30.0)(x)
    assert info["reserve_shortfall"] > 0.5  # below the floor at 30 s: more than half a margin
    assert info["reserve_shortfall"] == pytest.approx(
        BAR["reserve_fraction"] - min(info["reserve"].values()), rel=1e-12)
    assert value == pytest.approx(info["max_deviation_hz"] + 10.0 * info["overrun"]
                                  + 1.0 * info["reserve_shortfall"], rel=1e-12)
    assert info["overrun"] > 0  # the rotor voltage and the speed floor
    free, _ = TuningObjective("vic", duration=30.0, reserve_penalty=0.0)(x)
    assert value - free == pytest.approx(info["reserve_shortfall"], rel=1e-9)


def test_the_reserve_is_read_as_the_validation_set_reads_it():
    from vsps_toolbox.cases.ieee24 import ieee24
    from vsps_toolbox.controllers.vic import VICSettings
    from vsps_toolbox.simulation import simulate

    x = {"k_vi": 30.0, "k_d": 20.0}
    _, info = TuningObjective("vic", duration=30.0, reserve_penalty=0.0)(x)
    case = ieee24("vsps", "vic", settings=VICSettings(**x))
    res = simulate(case.plant, case.controllers, case.scenario, 30.0, progress=False)
    assert info["reserve"] == pytest.approx(assess_run(res, case)["reserve"], rel=1e-9)
    # a run shorter than 30 s ends before the reserve is due: not priced
    _, short = TuningObjective("vic", duration=3.0)(x)
    assert "reserve" not in short


def test_every_tuning_space_starts_at_the_shipped_settings_inside_its_bounds():
    """A coordinate the settings no longer use, or a shipped value outside its bounds (the
    search clips its start into them), would tune another controller than the shipped one:
    the AMPC's space once held N (steps) while the shipped sets set N = 0 (the horizon in
    seconds)."""
    from dataclasses import fields

    from vsps_toolbox.controllers import registry
    from vsps_toolbox.studies.tuning import tuned_settings

    tunable = [s for s in registry.specs() if s.tuning_space]
    assert {"ampc", "vic"} <= {s.name for s in tunable}
    for spec in tunable:
        names = {f.name for f in fields(spec.settings)}
        for system in spec.tuned or {None: None}:
            shipped = tuned_settings(spec.name, system) if system else spec.settings()
            for d in spec.tuning_space:
                assert d.name in names, (spec.name, d.name)
                v = getattr(shipped, d.name)
                assert d.low <= v <= d.high, (spec.name, system, d.name, v)
