"""The condensed QP: the states eliminated with the stage models is the same problem as the
sparse one (an identity for every choice of the free variables, and the same solution), the
slacks shared over the horizon, and the formulation the AMPC picks."""

import numpy as np
import piqp
import pytest

from vsps_toolbox.cases import ieee24
from vsps_toolbox.controllers import AMPC, AMPCSettings
from vsps_toolbox.controllers.ampc.condensed import Condenser, dense_cost, prefer_condensed, sparse_cost
from vsps_toolbox.controllers.ampc.qp import MPCLayout
from vsps_toolbox.simulation import simulate


def _transient_qp(slack_scope: str, T: float = 1.5):
    """A fresh AMPC (sparse) stopped in the stock transient, the gate at its rate limit."""
    case = ieee24("vsps", "ampc")
    s = case.controllers[0].settings.replace(slack_scope=slack_scope, formulation="sparse",
                                             sqp_iterations=1)
    ampc = AMPC(case.plant, s)
    res = simulate(case.plant, [ampc], case.scenario, T, progress=False)
    assert "gate_rate" in res.diagnostics_frame("ampc")["active"].iloc[-1]
    return ampc, ampc._qp


@pytest.fixture(scope="module", params=["horizon", "step"])
def transient(request):
    return _transient_qp(request.param)


def _objective(qp, z):
    Pu = qp["P"]
    return float(z @ (Pu @ z) - 0.5 * Pu.diagonal() @ (z * z) + qp["c"] @ z + qp["const"])


def test_every_choice_of_the_free_variables_meets_the_sparse_equalities(transient):
    ampc, qp = transient
    cond = Condenser(ampc.layout)
    dense, z0, Z = cond.condense(qp)
    rng = np.random.default_rng(3)
    for _ in range(3):
        y = rng.normal(size=cond.ny) * 0.01
        z = z0 + Z @ y
        # the dynamics, the move blocking and the chains hold exactly
        np.testing.assert_allclose(qp["A"] @ z, qp["b"], rtol=0, atol=1e-12)
        # the same objective and the same rows
        dense_obj = 0.5 * y @ dense["P"] @ y + dense["c"] @ y + dense["const"]
        assert dense_obj == pytest.approx(_objective(qp, z), rel=1e-11, abs=1e-11)
        np.testing.assert_allclose(dense["G"] @ y - dense["h_u"], qp["G"] @ z - qp["h_u"],
                                   rtol=0, atol=1e-11)


def test_the_free_variables_bounds_are_every_bound_they_stand_for(transient):
    ampc, qp = transient
    cond = Condenser(ampc.layout)
    dense, _, _ = cond.condense(qp)
    L = ampc.layout
    # the power command of every step (a blocked step's is its move's) keeps its range
    yl, yu = dense["x_l"], dense["x_u"]
    for m in range(L.N):
        for j in range(0, L.nu, 2):
            k = cond.move_of[m] * L.nu + j
            assert yl[k] >= qp["x_l"][L.iu[m] + j] - 1e-15
            assert yu[k] <= qp["x_u"][L.iu[m] + j] + 1e-15
    # and nothing tighter than the move step's own
    moves = np.asarray(L.moves)
    np.testing.assert_array_equal(yl[:len(moves) * L.nu], qp["x_l"][
        (L.iu[moves][:, None] + np.arange(L.nu)).ravel()])


def test_the_condensed_qp_gives_the_sparse_plan(transient):
    ampc, qp = transient
    s = ampc.settings
    z_sparse = ampc._z
    cond = Condenser(ampc.layout)
    dense, z0, Z = cond.condense(qp)
    solver = piqp.DenseSolver()
    solver.settings.eps_abs, solver.settings.eps_rel = s.eps_abs, s.eps_rel
    solver.settings.preconditioner_scale_cost = True
    solver.setup(**{k: dense[k] for k in ("P", "c", "G", "h_l", "h_u", "x_l", "x_u")})
    assert solver.solve() == piqp.PIQP_SOLVED
    z = z0 + Z @ np.array(solver.result.x)
    L = ampc.layout
    np.testing.assert_allclose(L.u(z)[0], L.u(z_sparse)[0], rtol=0, atol=1e-7)
    assert _objective(qp, z) == pytest.approx(_objective(qp, z_sparse), rel=1e-7)


