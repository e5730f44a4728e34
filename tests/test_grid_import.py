"""The network import (vsps_toolbox.network.importer) and the full-network reference
(vsps_toolbox.network.reference), against ANDES's own figures for its shipped cases.

The totals are computed here independently from the ANDES system (after its power flow) and
match the figures of ANDES's cases: IEEE 14-bus 223.70 MW of load, 226.43 MW of generation,
sum(H Sn) = 2550 MW s; Kundur 2734 MW, 2826.8 MW, 22815 MW s.

The 5 % tolerance of the comparison: the single-bus equivalent leaves out what the network
has besides inertia and governors: the change of the losses with the step (ANDES's machines
deliver 11.31 MW for the 11.185 MW step on the IEEE 14-bus case, 1.1 % more), the machines'
swings against each other and the torque/power difference at off-nominal speed. On the IEEE
14-bus case these cost about 1.3 % of the nadir; on Kundur's two-area system the loss change
is about 14 % of the step (the step is at the receiving end of the tie lines), so that case is
only run and recorded, not held to 5 %.
"""

from collections import Counter
from pathlib import Path

import numpy as np
import pytest

andes = pytest.importorskip("andes")

from vsps_toolbox.errors import ParameterError, ParameterFileError  # noqa: E402
from vsps_toolbox.models import GenerationGroup, GridParameters  # noqa: E402
from vsps_toolbox.network.importer import import_grid  # noqa: E402
from vsps_toolbox.network.reference import (  # noqa: E402
    NetworkResponse,
    andes_load_step,
    compare,
    single_bus_load_step,
)

IEEE14 = (andes.get_case("ieee14/ieee14.raw"), andes.get_case("ieee14/ieee14.dyr"))
KUNDUR = (andes.get_case("kundur/kundur.raw"), andes.get_case("kundur/kundur_full.dyr"))


def _andes_figures(raw, dyr):
    """Machine counts, governor counts and totals straight from ANDES (after its power flow)."""
    andes.config_logger(stream_level=50, file=False)
    ss = andes.load(raw, addfile=dyr, setup=True, no_output=True, default_config=True)
    assert ss.PFlow.run()
    sb = ss.config.mva
    syn = {n: m.n for n, m in ss.SynGen.models.items() if m.n}
    gov = {n: m.n for n, m in ss.TurbineGov.models.items() if m.n}
    load = float((ss.PQ.p0.v * ss.PQ.u.v).sum()) * sb
    gen = sum(float((m.p.v * m.u.v).sum()) for m in ss.StaticGen.models.values()) * sb
    inertia = sum(float((m.M.v * m.u.v).sum()) for m in ss.SynGen.models.values() if m.n) * sb / 2
    return dict(syn=syn, gov=gov, load=load, gen=gen, inertia=inertia)


@pytest.fixture(scope="module")
def ieee14():
    return import_grid(*IEEE14)


@pytest.fixture(scope="module")
def kundur():
    return import_grid(*KUNDUR)


