"""The nonlinear MPC reference: the AMPC's problem on the nonlinear model, solved by IPOPT.

The same controller as the :class:`~vsps_toolbox.controllers.AMPC` in every respect but the
prediction: the same estimator (the Kalman filter on the linearized model, with the same
integrating disturbance), the same horizon, move blocking, objective and weights, the same
fallback; where the AMPC linearizes the plant's CasADi model at the estimate and solves a QP
with the linearized equivalent constraints, the NMPC keeps the model nonlinear (Radau
collocation over every sample, the limits' corners smoothed by ``smoothing`` for IPOPT) and
the DFIM limits exact (the plant's outputs ``I_r``, ``I_s``, ``U_r`` at every collocation
point, narrowed by ``margin``). What it gains over the AMPC on a scenario is what the AMPC's
linearization costs there. Speed is no object: one step takes IPOPT tenths of a second to
seconds, against the AMPC's milliseconds.

The problem at a sample, with the estimate ``x_hat``, ``d_hat`` held over the horizon (the
terms of :mod:`vsps_toolbox.controllers.ampc.qp`, the same names)::

    min  1/2 p_pcc zeta^2 + sum_{m=1}^{N} [ 1/2 p_pcc rho e_m^2
                                             + sum_i 1/2 p_i (omega_r,i,m - omega_r,i*)^2
                                             + sum_i (slack_linear s + 1/2 slack_quadratic s^2) ]
         + 1/2 reserve_weight |omega_r,N - omega_r*|^2
         + sum_{m=0}^{N-1} [ sum_i 1/2 (r_p dP_ref,i,m^2 + r_g dG_ref,i,m^2)
                             + 1/2 plan_weight |u_m - u_m^prev|^2
                             + sum_i 1/2 p_share (P_ref,i,m - P_ref,i*)^2 ]
    s.t. dx/dt = f(x, u_m, d_hat)  over each step    (collocation, x(0) = x_hat)
         zeta >= sign (1 - omega_pcc,m), m = 1..N;  zeta >= the past peak (the "peak" objective)
         I_r, I_s, U_r <= (1 - margin) max + s_el  at every collocation point (soft)
         speed_min - s_me <= omega_r <= speed_max + s_me,  g_min - s_me <= G <= g_max + s_me
         |k_a (G_ref,i,m - G_i,m)| <= rate_max,  p_min <= P_ref <= p_max,  g_min <= G_ref <= g_max
         u_m = u_{m-1} between the moves

with ``e_m = omega_pcc,m - 1 - domega*_PCC`` (for the ``"literal"`` and ``"one_sided"``
objectives the tracking terms of the QP instead of the peak). The AMPC's linearized dynamic
rotor-voltage row (14) has no counterpart: the exact ``U_r`` bounds the voltage instead.
IPOPT starts from the previous solution shifted one step, with its multipliers
(``nlp_warm_start``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ...errors import ParameterError
from ...models.plant import Plant, build_plant
from ...models.signals import signal
from ...params.specs import Spec, param
from ..registry import ControllerSpec, register
from .controller import AMPC, _describe
from .estimator import Estimator
from .settings import AMPCSettings

__all__ = ["NMPC", "NMPCSettings", "SPEC"]

#: IPOPT's options for a warm start from the previous sample's solution and multipliers
#: (:attr:`NMPCSettings.nlp_warm_start`): the point and multipliers pushed off their bounds
#: by 1e-9 only, the barrier started small (1e-6) and decreased monotonically.
WARM_START_OPTIONS = {"ipopt.warm_start_init_point": "yes",
                      "ipopt.warm_start_bound_push": 1e-9,
                      "ipopt.warm_start_mult_bound_push": 1e-9,
                      "ipopt.mu_init": 1e-6, "ipopt.mu_strategy": "monotone"}


@dataclass(frozen=True)
class NMPCSettings(AMPCSettings):
    """Settings of the nonlinear MPC reference: every field of
    :class:`~vsps_toolbox.controllers.AMPCSettings` (the same defaults; the QP solver's
    ``eps_abs``, ``eps_rel``, ``max_iter``, ``kkt_solver`` and the AMPC's ``prediction`` are
    not used), and the nonlinear program's.

    Parameters
    ----------
    degree : int
        Radau collocation points per sample, 1 to 5. Default 3 (2 leaves the plans' objective
        about 8 % from the AMPC's exact ZOH on a 2 s horizon, 3 about 3 %).
    smoothing : float
        Width of the smoothed corners of the prediction model's limits, pu, in ``[0, 0.1)``
        (default 1e-4: IPOPT needs continuous derivatives; the plant stays exact).
    nlp_tol : float
        IPOPT's tolerance, in ``(1e-12, 0.01)``. Default 1e-7.
    nlp_max_iter : int
        IPOPT's iteration limit per sample, in ``[1, 10000]``. Default 300.
    nlp_warm_start : bool
        Start IPOPT from the previous sample's solution shifted one step *and its
        multipliers*, with the barrier started small (:data:`WARM_START_OPTIONS`; default
        True). The first sample, and a sample after a failed solve, start cold. Measured on
        the stock case's first 3 s: 17.2 IPOPT iterations per sample instead of 20.6, 0.65 s
        per solve instead of 0.91 s; the commands within 3e-4 pu of the cold start's, the
        frequency within 4.4e-6 Hz.

    Raises
    ------
    ParameterError
        As :class:`~vsps_toolbox.controllers.AMPCSettings`, and for a field of its own
        outside its range.

    Examples
    --------
    >>> from vsps_toolbox.controllers.ampc.nmpc import NMPCSettings
    >>> s = NMPCSettings()
    >>> s.steps, s.Nc, s.degree, s.objective
    (60, 20, 3, 'peak')
    >>> NMPCSettings(degree=9)
    Traceback (most recent call last):
    ...
    vsps_toolbox.errors.ParameterError: [NMPCSettings] degree = 9 is outside the valid range [1, 5]
    """

    degree: int = param(Spec("", "Radau collocation points per sample", 1, 5, low_open=False,
                             high_open=False, kind=int), 3)
    smoothing: float = param(Spec("pu", "smoothed corner width of the model's limits", 0.0, 0.1,
                                  low_open=False), 1e-4)
    nlp_tol: float = param(Spec("", "IPOPT tolerance", 1e-12, 0.01), 1e-7)
    nlp_max_iter: int = param(Spec("", "IPOPT iteration limit per sample", 1, 10000,
                                   low_open=False, high_open=False, kind=int), 300)
    nlp_warm_start: bool = True


def _with_ampc_parameters(doc: str) -> str:
    """``doc`` with the AMPC settings' parameter entries ahead of its own (one source)."""
    base = AMPCSettings.__doc__ or ""
    head = "    Parameters\n    ----------\n"
    entries = base[base.index(head) + len(head):base.index("\n    Raises")]
    return doc.replace(head, head + entries.rstrip("\n") + "\n", 1)


NMPCSettings.__doc__ = _with_ampc_parameters(NMPCSettings.__doc__ or "")


class NMPC(AMPC):
    """Nonlinear MPC of the VSPS units of ``plant`` (see the module docstring).

    Parameters
    ----------
    plant : Plant
        A VSPS plant of 1 to 8 units (a detailed plant gets the reduced model of the same
        grid, units and dispatch as its prediction model).
    settings : NMPCSettings, optional
        Documented defaults if omitted.
    estimator : Estimator, optional
        As the AMPC's (default its Kalman filter).

    Attributes
    ----------
    nlp_model : Model
        The prediction model of the nonlinear program (the reduced plant's, its limits'
        corners smoothed).
    plan : dict or None
        As the AMPC's: the last plan's ``t``, ``u`` ``(N, 2n)`` and ``x`` ``(N, nx)``.
    diagnostics : dict
        As the AMPC's, with ``iterations`` IPOPT's and ``status`` ``"solved"`` or IPOPT's
        return status.

    Raises
    ------
    ParameterError
        As the AMPC, and if ``settings`` is not an :class:`NMPCSettings`.

    Examples
    --------
    One step at a grid frequency 0.001 pu low (IPOPT builds its problem on the first step):

    >>> from vsps_toolbox.cases import ieee24
    >>> case = ieee24("vsps", "nmpc")
    >>> nmpc, plant = case.controllers[0], case.plant
    >>> y0 = plant.outputs_at(plant.x0, plant.u0)
    >>> u0 = dict(zip(plant.model.inputs, plant.u0.tolist()))
    >>> nmpc.reset({k: y0[k] for k in nmpc.measurements}, {k: u0[k] for k in nmpc.outputs})
    >>> y = {k: y0[k] for k in nmpc.measurements}
    >>> y["omega_pcc"] -= 0.001
    >>> u = nmpc.step(0.0, y)
    >>> nmpc.diagnostics["status"], u["P_ref[1]"] > u0["P_ref[1]"]
    ('solved', True)
    """

    def __init__(self, plant: Plant, settings: NMPCSettings | None = None,
                 estimator: Estimator | None = None) -> None:
        s = settings if settings is not None else NMPCSettings()
        if not isinstance(s, NMPCSettings):
            raise ParameterError(f"settings = {s!r}: expected NMPCSettings")
        super().__init__(plant, s, estimator)
        self.name = "nmpc"
        mp = self.model_plant
        self.nlp_model = build_plant(mp.grid, mp.units, mp.dispatch_mw, "vsps", "reduced",
                                     smoothing=s.smoothing).model
        self._nlp = None
        self._warm: np.ndarray | None = None
        self._warm_lam = None

    def reset(self, y0, u0) -> None:
        """Start as the AMPC does; the warm start is cleared.

        Parameters
        ----------
        y0 : mapping of str to float
            Steady-state measurements (as the AMPC's :meth:`AMPC.reset`).
        u0 : mapping of str to float
            The steady-state commands ``P_ref[i]``, ``G_ref[i]`` (pu).
        """
        super().reset(y0, u0)
        self._warm = None
        self._warm_lam = None

    # -- the nonlinear program -----------------------------------------------------------
    def _build_nlp(self) -> None:
        """The parametric NLP (built once, on the first step) and its IPOPT solver."""
        s, L = self.settings, self.layout
        m, mp = self.nlp_model, self.model_plant
        n, nx, N, d, h = self.n, self.nx, L.N, s.degree, s.sample_time
        nu_all, nc, Nc = len(m.inputs), 2 * n, len(L.moves)
        peak = s.objective == "peak"
        rho = 1.0 if s.objective == "literal" else s.overshoot_weight
        # which move each step's command is
        step_move = np.searchsorted(np.asarray(L.moves), np.arange(N), side="right") - 1

        x0 = ca.MX.sym("x0", nx)
        ubase = ca.MX.sym("ubase", nu_all)  # every model input; the commands replaced
        uprev = ca.MX.sym("uprev", nc)
        uplan = ca.MX.sym("uplan", nc, N)
        plan_on = ca.MX.sym("plan_on")
        sign = ca.MX.sym("sign")
        dw = ca.MX.sym("dw")
        wopt = ca.MX.sym("wopt", n)
        pstar = ca.MX.sym("pstar", n)
        pm = ca.MX.sym("p", len(m.p0))
        X = ca.MX.sym("X", nx, N)  # x_1..x_N
        Z = ca.MX.sym("Z", nx, N * d)
        Um = ca.MX.sym("U", nc, Nc)
        S = ca.MX.sym("S", 2 * n, N)  # per unit: electrical, mechanical slack
        zeta = ca.MX.sym("zeta")
        T = ca.MX.sym("T", N) if not peak else ca.MX(0, 1)

        sel = np.zeros((nu_all, nc))
        sel[self._iu_ctrl, np.arange(nc)] = 1.0
        keep = np.ones(nu_all)
        keep[self._iu_ctrl] = 0.0
        Ustep = ca.horzcat(*[Um[:, int(j)] for j in step_move])  # (nc, N)
        Ufull = ca.repmat(ca.DM(keep) * ubase, 1, N) + ca.mtimes(ca.DM(sel), Ustep)
        Ucol = ca.horzcat(*[ca.repmat(Ufull[:, k], 1, d) for k in range(N)])
        Pcol = ca.repmat(pm, 1, N * d)
        tau = ca.collocation_points(d, "radau")
        C, D, _ = (np.asarray(v) for v in ca.collocation_coeff(tau))
        fz = m.f.map(N * d, "serial")(Z, Ucol, Pcol)
        yz = m.h.map(N * d, "serial")(Z, Ucol, Pcol)
        Xall = ca.horzcat(x0, X)
        dyn, cont = [], []
        for k in range(N):
            poly = ca.horzcat(Xall[:, k], Z[:, k * d:(k + 1) * d])
            dyn.append(h * fz[:, k * d:(k + 1) * d] - ca.mtimes(poly, C))
            cont.append(ca.mtimes(poly, D) - Xall[:, k + 1])
        g = [ca.vec(ca.horzcat(*dyn)), ca.vec(ca.horzcat(*cont))]
        # the inequality blocks by constraint, unit and the step of each row (for the
        # active set of the diagnostics): (name, unit, first row, steps of the rows)
        blocks: list[tuple[str, int, int, np.ndarray]] = []
        at_col = np.repeat(np.arange(N), d)  # the step of every collocation point
        row0 = nx * N * (d + 1)

        def mark(name: str, unit: int, steps: np.ndarray) -> None:
            start = row0 + sum(len(b[3]) for b in blocks)
            blocks.append((name, unit, start, steps))

        lbg = [np.zeros(nx * N * d), np.zeros(nx * N)]
        ubg = [np.zeros(nx * N * d), np.zeros(nx * N)]

        w_pcc = X[self._ix_pcc, :]
        e = (w_pcc - 1.0 - dw).T  # (N, 1)
        if peak:  # p/2 (zeta^2 + rho sum e^2), zeta >= sign (1 - omega_pcc,m)
            J = 0.5 * s.p_pcc * (zeta ** 2 + rho * ca.sumsqr(e))
            g.append(ca.vec(zeta - sign * (1.0 - w_pcc)))
            mark("peak", 0, np.arange(N))
        else:  # one-sided: p/2 sum (t^2 + rho (e + t)^2), t >= 0, t + e >= 0
            J = 0.5 * s.p_pcc * (ca.sumsqr(T) + rho * ca.sumsqr(e + T))
            g.append(T + e)
            mark("tracking", 0, np.arange(N))
        lbg.append(np.zeros(N))
        ubg.append(np.full(N, np.inf))
        # the limits at every collocation point, narrowed by the margin; the soft ones share
        # one slack per unit and step
        Srep = ca.horzcat(*[ca.repmat(S[:, k], 1, d) for k in range(N)])  # (2n, N d)
        # the speed range as the AMPC widens it at reset for a unit dispatched at its limit
        for i, (u, lim) in enumerate(zip(mp.units, self.problem.limits, strict=True)):
            t = i + 1
            dm = u.dfim
            s_el, s_me = Srep[2 * i, :], Srep[2 * i + 1, :]
            for name, ub, row_name in (("I_r", dm.i_r_max, "rotor_current"),
                                       ("I_s", dm.i_s_max, "stator_current"),
                                       ("U_r", dm.u_r_max, "rotor_voltage")):
                row = yz[m.index("output", signal(name, t)), :]
                g.append(ca.vec(row - s_el))
                mark(row_name, t, at_col)
                lbg.append(np.full(N * d, -np.inf))
                ubg.append(np.full(N * d, (1.0 - s.margin) * ub))
            for name, lo, hi, row_name in (("omega_r", lim.speed_min, lim.speed_max,
                                            "rotor_speed"),
                                           ("G", lim.g_min, lim.g_max, "gate_position")):
                row = Z[m.index("state", signal(name, t)), :]
                g += [ca.vec(row + s_me), ca.vec(row - s_me)]
                mark(row_name, t, at_col)
                mark(row_name, t, at_col)
                lbg += [np.full(N * d, lo), np.full(N * d, -np.inf)]
                ubg += [np.full(N * d, np.inf), np.full(N * d, hi)]
            # the gate's rate: |k_a (G_ref - G)| <= rate_max at the start of every step
            ig = m.index("state", signal("G", t))
            g.append(ca.vec(Ustep[2 * i + 1, :] - Xall[ig, :N]))
            mark("gate_rate", t, np.arange(N))
            lbg.append(np.full(N, -lim.band))
            ubg.append(np.full(N, lim.band))
            wr = X[m.index("state", signal("omega_r", t)), :]
            J += 0.5 * s.p_i * ca.sumsqr(wr - wopt[i])
            J += 0.5 * s.reserve_weight * (wr[-1] - wopt[i]) ** 2
            J += 0.5 * s.p_share * ca.sumsqr(Ustep[2 * i, :] - pstar[i])
        J += s.slack_linear * ca.sum1(ca.vec(S)) + 0.5 * s.slack_quadratic * ca.sumsqr(S)
        r = ca.DM(np.tile([s.r_p, s.r_g], n))
        du = ca.horzcat(Um[:, 0] - uprev, Um[:, 1:] - Um[:, :-1])
        J += 0.5 * ca.sum1(ca.sum2(r * du ** 2))
        J += 0.5 * s.plan_weight * plan_on * ca.sumsqr(Ustep - uplan)

        w = ca.vertcat(ca.vec(X), ca.vec(Z), ca.vec(Um), ca.vec(S), zeta, T)
        p = ca.vertcat(x0, ubase, uprev, ca.vec(uplan), plan_on, sign, dw, wopt, pstar, pm)
        problem = {"x": w, "f": J, "g": ca.vertcat(*g), "p": p}
        options = {"expand": True, "ipopt.tol": s.nlp_tol,
                   "ipopt.max_iter": s.nlp_max_iter, "ipopt.print_level": 0,
                   "print_time": False, "ipopt.sb": "yes",
                   # exact bounds: a relaxed slack bound (1e-8) times the
                   # exact penalty's weight would bias the objective
                   "ipopt.bound_relax_factor": 0.0,
                   "ipopt.mu_strategy": "adaptive"}
        solver = ca.nlpsol("nmpc", "ipopt", problem, options)
        # the warm-started solver, built on the first sample that has a solution to start from
        make_warm = (lambda: ca.nlpsol("nmpc_warm", "ipopt", problem,
                                       {**options, **WARM_START_OPTIONS})) \
            if s.nlp_warm_start else None
        # bounds on the variables: the commands' ranges, the slacks >= 0
        nX, nZ, nU, nS = nx * N, nx * N * d, nc * Nc, 2 * n * N
        lbw = np.full(w.numel(), -np.inf)
        ubw = np.full(w.numel(), np.inf)
        iu = nX + nZ
        gl = np.array([lim.g_min for lim in self.limits])
        gh = np.array([lim.g_max for lim in self.limits])
        lbw[iu + 1:iu + nU:2] = np.tile(gl, Nc)
        ubw[iu + 1:iu + nU:2] = np.tile(gh, Nc)
        lbw[iu + nU:iu + nU + nS] = 0.0
        if not peak:
            lbw[iu + nU + nS + 1:] = 0.0
        self._nlp = {"solver": solver, "warm": None, "make_warm": make_warm, "lbw": lbw, "ubw": ubw,
                     "lbg": np.concatenate(lbg),
                     "ubg": np.concatenate(ubg), "sizes": (nX, nZ, nU, nS), "peak": peak,
                     "step_move": step_move, "moves": np.asarray(L.moves), "blocks": blocks}

    def _initial(self, x_hat: np.ndarray) -> np.ndarray:
        """The starting point: the last solution shifted one step, else the estimate held
        with the applied commands."""
        L, d, nx, N = self.layout, self.settings.degree, self.nx, self.layout.N
        nX, nZ, nU, nS = self._nlp["sizes"]
        if self._warm is not None and self.plan is not None:
            w = self._warm
            X = w[:nX].reshape(N, nx)
            Z = w[nX:nX + nZ].reshape(N * d, nx)
            X = np.vstack([X[1:], X[-1:]])
            Z = np.vstack([Z[d:], Z[-d:]])
            steps = np.minimum(self._nlp["moves"] + 1, N - 1)
            U = self.plan["u"][steps]
            S = w[nX + nZ + nU:nX + nZ + nU + nS].reshape(N, -1)
            S = np.vstack([S[1:], S[-1:]])
            rest = w[nX + nZ + nU + nS:].copy()
            if not self._nlp["peak"]:
                rest = np.concatenate([rest[:1], rest[2:], rest[-1:]])
            return np.concatenate([X.ravel(), Z.ravel(), U.ravel(), S.ravel(), rest])
        X = np.tile(x_hat, N)
        Z = np.tile(x_hat, N * d)
        U = np.tile(self.u_prev, len(L.moves))
        rest = np.zeros(nS + 1 + (0 if self._nlp["peak"] else N))
        return np.concatenate([X, Z, U, rest])

    def _iterate(self, t: float, x_hat: np.ndarray, d_hat: float, rec: dict,
                 iterations: int):
        # the NLP solves to convergence: one solve per sample whatever ``sqp_iterations``
        return super()._iterate(t, x_hat, d_hat, rec, 1)

    def _optimize(self, t: float, x_hat: np.ndarray, d_hat: float, rec: dict):
        s, L = self.settings, self.layout
        t0 = time.perf_counter()
        if self._nlp is None:
            self._build_nlp()
        nlp = self._nlp
        n, N, nc = self.n, L.N, 2 * self.n
        nX, nZ, nU, nS = nlp["sizes"]
        u_base = self.u_full.copy()
        u_base[self._iu_load] = d_hat
        # the AMPC's linearization at the estimate: the Kalman filter's time update uses it
        u_lin = self.predictor.linearization_input(x_hat, u_base)
        self._lin = self.predictor.discretize(self.predictor.linearize(x_hat[None],
                                                                       u_lin[None]))
        dw, w_opt, p_star = self._targets(d_hat)
        sign = -1.0 if d_hat < -s.no_reverse_threshold else 1.0
        floor = (1.0 - s.recovery_margin) * (self.peak_low if sign > 0 else self.peak_high)
        if self.plan is not None:
            k = np.minimum(np.arange(1, N + 1), N - 1)
            u_plan, plan_on = self.plan["u"][k], 1.0
        else:
            u_plan, plan_on = np.zeros((N, nc)), 0.0
        p = np.concatenate([x_hat, u_base, self.u_prev, u_plan.T.ravel(order="F"), [plan_on],
                            [sign], [dw], w_opt, p_star, self.model_plant.model.p0])
        lbw, ubw = nlp["lbw"].copy(), nlp["ubw"].copy()
        pl, ph = self._power_bounds(d_hat)
        iu = nX + nZ
        lbw[iu:iu + nU:2] = np.tile(pl, len(L.moves))
        ubw[iu:iu + nU:2] = np.tile(ph, len(L.moves))
        gb = self._gate_bounds(d_hat)
        if gb is not None:
            mv = np.asarray(L.moves)
            lbw[iu + 1:iu + nU:2] = gb[0][mv].ravel()
            ubw[iu + 1:iu + nU:2] = gb[1][mv].ravel()
        if nlp["peak"]:
            lbw[-1] = max(float(floor), 0.0)
        w0 = np.clip(self._initial(x_hat), lbw, ubw)
        solver, kw = nlp["solver"], {}
        if nlp["make_warm"] is not None and self._warm_lam is not None:
            if nlp["warm"] is None:  # built once, counted in t_build_s
                nlp["warm"] = nlp["make_warm"]()
            solver, kw = nlp["warm"], {"lam_x0": self._warm_lam[0], "lam_g0": self._warm_lam[1]}
        t1 = time.perf_counter()
        sol = solver(x0=w0, p=p, lbx=lbw, ubx=ubw, lbg=nlp["lbg"], ubg=nlp["ubg"], **kw)
        stats = solver.stats()
        self._warm_lam = None  # kept only from a solve that succeeds (below)
        t2 = time.perf_counter()
        rec.update({"t_build_s": t1 - t0, "t_solve_s": t2 - t1, "domega_target": dw,
                    "iterations": int(stats.get("iter_count", 0)), "warm_start": bool(kw)})
        if not stats["success"]:
            return None, f"IPOPT {stats['return_status']}"
        wv = np.asarray(sol["x"]).ravel()
        if not np.all(np.isfinite(wv)):
            return None, "non-finite solution"
        if s.time_budget and t2 - t1 > s.time_budget:
            return None, f"time budget exceeded ({t2 - t1:.4g} s > {s.time_budget:g} s)"
        self._warm = wv
        self._warm_lam = (np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel())
        Um = wv[iu:iu + nU].reshape(len(L.moves), nc)
        u_plan = Um[nlp["step_move"]]
        x_plan = wv[:nX].reshape(N, self.nx)
        self.plan = {"t": float(t), "u": u_plan, "x": x_plan}
        slack = wv[iu + nU:iu + nU + nS].reshape(N, n, 2)
        active = self._active(np.asarray(sol["g"]).ravel(), Um)
        self.last_active = active
        rec.update({"objective": float(sol["f"]), "slack_max": float(slack.max()),
                    "n_active": len(active), "active": _describe(active),
                    "slack_sum": float(slack.sum()),
                    "slack_electrical": float(slack[:, :, 0].max()),
                    "slack_mechanical": float(slack[:, :, 1].max())})
        return u_plan[0].copy(), "solved"

    def _active(self, gv: np.ndarray, Um: np.ndarray, tol: float = 1e-6
                ) -> list[tuple[str, int, int]]:
        """The plan's active inequalities, as the AMPC's ``(name, unit, step)``: a row within
        ``tol`` of a finite bound (a collocation row at its step), the power commands at
        the converter's range."""
        nlp = self._nlp
        lbg, ubg = nlp["lbg"], nlp["ubg"]
        out: set[tuple[str, int, int]] = set()
        for name, unit, start, steps in nlp["blocks"]:
            if name in ("peak", "tracking"):
                continue
            sl = slice(start, start + len(steps))
            near = (np.abs(gv[sl] - lbg[sl]) < tol) | (np.abs(ubg[sl] - gv[sl]) < tol)
            out.update((name, unit, int(k)) for k in np.unique(steps[near]))
        lo, hi = self._power_bounds(float(self.estimator.z[self.nx]))
        for j, k in enumerate(nlp["moves"]):
            for i in range(self.n):
                p = Um[j, 2 * i]
                if min(p - lo[i], hi[i] - p) < tol:
                    out.add(("converter_power", i + 1, int(k)))
        return sorted(out, key=lambda a: (a[0], a[1], a[2]))


def _build(plant, settings: NMPCSettings, sample_time: float, unit=None) -> NMPC:
    """The plant's one NMPC (the registry's builder; its sample time is a setting)."""
    return NMPC(plant, settings)


#: The registry's entry of the nonlinear MPC reference (not a case-study controller by
#: default: ``--controllers fsps,vic,ampc,nmpc`` adds it).
SPEC = register(ControllerSpec(
    "nmpc", "nonlinear MPC reference: the AMPC's problem on the nonlinear model (IPOPT)",
    _build, settings=NMPCSettings, scope="plant", discrete=True, label="VSPS + NMPC",
    color="C5", title="NMPC", reference=True,
    small_signal={"objective": "literal", "plan_weight": 0.0}))