def test_the_ampc_condensed_in_closed_loop_equals_the_sparse_one():
    runs = {}
    for form in ("sparse", "condensed"):
        case = ieee24("vsps", "ampc")
        s = case.controllers[0].settings.replace(slack_scope="horizon", formulation=form,
                                                 screening=0.0)
        ampc = AMPC(case.plant, s)
        assert ampc.formulation == form
        res = simulate(case.plant, [ampc], case.scenario, 2.0, progress=False)
        d = res.diagnostics_frame("ampc")
        assert (d["status"] == "solved").all()
        runs[form] = res
    w = {k: r["omega_pcc"] for k, r in runs.items()}
    np.testing.assert_allclose(w["condensed"], w["sparse"], rtol=0, atol=1e-7)


def test_shared_slacks_are_one_value_over_the_horizon_weighed_once():
    kw = dict(N=12, Nc=3, nx=5, n=2, peak=True)
    per_step, shared = MPCLayout(**kw), MPCLayout(**kw, shared_slacks=True)
    assert shared.n_eq == per_step.n_eq + (12 - 1) * shared.ns
    assert Condenser.free_count(shared) == 3 * 4 + 1 + shared.ns
    assert Condenser.free_count(per_step) == 3 * 4 + 1 + 12 * per_step.ns
    ampc, qp = _transient_qp("horizon", T=0.5)
    L, w = ampc.layout, ampc.weights
    sl = L.isl[:, None] + np.arange(L.ns)  # (N, ns)
    # the penalty of a slack held over the horizon is one slack's penalty
    np.testing.assert_allclose(qp["c"][sl].sum(axis=0), w["slack_linear"], rtol=1e-12)
    np.testing.assert_allclose(qp["P"].diagonal()[sl].sum(axis=0), w["slack_quadratic"],
                               rtol=1e-12)
    # and the equalities hold it: a slack moved at one step alone breaks them
    z = ampc._z.copy()
    z[sl[3, 0]] += 1.0
    assert np.abs(qp["A"] @ z - qp["b"]).max() == pytest.approx(1.0)


def test_the_formulation_follows_the_cost_model_and_the_setting():
    case = ieee24("vsps", "ampc")
    s = case.controllers[0].settings
    per_step = s.replace(slack_scope="step")
    assert AMPC(case.plant, per_step.replace(formulation="auto")).formulation == "sparse"
    shared = AMPC(case.plant, s.replace(slack_scope="horizon"))
    assert shared.formulation == ("condensed" if prefer_condensed(shared.layout, True)
                                  else "sparse")
    assert shared.formulation == "condensed"  # the shipped sizes, shared slacks (the default)
    assert dense_cost(shared.layout) < dense_cost(AMPC(case.plant, per_step).layout)
    assert sparse_cost(shared.layout) == sparse_cost(AMPC(case.plant, per_step).layout)
    forced = AMPC(case.plant, s.replace(formulation="condensed"))
    assert forced.formulation == "condensed" and forced.condenser is not None
    with pytest.raises(ValueError, match="formulation"):
        AMPCSettings(formulation="dense")


def test_the_cost_model_counts_the_screened_rows_and_picks_condensed_on_four_units():
    """With row screening PIQP sees about a fifth of the condensed QP's rows (measured:
    SCREENED_ROWS); counted in full they made the model pick the sparse form for three and
    four units, measured about three times slower per QP. Both forms give the same plan."""
    from vsps_toolbox.controllers.ampc.condensed import SCREENED_ROWS

    from vsps_toolbox.studies.validation import SCENARIOS

    four = next(sc for sc in SCENARIOS if sc.units_online == 4)  # 145 MW units
    case = ieee24("vsps", "ampc", **four.case_kwargs())
    s = case.controllers[0].settings
    auto = AMPC(case.plant, s.replace(formulation="auto"))
    assert auto.layout.n == 4 and auto.formulation == "condensed"
    L = auto.layout
    assert dense_cost(L, SCREENED_ROWS * L.n_in) < 4.0 * sparse_cost(L) < dense_cost(L)
    assert AMPC(case.plant, s.replace(formulation="auto", screening=0.0)).formulation == \
        "sparse"
