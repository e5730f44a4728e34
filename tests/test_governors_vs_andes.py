"""The generation groups' governor models (vsps_toolbox.models.blocks: tgov1, ieeeg1, hygov,
gast) against ANDES's TGOV1, IEEEG1, HYGOV and GAST, one machine each.

The ANDES case is a single-machine island built in code: bus 1 with a classical machine
(GENCLS, H = 5 s, so M = 2H = 10 s on its base Sn; ra = 0; no exciter needed) and its
governor, a lossless line (r = 0, x = 0.001 pu) to bus 2 with a constant-power load (the PQ
weights p2p = q2q = 1, p2i = p2z = 0: ANDES's default is constant impedance), and a load step
at t = 1 s (an ``Alter`` of the load's ``Ppf``), simulated for 20 s with ANDES's default fixed
step (1/30 s, trapezoidal). A single bus with no branch is flagged "islanded" by ANDES and
its TDS does nothing, hence the second bus and the line. With the line lossless and the load
constant-power the machine's electrical power equals the load at every instant (checked:
within 1e-6 pu), so the network's voltages have no effect on the frequency; GENCLS with
ra = 0 has te = Pe, and its swing equation M domega/dt = tm - te - D (omega - 1) is the
toolbox's single-bus equation. (A line resistance of r = 0.001 pu would deepen the nadir and
the deviation at 20 s by 0.15 % through the losses: measured with the TGOV1 case.)

The toolbox's case is the same machine as one GenerationGroup (capacity = Sn MW, dispatch =
the machine's P in MW, h_s = H, the governor's parameters by their ANDES names, all on the
machine base) on a grid with d_sys = D Sn / 100 (D on the machine base; ANDES converts it to
the system base the same way) and the same step in MW. Compared: the frequency deviation's
nadir (value, and time after the step; both refined by a parabola through the three samples
around the minimum) and the deviation at 20 s, each within 1 % relative. Measured (deviation
in pu; Hz = pu x 60):

    case         Sn   ANDES nadir          toolbox nadir        ANDES 20 s   toolbox 20 s  worst rel.
    TGOV1        100  -0.005742 @ 3.351 s  -0.005742 @ 3.351 s  -0.0023835   -0.0023835    6e-5
    TGOV1_vmax   400  -0.007527 @ 7.681 s  -0.007527 @ 7.682 s  -0.0051997   -0.0052006    2e-4
    IEEEG1       100  -0.008001 @ 3.694 s  -0.008000 @ 3.694 s  -0.0024868   -0.0024868    9e-5
    IEEEG1_rate  100  -0.010770 @ 4.641 s  -0.010769 @ 4.641 s  -0.0024990   -0.0024990    1e-4
    HYGOV        100  -0.011341 @ 4.153 s  -0.011339 @ 4.153 s  -0.0016189   -0.0016194    3e-4
    GAST         250  -0.002286 @ 1.958 s  -0.002285 @ 1.958 s  -0.0015686   -0.0015686    7e-4

(the nadir's relative error in time is taken on the time after the step).

Each case also checks that it exercises what it claims: the valve limit binds (TGOV1 VMAX)
or not (the others), IEEEG1's valve opening rate UO binds (IEEEG1 rate) or not, HYGOV's
velocity and gate limits do not bind, GAST stays below its load limit (its low-value gate
passes the speed governor's demand).

Where ANDES 2.0.0 deviates from the standard models (each verified with these cases; the
comparison avoids them):

* HYGOV's PI integrates the filtered error with gain 1 instead of 1/(r Tr): ANDES's ``Tr``
  is not used at all (its ``tr = r Tr`` service is computed and never read; Tr = 5, 10 and
  50 give the same trajectory), so ANDES's HYGOV is the standard one with Tr = 1/r (in
  system-base units, see below). The comparison uses r Tr = 1 (r = 0.2, Tr = 5). With
  Tr = 10 in both the 20 s deviation differs by 42 %.
* HYGOV's velocity limit is not the standard's: ANDES limits the rate of its integrator
  state to [-VELM - e_f/r, VELM - e_f/r] (e_f the filtered error) instead of the gate
  command's rate to [-VELM, VELM]; for e_f > r VELM the upper limit is negative and the gate
  is driven shut during an under-frequency (VELM = 0.01: ANDES's nadir -0.149 pu against the
  standard's -0.0165). The comparison keeps (1 + 1/r) max|e_f| below VELM (it is 0.053
  against VELM = 0.2). ANDES applies GMIN..GMAX to the integrator state, not to the gate
  command; neither binds here.
* HYGOV on a machine base Sn different from the 100 MVA system base: ANDES converts r, R
  (ipower), GMAX, GMIN, VELM, qNL and Dt (power) to the system base, but the integrators
  (the PI's and the water column's q) and the term Dt g domega stay in system-base units,
  so it behaves as the standard model with Tr = (Sn/Sb)/r, Tw (Sn/Sb) and Dt (Sn/Sb)
  (verified at Sn = 400 MVA: ANDES with Tw = 0.25, Dt = 0.075 equals the standard with
  Tw = 1, Dt = 0.3, Tr = 20 within 2e-4). Hence HYGOV is compared at Sn = 100 MVA.
* IEEEG1 on Sn different from the system base: K, PMAX, PMIN are converted (power), the
  valve rate limits UO, UC are not, so they act as UO Sb/Sn, UC Sb/Sn on the machine base
  (verified at Sn = 400 MVA with UO binding: ANDES with UO = 0.04, UC = -0.2 equals the
  standard with UO = 0.01, UC = -0.05 within 7e-4). Hence IEEEG1 is compared at Sn = 100 MVA.
* IEEEG1 without a second machine (``syn2`` empty) sends only the high-pressure fractions
  K1, K3, K5, K7 (normalized by the sum of all eight) to the machine, and the low-pressure
  ones go nowhere; it is then not even initialized in equilibrium (K2 = 0.2, K4 = 0.1: tm
  starts at 0.538 instead of 0.7 pu and the frequency falls from t = 0). The toolbox's group
  takes both shafts' power. The comparison has K2 = K4 = K6 = K8 = 0. Both normalize K1..K8
  to sum 1.
* TGOV1 (R ipower; VMAX, VMIN, Dt power) and GAST (R ipower; VMAX, VMIN, AT, Dt power; KT a
  ratio) convert consistently: they are compared at Sn = 400 and 250 MVA.

The first ANDES run of a fresh installation generates ANDES's code (about 13 s, into
``~/.andes/pycode``); after that each case takes about 1 s in ANDES and 0.2 s in the toolbox.
"""

