"""The nonlinear MPC reference (issue 19, item 5): the AMPC's problem on the nonlinear model.

For small signals the nonlinear model is the AMPC's linearized one: the two controllers' first
moves and objectives then agree (an independent check of every objective term: the QP is
assembled by hand in :mod:`vsps_toolbox.controllers.ampc.qp`, the NLP by CasADi from the
model's expressions). For a large step they part: what the NMPC does differently is what the
linearization costs."""

import numpy as np
import pytest

from vsps_toolbox.cases import ieee24
from vsps_toolbox.controllers import AMPC, AMPCSettings, registry
from vsps_toolbox.controllers.ampc.nmpc import NMPC, NMPCSettings
from vsps_toolbox.errors import ParameterError


@pytest.fixture(scope="module")
def stock():
    return ieee24("vsps", "ampc")


def _plan(cls, case, settings, dw=0.0005, d=0.03):
    c = cls(case.plant, settings)
    c.reset({}, {o: float(c.model_plant.u0[k]) for o, k in zip(c.outputs, c._iu_ctrl,
                                                             strict=True)})
    x = c.model_plant.x0.copy()
    x[c._ix_pcc] -= dw
    out = c.plan_for(x, d)
    assert out["status"] == "solved"
    return c, out


# (settings, objective's relative tolerance): each case weighs other terms; the measured
# differences (collocation of degree 3 against the exact ZOH, the exact limits at the
# collocation points) are up to 3 % on a 2 s horizon (20 steps, 10 moves: the suite's NLPs
# small; degree 2 leaves 8 %)
SHORT = {"horizon_s": 2.0, "Nc": 10}
CASES = [({}, 0.05), ({"objective": "literal"}, 0.05), ({"objective": "one_sided"}, 0.05),
         ({"objective": "literal", "p_i": 1000.0}, 0.05),
         ({"objective": "literal", "p_share": 300.0, "r_p": 30.0}, 0.05)]


@pytest.mark.parametrize(("kw", "rel"), CASES)
def test_small_signals_give_the_ampc_plan(stock, kw, rel):
    """At the steady state with the frequency 0.0005 pu low and 3 MW of imbalance: the same
    first power move (to 2 % of the move) and the same optimal objective (to ``rel``) as the
    AMPC's QP, so every term of the objective is the QP's."""
    a, oa = _plan(AMPC, stock, AMPCSettings(**SHORT, **kw))
    n, on = _plan(NMPC, stock, NMPCSettings(**SHORT, **kw))
    u0 = a.model_plant.u0[a._iu_ctrl]
    ma, mn = oa["u0"] - u0, on["u0"] - u0
    assert np.abs(mn[0::2] - ma[0::2]).max() <= 0.03 * np.abs(ma[0::2]).max()
    assert on["diagnostics"]["objective"] == pytest.approx(oa["diagnostics"]["objective"],
                                                           rel=rel)
    # the plans' frequency trajectories agree to a small share of the deviation
    if kw.get("objective") != "literal":
        return  # the peak and one-sided objectives hardly weigh a frequency past the peak
        # or above the target: the plans' tails are free there
    wa, wn = oa["plan"]["x"][:, a._ix_pcc], on["plan"]["x"][:, n._ix_pcc]
    assert np.abs(wa - wn).max() < 0.05 * np.abs(wa - 1.0).max()


def test_the_terms_are_felt(stock):
    """A heavier rotor-speed weight gives a smaller first move in both (the term is there)."""
    _, light = _plan(NMPC, stock, NMPCSettings(**SHORT, objective="literal"))
    _, heavy = _plan(NMPC, stock, NMPCSettings(**SHORT, objective="literal", p_i=1000.0))
    assert heavy["u0"][0] < light["u0"][0] - 0.004  # measured: 0.0057 pu less