def test_ieee14_import_matches_andes(ieee14):
    ref = _andes_figures(*IEEE14)
    assert Counter(m["model"] for m in ieee14.machines) == ref["syn"] == {"GENROU": 5}
    assert Counter(m["governor"] for m in ieee14.machines) == ref["gov"] == {"TGOV1": 3, "IEEEG1": 2}
    assert ieee14.total_load_mw == pytest.approx(ref["load"], abs=1e-9)
    assert ieee14.total_load_mw == pytest.approx(223.70, abs=0.005)
    assert ieee14.total_generation_mw == pytest.approx(ref["gen"], abs=1e-9)
    assert ieee14.total_generation_mw == pytest.approx(226.43, abs=0.005)
    assert ieee14.inertia_mws == pytest.approx(ref["inertia"]) == 2550.0
    assert ieee14.nominal_hz == 60.0
    grid = ieee14.grid
    assert [(g.name, g.kind, g.capacity_mw) for g in grid.groups] == [
        ("TGOV1_1", "TGOV1", 300.0), ("IEEEG1_1", "IEEEG1", 200.0)]
    # the slack's solved dispatch (81.43 MW), not the raw's 81.442
    assert sum(g.dispatch_mw for g in grid.groups) == pytest.approx(ref["gen"], abs=1e-9)
    assert grid.groups[1].dispatch_mw == pytest.approx(80.0)
    assert grid.h_sys == pytest.approx(25.5) and grid.d_sys == 0.0
    assert grid.groups[0].h_s == pytest.approx((4.0 + 5.0 + 5.0) / 3)
    assert grid.groups[0].params == {"R": 0.05, "T1": 0.05, "T2": 1.0, "T3": 2.1, "VMAX": 1.05,
                                     "VMIN": 0.3, "Dt": 0.0}
    g1 = grid.groups[1].params
    assert (g1["K"], g1["T1"], g1["T2"], g1["T3"], g1["UO"], g1["UC"], g1["PMAX"]) == \
        (20.0, 0.1, 0.0, 0.2, 1.0, -1.0, 0.95)
    assert (g1["T4"], g1["K5"], g1["T7"], g1["K7"], g1["K1"]) == (0.1, 0.3, 8.72, 0.7, 0.0)
    assert set(g1) == set(GenerationGroup("x", "IEEEG1", 1.0, 0.5).standard_params())
    slack = next(m for m in ieee14.machines if m["idx"] == "GENROU_1")
    assert slack["dispatch_mw"] == pytest.approx(81.43, abs=0.005)
    assert (slack["h_s"], slack["mva"], slack["group"]) == (4.0, 100.0, "TGOV1_1")
    assert not ieee14.unsupported and not ieee14.converters
    text = ieee14.summary()
    assert "223.70 MW" in text and "2550 MW s" in text and "H_sys = 25.5 s" in text


def test_kundur_import_matches_andes(kundur):
    ref = _andes_figures(*KUNDUR)
    assert Counter(m["model"] for m in kundur.machines) == ref["syn"] == {"GENROU": 4}
    assert Counter(m["governor"] for m in kundur.machines) == ref["gov"] == {"TGOV1": 4}
    assert kundur.total_load_mw == pytest.approx(ref["load"]) == pytest.approx(2734.0)
    assert kundur.total_generation_mw == pytest.approx(ref["gen"])
    assert kundur.total_generation_mw == pytest.approx(2826.80, abs=0.005)
    assert kundur.inertia_mws == pytest.approx(ref["inertia"]) == pytest.approx(22815.0)
    (g,) = kundur.grid.groups
    assert (g.name, g.capacity_mw, g.h_s) == ("TGOV1_1", 3600.0, pytest.approx(22815.0 / 3600))
    assert g.dispatch_mw == pytest.approx(2826.8, abs=0.005)
    assert (g.params["R"], g.params["T3"], g.params["VMAX"]) == (0.05, 7.0, 33.0)
    assert g.droop_share == pytest.approx(3600.0 / 100.0 / 0.05)  # 720 on 100 MVA


def test_one_group_per_machine_keeps_the_totals(ieee14):
    imp = import_grid(*IEEE14, aggregate="machine", load_damping=1.5)
    grid = imp.grid
    assert [g.name for g in grid.groups] == [f"GENROU_{k}" for k in range(1, 6)]
    assert [g.kind for g in grid.groups] == ["TGOV1", "IEEEG1", "IEEEG1", "TGOV1", "TGOV1"]
    assert [m["group"] for m in imp.machines] == [m["idx"] for m in imp.machines]
    assert sum(g.capacity_mw for g in grid.groups) == 500.0
    assert sum(g.dispatch_mw for g in grid.groups) == pytest.approx(ieee14.total_generation_mw)
    assert grid.h_sys == pytest.approx(ieee14.grid.h_sys)
    assert grid.droop_sum == pytest.approx(ieee14.grid.droop_sum) == 500.0 / 0.05 / 100
    assert grid.d_sys == pytest.approx(1.5)  # D = 0 on every machine, plus the load's


def test_toml_round_trip(ieee14, tmp_path):
    path = ieee14.grid.to_toml(tmp_path / "ieee14.toml")
    assert GridParameters.from_toml(path) == ieee14.grid