from dataclasses import dataclass, field

import numpy as np
import pytest

andes = pytest.importorskip("andes")

from vsps_toolbox.models import GenerationGroup, GridParameters, build_plant  # noqa: E402
from vsps_toolbox.simulation import LoadStep, Scenario, simulate  # noqa: E402

T_STEP = 1.0
T_END = 20.0
RTOL = 0.01
SB = 100.0  # the system base, MVA (ANDES's config.mva and the toolbox's)


@dataclass(frozen=True)
class Case:
    gov: str
    params: dict[str, float]
    sn: float = 100.0  # MVA (= the group's capacity, MW)
    p0: float = 0.7  # dispatch, pu of Sn
    dp: float = 0.05  # load step, pu of Sn
    d: float = 0.0  # machine damping, pu on Sn
    h: float = 5.0  # s on Sn
    expect: dict = field(default_factory=dict)  # which limits bind


IEEEG1 = dict(K=20.0, T1=0.5, T2=0.15, T3=0.2, UO=0.1, UC=-0.2, PMAX=1.0, PMIN=0.0,
              T4=0.3, K1=0.3, K2=0.0, T5=7.0, K3=0.3, K4=0.0, T6=0.6, K5=0.2, K6=0.0,
              T7=8.0, K7=0.2, K8=0.0)

