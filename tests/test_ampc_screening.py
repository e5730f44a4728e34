"""Row screening of the condensed QP (``AMPCSettings.screening``): PIQP sees a working set of
the rows, the solution is checked against all of them, and it is the full QP's solution."""

import numpy as np
import piqp
import pytest

from tests.test_ampc_condensed import _objective, _transient_qp
from vsps_toolbox.cases import ieee24
from vsps_toolbox.controllers import AMPC, AMPCSettings
from vsps_toolbox.simulation import simulate


def _full_solution(ampc, qp):
    """The condensed QP with every row, solved by a fresh PIQP dense solver."""
    s = ampc.settings
    dense, z0, Z = ampc.condenser.condense(qp)
    solver = piqp.DenseSolver()
    solver.settings.eps_abs, solver.settings.eps_rel = s.eps_abs, s.eps_rel
    solver.settings.preconditioner_scale_cost = True
    solver.setup(**{k: dense[k] for k in ("P", "c", "G", "h_l", "h_u", "x_l", "x_u")})
    assert solver.solve() == piqp.PIQP_SOLVED
    return z0 + Z @ np.array(solver.result.x), dense


@pytest.fixture(scope="module")
def screened():
    """An AMPC with shared slacks, condensed and screened, stopped in the stock transient
    (the gate at its rate limit)."""
    ampc, _ = _transient_qp("horizon")
    s = ampc.settings.replace(formulation="condensed", screening=0.02)
    case = ieee24("vsps", "ampc")
    ctl = AMPC(case.plant, s)
    res = simulate(case.plant, [ctl], case.scenario, 1.5, progress=False)
    return ctl, res


def test_the_screened_solve_is_the_full_qps_solution_on_a_fraction_of_the_rows(screened):
    ampc, res = screened
    qp = ampc._qp
    z_full, dense = _full_solution(ampc, qp)
    L = ampc.layout
    # the same first move and objective as every row handed to PIQP
    np.testing.assert_allclose(L.u(ampc._z)[0], L.u(z_full)[0], rtol=0, atol=1e-7)
    assert _objective(qp, ampc._z) == pytest.approx(_objective(qp, z_full), rel=1e-7)
    # every row kept, the dropped ones too
    g = qp["G"] @ ampc._z
    assert np.max(np.maximum(g - qp["h_u"], qp["h_l"] - g)) < 1e-6
    d = res.diagnostics_frame("ampc")
    assert (d["status"] == "solved").all()
    assert d["qp_rows"].iloc[-1] < 0.5 * len(dense["h_l"])  # the working set is small


def test_rows_missing_from_the_working_set_are_added_until_the_solution_keeps_them(screened):
    """A working set without the active rows (here: none at all) gives a solution that
    breaks them; they are added and the QP solved again, to the full QP's solution."""
    ampc, _ = screened
    qp = ampc._qp
    z_full, dense = _full_solution(ampc, qp)
    ampc._working = np.zeros(len(dense["h_l"]), bool)
    z, status, _ = ampc._solve_qp(qp)
    assert status == "solved"
    assert ampc.screen_stats["solves"] >= 2
    L = ampc.layout
    np.testing.assert_allclose(L.u(z)[0], L.u(z_full)[0], rtol=0, atol=1e-7)
    g = qp["G"] @ z
    assert np.max(np.maximum(g - qp["h_u"], qp["h_l"] - g)) < 1e-6


def test_screening_in_closed_loop_equals_every_row():
    runs = {}
    for band in (0.0, 0.02):
        case = ieee24("vsps", "ampc")
        s = case.controllers[0].settings.replace(slack_scope="horizon", formulation="condensed",
                                                 screening=band)
        res = simulate(case.plant, [AMPC(case.plant, s)], case.scenario, 2.0, progress=False)
        assert (res.diagnostics_frame("ampc")["status"] == "solved").all()
        runs[band] = res["omega_pcc"]
    np.testing.assert_allclose(runs[0.02], runs[0.0], rtol=0, atol=1e-7)


def test_a_bad_screening_band_is_refused():
    with pytest.raises(ValueError, match="screening"):
        AMPCSettings(screening=-0.1)
    with pytest.raises(ValueError, match="screening"):
        AMPCSettings(screening=float("nan"))
