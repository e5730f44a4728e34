"""The AMPC's estimator as a separate object (the default Kalman filter, a stationary filter
swapped in, a user's own) and its linear equivalent's unconstrained law, exact from the KKT
system (checked against central differences through the QP's assembly)."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from vsps_toolbox.cases import ieee24
from vsps_toolbox.controllers import AMPC, AMPCSettings
from vsps_toolbox.controllers.ampc import Estimator, KalmanFilter, MPCProblem, StationaryKalmanFilter
from vsps_toolbox.errors import ParameterError
from vsps_toolbox.simulation import simulate

SMALL = AMPCSettings(N=10, Nc=3)


def _run(estimator=None, t_end=4.0):
    case = ieee24("vsps", "ampc", settings=SMALL)
    ampc = AMPC(case.plant, SMALL, estimator=estimator)
    res = simulate(case.plant, [ampc], case.scenario, t_end, progress=False)
    return ampc, res


@pytest.fixture(scope="module")
def default_run():
    return _run()


class CountingFilter(KalmanFilter):
    """A user's estimator: the Kalman filter, counting the AMPC's calls."""

    def __init__(self):
        super().__init__()
        self.calls = {"start": 0, "correct": 0, "predict": 0}

    def start(self, *args):
        self.calls["start"] += 1
        super().start(*args)

    def correct(self, *args):
        self.calls["correct"] += 1
        return super().correct(*args)

    def predict(self, *args):
        self.calls["predict"] += 1
        super().predict(*args)


def test_the_default_estimator_is_the_kalman_filter_and_a_given_one_is_used(default_run):
    ampc, res = default_run
    assert type(ampc.estimator) is KalmanFilter
    mine = CountingFilter()
    ampc2, res2 = _run(mine)
    # the AMPC works on its own copy; the copy saw every sample (one reset, the samples at
    # 0, 0.1, ..., 4 s)
    assert mine.calls == {"start": 0, "correct": 0, "predict": 0}
    n = len(res2.diagnostics_frame("ampc"))
    assert n == 41
    assert ampc2.estimator.calls == {"start": 1, "correct": n, "predict": n}
    # the same filter gives the same run, bit for bit
    for k in ("omega_pcc", "P_ref[1]", "G_ref[2]", "omega_r[1]"):
        np.testing.assert_array_equal(res2[k], res[k])


def test_a_stationary_filter_swapped_in_controls_the_loop_and_converges_to_the_same_gain(
        default_run):
    ampc, res = default_run
    st_ampc, st_res = _run(StationaryKalmanFilter())
    d = st_res.diagnostics_frame("ampc")
    assert (d["status"] == "solved").all() and (d["fallback"] == "none").all()
    # the nadir within 2 % of the time-varying filter's (both see the same 300 MW step)
    nadir = 1.0 - res["omega_pcc"].min()
    assert abs((1.0 - st_res["omega_pcc"].min()) - nadir) < 0.02 * nadir
    est = st_ampc.estimator
    assert est.solves >= 1
    # its gain is the Riccati equation's of the last model it saw
    K = KalmanFilter.stationary(est._model[0], est._model[1], est.Q, est.R)[0]
    np.testing.assert_allclose(est.gain, K, rtol=1e-12, atol=0)


def test_on_a_fixed_model_the_stationary_filter_equals_the_converged_kalman_filter():
    rng = np.random.default_rng(3)
    Aa = np.array([[0.95, 0.1, 0.0], [0.0, 0.9, 0.05], [0.0, 0.0, 1.0]])
    C = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    Q, R = np.diag([1e-5, 1e-5, 1e-4]), np.diag([1e-4, 4e-4])
    kf, sf = KalmanFilter(), StationaryKalmanFilter()
    for f in (kf, sf):
        f.start(np.zeros(3), np.eye(3), Q, R)
    z_true = np.zeros(3)
    for _ in range(3000):
        y = C @ z_true + rng.normal(0, [1e-2, 2e-2])
        for f in (kf, sf):
            f.correct(y, C @ f.z, C)
            f.predict(Aa @ f.z, Aa)
        z_true = Aa @ z_true + rng.normal(0, np.sqrt(np.diag(Q)))
    np.testing.assert_allclose(kf.gain, sf.gain, rtol=1e-8, atol=1e-12)
    # the gain is solved once: the model never changes
    assert sf.solves == 1
    # both estimate the same state once the gains agree
    np.testing.assert_allclose(kf.z, sf.z, atol=1e-6)


def test_a_bad_estimator_is_a_parameter_error_naming_it():
    case = ieee24("vsps", "ampc", settings=SMALL)
    with pytest.raises(ParameterError, match="estimator = .*Estimator"):
        AMPC(case.plant, SMALL, estimator="kalman")
    with pytest.raises(TypeError):
        Estimator()  # abstract: start, correct, predict
    with pytest.raises(TypeError, match="all of z0, P0, Q, R"):
        KalmanFilter(np.zeros(2))
    with pytest.raises(ValueError, match="rtol"):
        StationaryKalmanFilter(rtol=-1.0)


def test_the_linear_equivalent_uses_the_estimators_gain():
    """An estimator's own fixed-model gain (a Luenberger observer's, say) reaches the linear
    equivalent: its feedthrough is F_z K."""

    class Scaled(KalmanFilter):
        def stationary_gain(self, Aa, C, Q, R):
            return 0.5 * super().stationary_gain(Aa, C, Q, R)

    case = ieee24("vsps", "ampc", settings=SMALL)
    K1 = AMPC(case.plant, SMALL).linear_equivalent()
    K2 = AMPC(case.plant, SMALL, estimator=Scaled()).linear_equivalent()
    np.testing.assert_allclose(K2.D, 0.5 * K1.D, rtol=1e-9, atol=1e-12)


def _law_by_differences(ampc, st, x_op, u_lin, h=1e-6):
    """The law by central differences of the first move through the QP's assembly (the
    earlier implementation): an independent check of the exact Jacobians."""
    lit = MPCProblem(ampc.layout, ampc._out, ampc._c_pattern, ampc._iu_ctrl, ampc.limits,
                     {**ampc.weights, "overshoot_weight": 1.0}, ampc.has_dynamic)
    L = ampc.layout
    keep = np.sort(np.concatenate([L.ix[:, None] + np.arange(ampc.nx),
                                   L.iu[:, None] + np.arange(L.nu)], axis=None))
    rows = ampc._rows(st)
    iu0 = np.searchsorted(keep, L.iu[0] + np.arange(L.nu))

    def first_move(x_hat, d_hat, u_prev):
        ul = u_lin.copy()
        ul[ampc._iu_load] = d_hat
        dw, w_opt, p_star = ampc._targets(d_hat)
        qp = lit.assemble(st, x_hat, ul, u_prev, dw, w_opt, *rows, p_target=p_star)
        P = MPCProblem.full_P(qp["P"])[keep][:, keep]
        A = qp["A"][:, keep]
        on = A.getnnz(axis=1) > 0  # the equalities of the variables kept (not the slacks')
        kkt = sp.bmat([[P, A[on].T], [A[on], None]], format="csc")
        return spla.spsolve(kkt, np.concatenate([-qp["c"][keep], qp["b"][on]]))[iu0]

    nz = ampc.nx + 1
    d0, u0 = float(u_lin[ampc._iu_load]), u_lin[ampc._iu_ctrl]
    F = np.empty((L.nu, nz + L.nu))
    for j in range(nz + L.nu):
        out = []
        for sgn in (1.0, -1.0):
            xh, dh, up = x_op.copy(), d0, u0.copy()
            if j < ampc.nx:
                xh[j] += sgn * h
            elif j == ampc.nx:
                dh += sgn * h
            else:
                up[j - nz] += sgn * h
            out.append(first_move(xh, dh, up))
        F[:, j] = (out[0] - out[1]) / (2 * h)
    return F


@pytest.mark.parametrize("where", ["steady state", "off steady state, p_share"])
def test_the_unconstrained_law_equals_differences_through_the_qp(where):
    s = AMPCSettings(N=12, Nc=4, objective="literal", plan_weight=0.0, prediction="lti")
    if where != "steady state":
        s = s.replace(p_share=3.0, p_i=1e-2)
    case = ieee24("vsps", "ampc", settings=s)
    ampc = AMPC(case.plant, s)
    ampc.reset({}, {})
    mp = ampc.model_plant
    x, u = mp.x0.copy(), mp.u0.copy()
    if where != "steady state":
        x = x + 1e-3 * np.random.default_rng(0).standard_normal(len(x)) * np.abs(x)
        u[ampc._iu_load] += 0.5  # 50 MW more load: the targets move off the dispatch
    u_lin = ampc.predictor.linearization_input(x, u)
    st = ampc.predictor.at(x, u_lin)
    F = ampc._unconstrained_law(st, x, u_lin)
    F_fd = _law_by_differences(ampc, st, x, u_lin)
    # central differences of an affine map with step 1e-6: rounding ~ 1e-16 |u| / 1e-6
    np.testing.assert_allclose(F, F_fd, rtol=1e-6, atol=1e-7 * np.abs(F_fd).max())
    assert np.abs(F).max() > 1.0  # a real law, not zeros


def test_the_linearization_input_moves_commands_into_the_band_row_by_row():
    """Each gate command into its servo's linear band around the gate (strictly inside, by
    INSIDE), each power command into the converter's range; a stack of rows (the plan's
    stages, in one call) gives each row's own result exactly."""
    ampc = ieee24("vsps", "ampc").controllers[0]
    pr, mp = ampc.predictor, ampc.model_plant
    rng = np.random.default_rng(3)
    S = 7
    X = np.tile(mp.x0, (S, 1))
    U = np.tile(mp.u0, (S, 1))
    for iu, ix, band in pr.gate:
        X[:, ix] += 0.05 * rng.standard_normal(S)
        U[:, iu] += 0.1 * rng.standard_normal(S)
    for iu, lo, hi in pr.power:
        U[:, iu] = rng.uniform(lo - 0.5, hi + 0.5, S)
    got = pr.linearization_input(X, U)
    for k in range(S):
        np.testing.assert_array_equal(got[k], pr.linearization_input(X[k], U[k]))
    for iu, ix, band in pr.gate:
        assert np.all(np.abs(got[:, iu] - X[:, ix]) <= pr.INSIDE * band + 1e-15)
        inside = np.abs(U[:, iu] - X[:, ix]) <= pr.INSIDE * band
        np.testing.assert_array_equal(got[inside, iu], U[inside, iu])  # kept where inside
    for iu, lo, hi in pr.power:
        m = (1.0 - pr.INSIDE) * (hi - lo)
        assert np.all((got[:, iu] >= lo + m - 1e-15) & (got[:, iu] <= hi - m + 1e-15))
    others = [j for j in range(U.shape[1])
              if j not in {g[0] for g in pr.gate} | {p[0] for p in pr.power}]
    np.testing.assert_array_equal(got[:, others], U[:, others])