CASES = {
    # reheat steam unit with turbine damping; the valve stays inside VMIN..VMAX
    "TGOV1": Case("TGOV1", dict(R=0.05, T1=0.4, T2=2.0, T3=7.0, VMAX=1.0, VMIN=0.2, Dt=1.0),
                  expect=dict(vmax_binds=False)),
    # 3 % headroom for a 4 % step: the valve sits at VMAX, the load damping D takes the rest
    "TGOV1_vmax": Case("TGOV1", dict(R=0.05, T1=0.4, T2=2.0, T3=7.0, VMAX=0.83, VMIN=0.2,
                                     Dt=0.5),
                       sn=400.0, p0=0.8, dp=0.04, d=2.0, expect=dict(vmax_binds=True)),
    # lead-lag T2/T1, four stages with a second reheater T7/K7, high-pressure shaft only
    "IEEEG1": Case("IEEEG1", IEEEG1, expect=dict(uo_binds=False)),
    "IEEEG1_rate": Case("IEEEG1", {**IEEEG1, "UO": 0.04}, expect=dict(uo_binds=True)),
    # r Tr = 1 (ANDES's PI equals the standard only then)
    "HYGOV": Case("HYGOV", dict(R=0.04, r=0.2, Tr=5.0, Tf=0.05, Tg=0.5, VELM=0.2, GMAX=1.0,
                                GMIN=0.0, Tw=1.0, At=1.2, Dt=0.3, qNL=0.08)),
    # below the load limit AT: the low-value gate passes the speed governor's demand
    "GAST": Case("GAST", dict(R=0.04, T1=0.4, T2=0.1, T3=3.0, AT=0.95, KT=2.0, VMAX=1.0,
                              VMIN=0.0, Dt=0.5),
                 sn=250.0, dp=0.04),
}


def _andes_run(c: Case):
    """The single-machine island in ANDES; returns (t, domega, system)."""
    andes.config_logger(stream_level=50, file=False)
    ss = andes.System(default_config=True, no_output=True)
    p_mw = c.p0 * c.sn
    for i in (1, 2):
        ss.add("Bus", dict(idx=i, name=f"B{i}", Vn=20.0, v0=1.0, a0=0.0))
    ss.add("Slack", dict(idx=1, bus=1, Sn=c.sn, Vn=20.0, v0=1.0, a0=0.0, p0=p_mw / SB, q0=0.0,
                         pmax=99.0, pmin=-99.0, qmax=99.0, qmin=-99.0))
    ss.add("Line", dict(idx="Ln1", bus1=1, bus2=2, Vn1=20.0, Vn2=20.0, r=0.0, x=0.001, b=0.0))
    ss.add("PQ", dict(idx="L1", bus=2, Vn=20.0, p0=p_mw / SB, q0=0.0))
    ss.add("GENCLS", dict(idx=1, bus=1, gen=1, Sn=c.sn, Vn=20.0, fn=60.0, M=2.0 * c.h, D=c.d,
                          ra=0.0, xd1=0.3))
    ss.add(c.gov, dict(c.params, idx=1, syn=1))
    ss.add("Alter", dict(t=T_STEP, model="PQ", dev="L1", src="Ppf", attr="v", method="+",
                         amount=c.dp * c.sn / SB))
    ss.setup()
    ss.PQ.config.p2p, ss.PQ.config.p2i, ss.PQ.config.p2z = 1.0, 0.0, 0.0
    ss.PQ.config.q2q, ss.PQ.config.q2i, ss.PQ.config.q2z = 1.0, 0.0, 0.0
    assert ss.PFlow.run()
    ss.TDS.config.tf = T_END
    ss.TDS.config.no_tqdm = 1
    ss.TDS.run()
    assert ss.exit_code == 0 and ss.dae.t == pytest.approx(T_END)
    t = np.asarray(ss.dae.ts.t)
    return t, ss.dae.ts.x[:, ss.GENCLS.omega.a[0]] - 1.0, ss


def _toolbox_run(c: Case):
    g = GenerationGroup("g", c.gov, c.sn, c.p0 * c.sn, h_s=c.h, params=c.params)
    grid = GridParameters((g,), d_sys=c.d * c.sn / SB)
    plant = build_plant(grid, [], [])
    res = simulate(plant, [], Scenario("step", (LoadStep(T_STEP, c.dp * c.sn),)), T_END,
                   progress=False)
    df = res.to_pandas()
    return df.index.to_numpy(), df["omega_pcc"].to_numpy() - 1.0, df


def _nadir(t, dw):
    """(time, value) of the minimum, refined by a parabola through the three samples there."""
    i = int(np.argmin(dw))
    assert 0 < i < len(t) - 1, "the minimum is at an end of the run"
    a, b, _ = np.polyfit(t[i - 1:i + 2], dw[i - 1:i + 2], 2)
    tn = -b / (2.0 * a)
    return tn, float(np.polyval([a, b, _], tn))