def test_unsupported_governor(tmp_path):
    case = andes.get_case("ieee14/ieee14_ieesgo.xlsx")
    with pytest.raises(ParameterError, match=r"IEESGO on machine GENROU_5 \(100 MVA\)"):
        import_grid(case, unsupported="error")
    imp = import_grid(case)
    assert imp.unsupported == [dict(machine="GENROU_5", model="IEESGO", governor_idx="IEESGO_1",
                                    mva=100.0, dispatch_mw=pytest.approx(35.0))]
    fixed = [g for g in imp.grid.groups if not g.frequency_response]
    assert [(g.name, g.capacity_mw, g.h_s, g.responds) for g in fixed] == [
        ("IEESGO_1", 100.0, 5.0, False)]
    assert imp.inertia_mws == 2550.0  # its inertia stays
    assert GridParameters.from_toml(imp.grid.to_toml(tmp_path / "g.toml")) == imp.grid
    assert "IEESGO on GENROU_5" in imp.summary()


def test_converters_and_cross_compound():
    solar = import_grid(andes.get_case("ieee14/ieee14_solar.xlsx"))
    assert [(c["model"], c["bus"], round(c["dispatch_mw"], 3)) for c in solar.converters] == [
        ("REGCA1", 8, 35.0)]
    assert solar.inertia_mws == 2050.0  # the GENROU at bus 8 replaced by a converter
    ieeeg1 = import_grid(andes.get_case("kundur/kundur_ieeeg1.xlsx"))
    (pair,) = [g for g in ieeeg1.grid.groups if 3 in g.buses]
    assert (pair.capacity_mw, pair.buses) == (1800.0, (3, 4))  # Tn: both shafts
    assert pair.dispatch_mw == pytest.approx(1400.0)
    assert pair.h_s * pair.capacity_mw == pytest.approx(2 * 6.175 * 900.0)
    assert any("UO, UC" in n for n in ieeeg1.notes)


def test_bad_files(tmp_path):
    raw, dyr = IEEE14
    with pytest.raises(ParameterFileError, match="no such file"):
        import_grid(tmp_path / "missing.raw", dyr)
    with pytest.raises(ParameterFileError, match="missing.dyr: no such file"):
        import_grid(raw, tmp_path / "missing.dyr")
    bad = tmp_path / "bad.dyr"
    bad.write_text("this is not a dyr file\n 1 'FOO' 1 2 3 /\n")
    with pytest.raises(ParameterFileError, match="bad.dyr: ANDES reads no machine record"):
        import_grid(raw, bad)
    garbage = tmp_path / "garbage.raw"
    garbage.write_text("garbage\n")
    with pytest.raises(ParameterFileError, match="garbage.raw: ANDES cannot read it"):
        import_grid(garbage, dyr)
    with pytest.raises(ParameterError, match="goes with a PSS/E .raw"):
        import_grid(andes.get_case("ieee14/ieee14_full.xlsx"), dyr)
    # ten times the load: the power flow diverges
    text = Path(raw).read_text()
    head, rest = text.split("Begin Load data\n", 1)
    loads, tail = rest.split(" 0 /End of Load data", 1)
    rows = []
    for line in loads.strip("\n").split("\n"):
        f = line.split(",")
        f[5], f[6] = f"{10 * float(f[5]):.3f}", f"{10 * float(f[6]):.3f}"
        rows.append(",".join(f))
    heavy = tmp_path / "heavy.raw"
    heavy.write_text(head + "Begin Load data\n" + "\n".join(rows) + "\n 0 /End of Load data" + tail)
    with pytest.raises(ParameterFileError, match="heavy.raw .*power flow does not converge"):
        import_grid(heavy, dyr)


def test_dispatch_outside_the_governor_limits_names_the_machine(tmp_path):
    raw, dyr = IEEE14
    text = Path(dyr).read_text()
    record = "1 'TGOV1'  1    0.50000E-01  0.50000E-01   1.0500      0.30000"
    assert record in text
    low = tmp_path / "vmax.dyr"  # GENROU_1's valve limit VMAX 0.5 pu, below its 0.814 pu
    low.write_text(text.replace(record, record.replace("1.0500", "0.5000")))
    with pytest.raises(ParameterError, match=r"machine GENROU_1 \(TGOV1.*outside VMIN..VMAX"):
        import_grid(raw, low)


def test_bad_options(monkeypatch):
    with pytest.raises(ParameterError, match="aggregate"):
        import_grid(*IEEE14, aggregate="bus")
    with pytest.raises(ParameterError, match="load_damping"):
        import_grid(*IEEE14, load_damping=-1.0)
    with pytest.raises(ParameterError, match="no load"):
        andes_load_step(*IEEE14, step_mw=10.0, bus=7)
    monkeypatch.setitem(__import__("sys").modules, "andes", None)
    with pytest.raises(ParameterError, match=r'pip install "vsps-toolbox\[grid\]"'):
        import_grid(*IEEE14)


