"""The AMPC's terminal speed rows (``AMPCSettings.terminal_speed``): each rotor no longer
giving up speed at the horizon's last step (a load increase; not taking it up, a decrease),
from ``terminal_after`` seconds after the event on, the same in both formulations."""

import numpy as np
import pytest

from vsps_toolbox.cases import ieee24
from vsps_toolbox.controllers import AMPC
from vsps_toolbox.errors import ParameterError


@pytest.fixture(scope="module")
def stock():
    case = ieee24("vsps", "ampc")
    return case.plant, case.controllers[0].settings


def _plan(stock, d_hat, formulation="condensed", t=0.0, **kw):
    plant, base = stock
    ampc = AMPC(plant, base.replace(formulation=formulation, sqp_iterations=1, **kw))
    r = ampc.plan_for(ampc.model_plant.x0, d_hat=d_hat, t=t)
    assert r["status"] == "solved"
    X = r["plan"]["x"]
    end = X[-1, ampc._ix_speed] - X[-2, ampc._ix_speed]  # each rotor's last step, pu
    return ampc, r, end


@pytest.mark.parametrize("d_hat", [3.0, -3.0])
def test_without_the_rows_the_plan_ends_spending_the_rotor(stock, d_hat):
    ampc, _, end = _plan(stock, d_hat, terminal_speed=False)
    # a load increase: the rotors still decelerating at the horizon's end (a decrease: still
    # accelerating), by far more than the solver's tolerance
    assert np.all(np.sign(d_hat) * end < -1e-4)
    assert ampc.last_qp["G"].shape[0] == ampc.layout.n_in


@pytest.mark.parametrize("d_hat", [3.0, -3.0])
def test_the_rows_stop_the_rotor_at_the_horizons_end(stock, d_hat):
    ampc, r, end = _plan(stock, d_hat, terminal_speed=True, terminal_after=0.0,
                         terminal_form="step", terminal_decay=0.0)
    n = ampc.layout.n
    assert ampc.last_qp["G"].shape[0] == ampc.layout.n_in + n
    slack = ampc.layout.s(ampc._z)[-1, 1, :]  # each unit's mechanical slack at step N
    assert np.all(np.sign(d_hat) * end >= -slack - 1e-9)
    np.testing.assert_allclose(end, 0.0, atol=1e-9)  # binding, and met without slack
    assert {("terminal_speed", i + 1, ampc.layout.N) for i in range(n)} <= set(ampc.last_active)


def test_the_rows_wait_for_terminal_after(stock):
    ampc, _, end = _plan(stock, 3.0, terminal_speed=True, terminal_after=5.0, t=0.0)
    assert ampc.last_qp["G"].shape[0] == ampc.layout.n_in
    assert np.all(end < -1e-4)


def test_no_rows_below_the_imbalance_threshold(stock):
    ampc, _, _ = _plan(stock, 0.01, terminal_speed=True, terminal_after=0.0)
    assert ampc.last_qp["G"].shape[0] == ampc.layout.n_in


def test_sparse_and_condensed_give_the_same_plan_with_the_rows(stock):
    got = {f: _plan(stock, 3.0, formulation=f, terminal_speed=True, terminal_after=0.0,
                    terminal_form="step", terminal_decay=0.0)
           for f in ("sparse", "condensed")}
    u = {f: r["u0"] for f, (_, r, _) in got.items()}
    np.testing.assert_allclose(u["condensed"], u["sparse"], rtol=0, atol=1e-7)
    obj = {f: r["diagnostics"]["objective"] for f, (_, r, _) in got.items()}
    assert obj["condensed"] == pytest.approx(obj["sparse"], rel=1e-7)


def test_terminal_after_is_range_checked(stock):
    with pytest.raises(ParameterError, match="terminal_after"):
        stock[1].replace(terminal_after=-1.0)


# -- the settled form (terminal_form = "settled") and the decay (terminal_decay) ------------

def _settled_exact(ampc, x, u):
    """Each rotor's acceleration with its unit's servo, water column and converter at their
    steady state for the state ``x``'s other states and the inputs ``u``: the nonlinear model,
    solved by fsolve (independent of the QP's linearization)."""
    from scipy.optimize import fsolve

    m = ampc.model_plant.model
    F, w = ampc.problem.terminal.fast, ampc.problem.terminal.speed

    def f(xx):
        return np.asarray(m.f(xx, u, m.p0)).ravel()

    def res(xf):
        xx = x.copy()
        xx[F] = xf
        return f(xx)[F]

    xf = fsolve(res, x[F], xtol=1e-13)
    assert np.abs(res(xf)).max() < 1e-12
    xx = x.copy()
    xx[F] = xf
    return f(xx)[w]


@pytest.fixture(scope="module")
def settled(stock):
    plant, base = stock
    return AMPC(plant, base.replace(terminal_speed=True, terminal_form="settled"))


