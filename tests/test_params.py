"""Parameter files: validation, round trip, per-unit bases."""

import math

import pytest

from vsps_toolbox import (
    EquivalentConstraints,
    InfeasibleUnitError,
    ParameterError,
    ParameterFileError,
    load_unit,
    save_unit,
    stock_units,
)
from vsps_toolbox.params import UnitParameters, specs_of
from vsps_toolbox.params.unit import DFIMParameters


def test_stock_set_loads_with_its_documented_values(stock):
    assert "paper-250MW" in stock_units()
    assert stock.unit.rated_power_mw == 250.0
    assert stock.dfim.l_m == 4.362 and stock.dfim.r_r == 0.00607
    # sigma ~ 0.047 and sigma L_r / R_r ~ 0.092 s at 60 Hz (Sandia SAND2022-12375; docs/models.md, "Sources")
    assert stock.dfim.sigma == pytest.approx(0.0469, abs=5e-4)
    t_r = stock.dfim.sigma * stock.dfim.l_r / (stock.dfim.r_r * stock.omega_b)
    assert t_r == pytest.approx(0.0916, abs=5e-4)
    assert stock.rated_power_pu == pytest.approx(0.9, abs=1e-3)


def test_per_unit_bases(stock):
    b = stock.base
    assert b.omega_b == pytest.approx(2 * math.pi * 60)
    assert b.i_ka == pytest.approx(277.8 / (math.sqrt(3) * 18))
    assert b.z_ohm == pytest.approx(18**2 / 277.8)
    assert b.speed_rpm == pytest.approx(60 * 60 / 7)
    assert b.power_mw(b.power_pu(123.0)) == pytest.approx(123.0)
    assert b.to_system_power(1.0) == pytest.approx(2.778)


def test_round_trip(tmp_path, stock):
    path = save_unit(stock, tmp_path / "u.toml")
    again = load_unit(path)
    assert again.to_dict() == stock.to_dict()
    with pytest.raises(ParameterFileError, match="exists"):
        save_unit(stock, path)
    save_unit(stock.replace(u_r_max=0.2), path, overwrite=True)
    assert load_unit(path).dfim.u_r_max == 0.2


def _write(tmp_path, data):
    import tomli_w

    p = tmp_path / "unit.toml"
    p.write_text(tomli_w.dumps(data))
    return p


@pytest.mark.parametrize(
    ("table", "key", "value", "message"),
    [
        ("dfim", "r_s", 0.0, r"\[dfim\] r_s = 0.0 is outside the valid range \(0, 0.2\] pu"),
        ("dfim", "l_m", -1.0, r"l_m = -1.0 is outside the valid range"),
        ("dfim", "speed_min", 1.0, r"speed_min = 1.0 is outside the valid range \[0.3, 1\) pu"),
        ("dfim", "speed_max", 0.99, r"speed_max = 0.99 is outside the valid range \(1, 2\] pu"),
        ("dfim", "t_p", "fast", r"t_p = 'fast': expected a number"),
        ("unit", "pole_pairs", 2.5, r"pole_pairs = 2.5: expected an integer"),
        ("unit", "name", "", r"name = '': expected a non-empty string"),
        ("unit", "rated_power_mw", 300.0, r"rated_power_mw = 300 exceeds"),
    ],
)
def test_bad_values_name_key_value_and_range(tmp_path, stock, table, key, value, message):
    data = stock.to_dict()
    data[table][key] = value
    with pytest.raises(ParameterError, match=message):
        load_unit(_write(tmp_path, data))


def test_unknown_and_missing_keys_and_tables(tmp_path, stock):
    data = stock.to_dict()
    data["dfim"]["x_m"] = 3.0
    with pytest.raises(ParameterError, match=r"\[dfim\] has unknown key 'x_m'; valid keys are"):
        load_unit(_write(tmp_path, data))
    data = stock.to_dict()
    del data["dfim"]["u_r_max"]
    with pytest.raises(ParameterError, match=r"missing key 'u_r_max' \(rotor voltage"):
        load_unit(_write(tmp_path, data))
    data = stock.to_dict()
    data["turbines"] = {"a": 1}
    with pytest.raises(ParameterError, match=r"unknown table \[turbines\]"):
        load_unit(_write(tmp_path, data))
    data = stock.to_dict()
    del data["unit"]
    with pytest.raises(ParameterError, match=r"missing table \[unit\]"):
        load_unit(_write(tmp_path, data))


def test_bad_files(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[dfim\nr_s = ")
    with pytest.raises(ParameterFileError, match="not valid TOML"):
        load_unit(p)
    with pytest.raises(ParameterFileError, match="no such file"):
        load_unit(tmp_path / "missing.toml")
    with pytest.raises(ParameterFileError, match="stock units are: paper-250MW"):
        load_unit("paper-300MW")


@pytest.mark.parametrize(("key", "value", "quantity"),
                         [("i_s_max", 1.0, "stator current reaches 1.059"),
                          ("i_r_max", 1.05, "rotor current reaches 1.107"),
                          ("u_r_max", 0.16, "steady rotor voltage reaches 0.1637")])
def test_limits_that_make_the_rated_range_infeasible(stock, key, value, quantity):
    # The limits needed at the rated corner (P_e = 0.9, omega_r = 0.85) are those
    # documented in the stock file: I_s = 0.9/0.85, I_r = 1.107, U_r = 0.164.
    with pytest.raises(InfeasibleUnitError, match=rf"\[dfim\] {key} = {value:g} makes the rated"
                       rf" operating range infeasible: the {quantity}"):
        EquivalentConstraints(stock.replace(**{key: value}))


def test_every_spec_has_unit_meaning_and_range():
    for name, spec in specs_of(DFIMParameters).items():
        assert spec.meaning, name
        assert spec.range_text().startswith(("(", "["))


def test_replace_validates(stock):
    with pytest.raises(ParameterError, match="unknown key 'nope'"):
        stock.replace(nope=1.0)
    with pytest.raises(ParameterError, match="r_r = -0.1"):
        stock.replace(r_r=-0.1)
    assert isinstance(stock.replace(r_r=0.007), UnitParameters)


def test_writes_refuse_non_regular_files_and_name_the_path(tmp_path, stock):
    from vsps_toolbox.params import write_atomic

    link = tmp_path / "link.toml"
    target = save_unit(stock, tmp_path / "real.toml")
    link.symlink_to(target)
    with pytest.raises(ParameterFileError, match="not a regular file"):
        write_atomic(link, b"x", overwrite=True)
    with pytest.raises(ParameterFileError, match="not a regular file"):
        write_atomic(tmp_path, b"x", overwrite=True)
    (tmp_path / "afile").write_text("")
    with pytest.raises(ParameterFileError, match="cannot write"):
        write_atomic(tmp_path / "afile" / "x.png", b"x")
    with pytest.raises(ParameterFileError, match="is a directory"):
        load_unit(tmp_path)