def test_network_response():
    t = np.linspace(0.0, 4.0, 401)
    r = NetworkResponse(t, 60.0 - 0.2 * np.exp(-((t - 2.0) ** 2)), 60.0)
    assert (r.nadir_hz, r.t_nadir) == (pytest.approx(-0.2), pytest.approx(2.0))
    assert r.deviation_at(3.0) == pytest.approx(-0.2 * np.exp(-1.0), rel=1e-4)
    with pytest.raises(ParameterError, match="outside the simulated span"):
        r.deviation_at(5.0)


@pytest.mark.slow
def test_ieee14_equivalent_nadir_within_5_percent():
    """A 5 % load step (11.185 MW) at bus 3: the single-bus equivalent against ANDES."""
    c = compare(*IEEE14, step_mw=0.05 * 223.7, bus=3)
    print("\n" + c.summary())
    net, eq = c.network, c.equivalent
    assert net.nominal_hz == eq.nominal_hz == 60.0
    # ANDES's own figures (constant-power loads, events off)
    assert net.nominal_hz + net.nadir_hz == pytest.approx(59.8826, abs=5e-4)
    assert net.t_nadir == pytest.approx(3.03, abs=0.05)
    assert net.deviation_at(20.0) == pytest.approx(-0.0689, abs=5e-4)
    assert sorted(net.machine_f_hz) == [f"GENROU_{k}" for k in range(1, 6)]
    assert abs(eq.nadir_hz - net.nadir_hz) <= 0.05 * abs(net.nadir_hz)
    assert abs(eq.t_nadir - net.t_nadir) <= 0.1  # s
    assert abs(eq.deviation_at(20.0) - net.deviation_at(20.0)) <= 0.05 * abs(net.deviation_at(20.0))
    tb = c.table
    assert list(tb.index) == ["nadir_hz", "t_nadir_s", "deviation_end_hz"]
    assert abs(tb.loc["nadir_hz", "relative_error"]) <= 0.05
    fig = c.plot()
    assert len(fig.axes) == 1 and len(fig.axes[0].lines) == 5 + 2 + 2
    # the machines deliver the step and 0.12 MW more losses; the equivalent has no network
    assert net.delivered_mw == pytest.approx(11.30, abs=0.01) and eq.delivered_mw is None
    assert "losses changed by +0.12 MW" in c.summary()


@pytest.mark.slow
def test_kundur_comparison_runs():
    """A 5 % load step (136.7 MW) at bus 8 of Kundur's system: recorded, not held to 5 %
    (about 14 % of the step goes to more losses on the tie lines; see the module's doc)."""
    c = compare(*KUNDUR, step_mw=0.05 * 2734.0, bus=8)
    print("\n" + c.summary())
    tb = c.table
    assert np.isfinite(tb.to_numpy()).all()
    assert c.network.nominal_hz + c.network.nadir_hz == pytest.approx(59.7005, abs=5e-4)
    assert c.equivalent.nadir_hz < 0 and c.equivalent.deviation_at(20.0) < 0
    # the tie lines' losses: 151.3 MW delivered for the 136.7 MW step; stepping the
    # equivalent by what the network's machines delivered closes the gap to about 1 %
    assert c.network.delivered_mw == pytest.approx(151.34, abs=0.05)
    lossy = single_bus_load_step(c.imported.grid, step_mw=c.network.delivered_mw)
    assert abs(lossy.nadir_hz / c.network.nadir_hz - 1) < 0.02
    assert abs(lossy.deviation_at(20.0) / c.network.deviation_at(20.0) - 1) < 0.02


def test_single_bus_droop_steady_state():
    grid = GridParameters((GenerationGroup("steam", "TGOV1", 1000.0, 800.0, h_s=5.0,
                                           params={"T2": 0.0, "T3": 0.1}),), d_sys=2.0)
    r = single_bus_load_step(grid, step_mw=50.0, t_end=40.0, nominal_hz=50.0)
    # -dP / (S/R + D) on 100 MVA: -0.5 / (200 + 2) pu of 50 Hz
    assert r.deviation_at(40.0) == pytest.approx(-0.5 / 202.0 * 50.0, rel=1e-3)
    assert r.machine_f_hz == {}