def test_the_settling_states_are_each_units_servo_water_and_converter(settled):
    names = settled.model_plant.model.states
    got = sorted(names[k] for k in settled.problem.terminal.fast)
    assert got == sorted(f"{s}[{i}]" for s in ("gv", "G", "q", "P_e") for i in (1, 2))


def test_the_settled_acceleration_is_the_first_order_taylor_expansion_of_the_exact(settled):
    """``c + M_x dx + M_u du`` against the exact settled acceleration of the nonlinear model:
    equal at the point, and the difference shrinking with the square of the step."""
    a = settled
    mp = a.model_plant
    m = mp.model
    x0, u0 = mp.x0.copy(), mp.u0.copy()
    st = a.predictor.at(x0, u0)
    c, Mx, Mu = a.problem.settled_rotor_rows(st, x0, u0, 0)
    np.testing.assert_allclose(c, _settled_exact(a, x0, u0), atol=1e-12)  # a steady state
    dx = np.zeros(len(x0))
    for name, v in (("omega_r[1]", -0.01), ("omega_r[2]", 0.005), ("omega_pcc", -0.004),
                    ("q[1]", 0.05)):  # q settles: its deviation must not count
        dx[m.index("state", name)] = v
    du = np.array([0.06, 0.04, 0.03, 0.02])  # P_ref[1], G_ref[1], P_ref[2], G_ref[2]
    errs = []
    for h in (0.2, 0.1, 0.05):
        u = u0.copy()
        u[a._iu_ctrl] += h * du
        exact = _settled_exact(a, x0 + h * dx, u)
        lin = c + Mx @ (h * dx) + Mu @ (h * du)
        errs.append(np.abs(lin - exact).max())
        # the step moves it by far more than the linearization's error
        assert errs[-1] < 0.15 * np.abs(exact - c).min()
    assert 3.0 < errs[0] / errs[1] < 5.0 and 3.0 < errs[1] / errs[2] < 5.0  # second order


def test_the_settled_rows_count_the_gate_and_the_converter_at_their_commands(settled):
    """The power command settles into the converter's power (-1/(2 H omega) per pu, the
    swing equation), and a gate command's remaining travel raises the rotor's acceleration:
    the step form sees neither of the last commands."""
    a = settled
    mp = a.model_plant
    st = a.predictor.at(mp.x0, mp.u0)
    _, Mx, Mu = a.problem.settled_rotor_rows(st, mp.x0, mp.u0, 0)
    for i, u in enumerate(mp.units):
        w = mp.x0[a._ix_speed[i]]
        assert Mu[i, 2 * i] == pytest.approx(-1.0 / (2.0 * u.shaft.h * w), rel=1e-9)
        assert Mu[i, 2 * i + 1] > 0.1  # opening the gate: more power once the water follows
    np.testing.assert_array_equal(Mx[:, a.problem.terminal.fast], 0.0)


@pytest.mark.parametrize("d_hat", [3.0, -3.0])
@pytest.mark.parametrize("decay", [0.0, 0.3])
def test_the_plan_keeps_the_settled_rows(stock, d_hat, decay):
    """The plan's last state and command meet ``sign (domega/dt + decay (omega_N -
    omega_lim)) >= 0`` with the settled acceleration without slack; binding without a decay
    (a rotor spent without the rows)."""
    ampc, r, _ = _plan(stock, d_hat, terminal_speed=True, terminal_after=0.0,
                       terminal_form="settled", terminal_decay=decay, terminal_ramp=False)
    L, n = ampc.layout, ampc.layout.n
    x_hat, u_lin = ampc._origin
    c, Mx, Mu = ampc.problem.settled_rotor_rows(ampc._lin, x_hat, u_lin, len(ampc._lin.xbar) - 1)
    z = ampc._z
    dxN, du = L.x(z)[-1], L.u(z)[-1]
    acc = c + Mx @ dxN + Mu @ du
    wN = x_hat[ampc._ix_speed] + dxN[ampc._ix_speed]
    sign = np.sign(d_hat)
    lim = np.array([lim.speed_min if sign > 0 else lim.speed_max
                    for lim in ampc.problem.limits])
    slack = L.s(z)[-1, 1, :]
    row = sign * (acc + decay * (wN - lim)) * ampc.settings.sample_time
    np.testing.assert_allclose(slack, 0.0, atol=1e-9)
    assert np.all(row >= -1e-8)  # met without slack
    if decay == 0.0:  # binding: without the rows the plan spends the rotor
        np.testing.assert_allclose(row, 0.0, atol=1e-8)
        assert {("terminal_speed", i + 1, L.N) for i in range(n)} <= set(ampc.last_active)


