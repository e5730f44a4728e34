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
    ampc, _, end = _plan(stock, d_hat)
    # a load increase: the rotors still decelerating at the horizon's end (a decrease: still
    # accelerating), by far more than the solver's tolerance
    assert np.all(np.sign(d_hat) * end < -1e-4)
    assert ampc.last_qp["G"].shape[0] == ampc.layout.n_in


@pytest.mark.parametrize("d_hat", [3.0, -3.0])
def test_the_rows_stop_the_rotor_at_the_horizons_end(stock, d_hat):
    ampc, r, end = _plan(stock, d_hat, terminal_speed=True, terminal_after=0.0)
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
    got = {f: _plan(stock, 3.0, formulation=f, terminal_speed=True, terminal_after=0.0)
           for f in ("sparse", "condensed")}
    u = {f: r["u0"] for f, (_, r, _) in got.items()}
    np.testing.assert_allclose(u["condensed"], u["sparse"], rtol=0, atol=1e-7)
    obj = {f: r["diagnostics"]["objective"] for f, (_, r, _) in got.items()}
    assert obj["condensed"] == pytest.approx(obj["sparse"], rel=1e-7)


def test_terminal_after_is_range_checked(stock):
    with pytest.raises(ParameterError, match="terminal_after"):
        stock[1].replace(terminal_after=-1.0)