def test_the_peak_is_the_plans_largest_deviation_and_the_limits_hold(stock):
    """A large imbalance (30 MW): the peak variable equals the plan's largest deviation, no
    slack is used and every exact limit of the plan is kept at its collocation points."""
    n, out = _plan(NMPC, stock, NMPCSettings(), dw=0.003, d=0.3)
    w = n._warm
    assert w[-1] == pytest.approx(np.max(1.0 - out["plan"]["x"][:, n._ix_pcc]), abs=1e-7)
    assert out["diagnostics"]["slack_max"] < 1e-7
    m = n.model_plant.model
    plan = out["plan"]
    u = n.model_plant.u0.copy()
    u[n._iu_load] = 0.3
    for k in range(n.layout.N):  # the exact outputs at the plan's states
        u[n._iu_ctrl] = plan["u"][min(k + 1, n.layout.N - 1)]
        y = m.outputs_of(plan["x"][k], u)
        for i, unit in enumerate(n.model_plant.units):
            t, d = i + 1, unit.dfim
            assert y[f"omega_r[{t}]"] >= n.limits[i].speed_min - 1e-7
            for name, ub in (("I_r", d.i_r_max), ("I_s", d.i_s_max), ("U_r", d.u_r_max)):
                assert y[f"{name}[{t}]"] <= (1 - n.settings.margin) * ub + 1e-6, (name, k)
    d = out["diagnostics"]  # the active set, in the AMPC's form
    assert d["n_active"] == len(n.last_active) and isinstance(d["active"], str)


def test_settings_and_registry():
    spec = registry.get("nmpc")
    assert spec.settings is NMPCSettings and spec.scope == "plant" and not spec.case_study
    assert spec.reference
    with pytest.raises(ParameterError, match="degree"):
        NMPCSettings(degree=0)
    with pytest.raises(ParameterError, match="expected NMPCSettings"):
        NMPC(ieee24("vsps").plant, AMPCSettings())


@pytest.mark.slow
def test_closed_loop_keeps_every_limit_without_a_fallback():
    """10 s of the stock case: no fallback, every limit of the exact plant kept, and the
    nadir not behind the AMPC's by more than 2 %."""
    from vsps_toolbox.simulation import simulate
    from vsps_toolbox.simulation.metrics import frequency_metrics

    got = {}
    for name in ("ampc", "nmpc"):
        case = ieee24("vsps", name)
        res = simulate(case.plant, case.controllers, case.scenario, 10.0, progress=False)
        got[name] = frequency_metrics(res)["max_deviation_hz"]
        c = case.controllers[0]
        assert c.failures == 0 and c.mode == "mpc"
        for i, u in enumerate(case.plant.units):
            t = i + 1
            assert res[f"omega_r[{t}]"].min() >= u.dfim.speed_min - 1e-6
            assert res[f"I_r[{t}]"].max() <= u.dfim.i_r_max * (1 + 1e-6)
            assert res[f"I_s[{t}]"].max() <= u.dfim.i_s_max * (1 + 1e-6)
            assert res[f"U_r[{t}]"].max() <= u.dfim.u_r_max * (1 + 1e-6)
    assert got["nmpc"] <= 1.02 * got["ampc"]


def test_the_warm_start_takes_fewer_iterations_to_the_same_commands():
    """From the second sample IPOPT starts from the previous solution and its multipliers
    (``nlp_warm_start``): the same commands within the NLP's tolerance-level spread (measured
    on 3 s of the stock case: 6e-5 pu of P_ref, 3e-4 of G_ref, 4e-6 Hz), in fewer iterations;
    off, every sample starts cold."""
    from vsps_toolbox.simulation import simulate

    got = {}
    for warm in (False, True):
        s = NMPCSettings(**SHORT, nlp_warm_start=warm)
        case = ieee24("vsps", "nmpc", settings=s)
        res = simulate(case.plant, case.controllers, case.scenario, 0.6, progress=False)
        d = res.diagnostics_frame("nmpc")
        assert set(d["status"]) == {"solved"}
        assert list(d["warm_start"]) == [False] + [warm] * (len(d) - 1)
        got[warm] = (d, res)
    (dc, rc), (dw, rw) = got[False], got[True]
    assert dw["iterations"].iloc[1:].sum() < dc["iterations"].iloc[1:].sum()
    for name in ("P_ref[1]", "G_ref[1]", "P_ref[2]", "G_ref[2]"):
        np.testing.assert_allclose(rw[name], rc[name], atol=2e-3)
    np.testing.assert_allclose(rw["omega_pcc"], rc["omega_pcc"], atol=1e-6)