def test_a_decay_lets_the_rotor_still_give_up_speed_less_near_its_floor(stock):
    """With a decay the rotor's settled deceleration at the horizon's end is the decay times
    its margin: larger than without, and proportional to the margin."""
    acc = {}
    for decay in (0.0, 0.3):
        ampc, _, _ = _plan(stock, 3.0, terminal_speed=True, terminal_after=0.0,
                           terminal_form="settled", terminal_decay=decay, terminal_ramp=False)
        x_hat, u_lin = ampc._origin
        c, Mx, Mu = ampc.problem.settled_rotor_rows(ampc._lin, x_hat, u_lin,
                                                    len(ampc._lin.xbar) - 1)
        L = ampc.layout
        acc[decay] = c + Mx @ L.x(ampc._z)[-1] + Mu @ L.u(ampc._z)[-1]
    np.testing.assert_allclose(acc[0.0], 0.0, atol=1e-7)
    assert np.all(acc[0.3] < -1e-3)


def test_sparse_and_condensed_give_the_same_plan_with_the_settled_rows(stock):
    got = {f: _plan(stock, 3.0, formulation=f, terminal_speed=True, terminal_after=0.0,
                    terminal_form="settled", terminal_decay=0.3, terminal_ramp=False)
           for f in ("sparse", "condensed")}
    u = {f: r["u0"] for f, (_, r, _) in got.items()}
    np.testing.assert_allclose(u["condensed"], u["sparse"], rtol=0, atol=1e-7)
    obj = {f: r["diagnostics"]["objective"] for f, (_, r, _) in got.items()}
    assert obj["condensed"] == pytest.approx(obj["sparse"], rel=1e-7)


def test_terminal_form_and_decay_are_checked(stock):
    with pytest.raises(ParameterError, match="terminal_form"):
        stock[1].replace(terminal_form="exact")
    with pytest.raises(ParameterError, match="terminal_decay"):
        stock[1].replace(terminal_decay=-0.1)


def test_the_ramp_eases_the_decay_in(stock):
    """With the ramp the decay the rows allow is max(decay, 1 / (t + T_s)), t the time since
    they first applied: 1 / T_s at their onset, the setting's decay from 1 / decay - T_s on."""
    plant, base = stock
    ampc = AMPC(plant, base.replace(sqp_iterations=1, terminal_decay=0.4, terminal_ramp=True,
                                    terminal_after=1.0))
    x0, Ts = ampc.model_plant.x0, ampc.settings.sample_time
    ampc.plan_for(x0, d_hat=3.0, t=0.0)  # the event starts: no rows yet
    got = {}
    for t in (1.0, 1.5, 3.4, 5.0):
        got[t] = ampc.plan_for(x0, d_hat=3.0, t=t)["diagnostics"]["terminal_decay"]
    assert got[1.0] == pytest.approx(1.0 / Ts)
    assert got[1.5] == pytest.approx(1.0 / (0.5 + Ts))
    assert got[3.4] == pytest.approx(1.0 / (2.4 + Ts))
    assert got[5.0] == pytest.approx(0.4)


def test_a_servo_on_its_stop_falls_back_to_the_step_form(settled):
    """Where the settling states have no steady state (the servo resting on a stop: its
    position's row of A zero), the settled rows are not formed (``assemble`` then uses the
    speed's last step); a bad form and stages without their continuous model are refused."""
    import dataclasses

    from vsps_toolbox.controllers.ampc.qp import TerminalRows

    a = settled
    mp = a.model_plant
    st = a.predictor.at(mp.x0, mp.u0)
    stuck = dataclasses.replace(st, A=st.A.copy())
    stuck.A[0, mp.model.index("state", "G[1]"), :] = 0.0
    assert a.problem.settled_rotor_rows(stuck, mp.x0, mp.u0, 0) is None
    assert a.problem._settled_rows(stuck, mp.x0, mp.u0, 0, 1.0, 0.0) is None
    with pytest.raises(ParameterError, match="form = 'exact'"):
        TerminalRows(form="exact")
    with pytest.raises(ParameterError, match="continuous model"):
        a.problem.settled_rotor_rows(dataclasses.replace(st, A=None), mp.x0, mp.u0, 0)


def test_the_step_form_with_a_decay_lets_the_speed_fall_by_the_decay_times_its_margin(stock):
    """The step form's decay: ``sign ((omega_N - omega_N-1) + decay T_s (omega_N -
    omega_lim)) >= 0``, met, and binding: the rotor still falls at the horizon's end by the
    decay times its margin per sample."""
    ampc, _, end = _plan(stock, 3.0, terminal_speed=True, terminal_after=0.0,
                         terminal_form="step", terminal_decay=0.3, terminal_ramp=False)
    x_hat, _ = ampc._origin
    wN = x_hat[ampc._ix_speed] + ampc.layout.x(ampc._z)[-1, ampc._ix_speed]
    floor = np.array([lim.speed_min for lim in ampc.problem.limits])
    allowed = -0.3 * ampc.settings.sample_time * (wN - floor)
    np.testing.assert_allclose(end, allowed, atol=1e-8)
    assert np.all(end < -1e-4)