def test_tgov1n_is_imported_as_the_same_tgov1(tmp_path):
    """ANDES's TGOV1N sums its references after the gain: with constant references it is
    TGOV1, and the import gives the same group with a note."""
    import json

    doc = json.loads(Path(andes.get_case("ieee14/ieee14.json")).read_text())
    doc["TGOV1N"] = doc.pop("TGOV1")
    case = tmp_path / "ieee14_tgov1n.json"
    case.write_text(json.dumps(doc))
    imp = import_grid(case)
    ref = import_grid(andes.get_case("ieee14/ieee14.json"))
    assert [(g.kind, g.capacity_mw, g.params, g.frequency_response) for g in imp.grid.groups] \
        == [(g.kind, g.capacity_mw, g.params, g.frequency_response) for g in ref.grid.groups]
    assert imp.unsupported == []
    assert any("TGOV1N" in n and "imported as TGOV1" in n for n in imp.notes)


def test_zip_loads_are_counted_in_the_import_and_refused_by_name_in_the_reference():
    imp = import_grid(andes.get_case("ieee14/ieee14_zip.json"))
    plain = import_grid(andes.get_case("ieee14/ieee14.json"))
    assert imp.total_load_mw == pytest.approx(plain.total_load_mw)  # the ZIP's PQ is in it
    assert any("ZIP_1" in n for n in imp.notes)
    with pytest.raises(ParameterError, match=r"ZIP loads \(ZIP_1 on PQ_1\)"):
        andes_load_step(andes.get_case("ieee14/ieee14_zip.json"), step_mw=10.0)


def test_a_diverged_power_flow_is_refused_not_imported_with_nans():
    """NORDIC 44's Newton-Raphson fails within ANDES's 25 iterations and, retried with more,
    ends on a singular Jacobian that ANDES reports as converged with NaN voltages: refused."""
    with pytest.raises(ParameterFileError, match="power flow does not converge.*limit 200"):
        import_grid(andes.get_case("nordic44/N44_BC.raw"), andes.get_case("nordic44/N44_BC.dyr"))


def test_a_slow_power_flow_is_retried_with_more_iterations_and_noted(monkeypatch):
    """A case that needs more than the first limit converges on the retry, with a note
    (the first limit lowered to 1 iteration to make the IEEE 14-bus case slow)."""
    from vsps_toolbox.network import importer

    monkeypatch.setattr(importer, "POWER_FLOW_ITERATIONS", (1, 200))
    ss, _ = importer.load_case(*IEEE14)
    ss.PFlow.config.max_iter = 1
    notes = importer.solve_power_flow(ss, "ieee14.raw")
    assert ss.PFlow.converged and len(notes) == 1
    assert "more than ANDES's default 1 (retried with a limit of 200)" in notes[0]
    assert ss.PFlow.config.max_iter == 1  # the case's setting is put back


def _shipped_pss_e_cases():
    root = Path(andes.__file__).parent / "cases"
    for raw in sorted(root.rglob("*.raw")):
        dyrs = sorted(raw.parent.glob("*.dyr"))
        # the .dyr of the same stem if there is one, else the folder's first, else none
        same = [d for d in dyrs if d.stem.startswith(raw.stem)]
        yield raw, (same or dyrs or [None])[0]


@pytest.mark.slow
@pytest.mark.parametrize("raw,dyr", list(_shipped_pss_e_cases()),
                         ids=lambda x: x.name if isinstance(x, Path) else str(x))
def test_every_pss_e_case_shipped_with_andes_imports_or_is_refused_in_one_line(raw, dyr):
    try:
        imp = import_grid(raw, dyr)
    except (ParameterError, ParameterFileError) as exc:
        msg = str(exc)
        assert "\n" not in msg and len(msg) < 400, msg
        # the reason names the step (the power flow, the .dyr) or the model and machine
        assert any(k in msg for k in ("power flow", ".dyr", "machine", "governor")), msg
        return
    assert imp.grid.groups and imp.h_sys > 0
    assert imp.total_load_mw > 0 and imp.total_generation_mw >= imp.total_load_mw * 0.95