def _x(ss, var):
    return ss.dae.ts.x[:, var.a[0]]


def _y(ss, var):
    return ss.dae.ts.y[:, var.a[0]]


def _check_limits(c: Case, ss, df):
    """That the case exercises what it claims (in both programs where they expose it)."""
    m = ss.models[c.gov]
    s = c.sn / SB  # ANDES's governor variables are on the system base
    p = c.params
    if c.gov == "TGOV1":
        v = _x(ss, m.LAG_y) / s
        v_tb = df["tgov_v[g]"].to_numpy() + c.p0
        assert v.min() > p["VMIN"] and v_tb.min() > p["VMIN"]
        if c.expect["vmax_binds"]:
            assert v.max() == pytest.approx(p["VMAX"], abs=1e-6)
            assert v_tb.max() == pytest.approx(p["VMAX"], abs=1e-5)
        else:
            assert v.max() < p["VMAX"] - 0.1 and v_tb.max() < p["VMAX"] - 0.1
    elif c.gov == "IEEEG1":
        gate = _x(ss, m.IAW_y) / s
        assert p["PMIN"] < gate.min() and gate.max() < p["PMAX"]
        speed = _y(ss, m.vs)  # the valve speed before its limiter, pu/s
        speed_tb = np.gradient(df["g1_gv[g]"].to_numpy(), df.index.to_numpy())
        assert speed.min() > p["UC"]
        if c.expect["uo_binds"]:
            assert speed.max() > 1.5 * p["UO"]
            assert speed_tb.max() == pytest.approx(p["UO"], rel=1e-3)
        else:
            assert speed.max() < 0.9 * p["UO"] and speed_tb.max() < 0.9 * p["UO"]
    elif c.gov == "HYGOV":
        e_f = _x(ss, m.LG_y)
        assert (1.0 + 1.0 / p["r"]) * np.abs(e_f).max() < 0.5 * p["VELM"]  # ANDES's limit
        cmd = df["hygov_c[g]"].to_numpy()
        assert np.abs(np.gradient(cmd, df.index.to_numpy())).max() < 0.5 * p["VELM"]
        for gate in (_x(ss, m.gtpos) / s, _y(ss, m.dg) / s, cmd):
            assert p["GMIN"] < gate.min() and gate.max() < p["GMAX"]
    elif c.gov == "GAST":
        assert (_y(ss, m.v9) - _y(ss, m.pd)).min() / s > 0.1  # the load limit is far above
        v = _x(ss, m.LAG_y) / s
        assert p["VMIN"] < v.min() and v.max() < p["VMAX"]


@pytest.mark.parametrize("name", list(CASES))
def test_group_frequency_response_equals_andes_single_machine(name):
    """Nadir (value and time after the step) and the deviation at 20 s within 1 %."""
    c = CASES[name]
    ta, wa, ss = _andes_run(c)
    tt, wt, df = _toolbox_run(c)

    # the island is lossless and the load constant-power: the machine delivers the load
    pe = _y(ss, ss.GENCLS.Pe) * SB / c.sn
    after = ta > T_STEP + 1e-9
    assert np.abs(pe[after] - (c.p0 + c.dp)).max() < 1e-6
    assert np.abs(pe[ta < T_STEP - 1e-9] - c.p0).max() < 1e-6
    assert np.abs(wa[ta < T_STEP - 1e-9]).max() < 1e-9  # ANDES starts in equilibrium
    _check_limits(c, ss, df)

    tn_a, n_a = _nadir(ta, wa)
    tn_t, n_t = _nadir(tt, wt)
    end_a, end_t = float(np.interp(T_END, ta, wa)), float(np.interp(T_END, tt, wt))
    figures = (f"{name}: ANDES nadir {n_a:.6f} pu @ {tn_a:.3f} s, 20 s {end_a:.7f}; "
               f"toolbox nadir {n_t:.6f} pu @ {tn_t:.3f} s, 20 s {end_t:.7f}")
    assert n_a == pytest.approx(n_t, rel=RTOL), figures
    assert tn_a - T_STEP == pytest.approx(tn_t - T_STEP, rel=RTOL), figures
    assert end_a == pytest.approx(end_t, rel=RTOL), figures
    assert n_t < end_t < 0.0, figures  # a real nadir, below the value at 20 s
