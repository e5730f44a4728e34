"""AMPC step cost: the full step against the bare PIQP solve, python-control's MPC and do-mpc.

For each horizon ``N`` and number of units ``n``, in one run:

* **full step**: the AMPC's whole step in closed loop on the plant (estimate, linearize,
  discretize, constraints, build, solve, diagnostics), median and 99th percentile over the
  steps of a load-step transient (the gate at its rate limit: a QP with active constraints);
* **bare solve**: PIQP's ``solve()`` alone on the same QP (its last step's data, set up once
  on a fresh solver with the same settings), median of repeated solves, in each formulation:
  the sparse multistage QP (``sparse_median_ms``, also ``bare_median_ms``), its condensed form
  on PIQP's dense backend (``condensed_median_ms``; the condensing itself,
  ``condense_median_ms``), and DAQP, a dense active-set solver, on the condensed QP
  (``daqp_median_ms``, if it imports: ``pip install daqp``; a reference, not the AMPC's
  solver); the condensed form on the working set of rows the AMPC's screening kept at its
  last step (``screened_median_ms``, ``screened_rows`` of ``rows``; ``AMPCSettings.screening``);
  ``formulation``, the one the AMPC chose for these sizes (``auto``);
* **python-control**: ``control.optimal.create_mpc_iosystem`` on the same linear problem
  (the AMPC's discrete model at the operating point, the same weights on the frequency and the
  speeds, the power and gate commands within their ranges; its own solver: SciPy's SLSQP over
  the input sequence), one MPC evaluation, for ``N <= 20`` and ``n <= 2`` (beyond, a single
  evaluation takes minutes);
* **do-mpc** (if it imports; ``pip install vsps-toolbox[bench]``): the same linear problem in
  do-mpc (CasADi and IPOPT), one ``make_step``.

Requirement checked: the full step costs at most 2x the bare solve at ``N = 20, n = 2``, and
grows no faster than linearly in ``N``; the growth is split into the step's own work, PIQP's
time per iteration and its iteration count. ``--json FILE`` writes ``{"rows": [...]}``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import time
import warnings

import control
import control.optimal as opt
import numpy as np
import piqp

from vsps_toolbox import load_unit
from vsps_toolbox.cases import ieee24_grid
from vsps_toolbox.controllers import AMPC, AMPCSettings
from vsps_toolbox.controllers.ampc.condensed import Condenser
from vsps_toolbox.models import build_plant
from vsps_toolbox.simulation import LoadStep, Scenario, simulate


def full_and_bare(n: int, N: int, steps: int, repeats: int, slack_scope: str = "horizon"):
    unit = load_unit("paper-250MW")
    plant = build_plant(ieee24_grid(), [unit] * n, [200.0] * n, "vsps")
    ampc = AMPC(plant, AMPCSettings(N=N, Nc=min(10, N), slack_scope=slack_scope))
    res = simulate(plant, [ampc], Scenario("step", (LoadStep(0.0, 150.0 * n),)),
                   steps * ampc.sample_time, progress=False)
    d = res.diagnostics_frame("ampc")
    if not (d["status"] == "solved").all():
        raise RuntimeError(f"N = {N}, n = {n}: a step did not solve: {set(d['status'])}")
    res_t = d[["t_step_s", "t_solve_s", "iterations"]].to_numpy()
    qp = ampc._qp  # the last step's QP as assembled (sparse, upper-triangular P)
    solver = piqp.SparseSolver()
    st = solver.settings
    st.eps_abs, st.eps_rel, st.max_iter = (ampc.settings.eps_abs, ampc.settings.eps_rel,
                                           ampc.settings.max_iter)
    st.kkt_solver = getattr(piqp.KKTSolver, ampc.settings.kkt_solver)
    st.preconditioner_scale_cost = True
    solver.setup(P=qp["P"], c=qp["c"], A=qp["A"], b=qp["b"], G=qp["G"],
                 h_l=qp["h_l"], h_u=qp["h_u"], x_l=qp["x_l"], x_u=qp["x_u"])
    bare = _timed(solver.solve, repeats)
    status = solver.solve()
    if status != piqp.PIQP_SOLVED:
        raise RuntimeError(f"N = {N}, n = {n}: the bare re-solve failed: {status}")
    z_sparse = np.array(solver.result.x)
    out = {"sparse": bare, "sparse_iterations": int(solver.result.info.iter)}
    # the condensed form, on PIQP's dense backend and on DAQP
    cond = Condenser(ampc.layout)
    condense = _timed(lambda: cond.condense(qp), repeats)
    dense, z0, Z = cond.condense(qp)
    data = {k: dense[k] for k in ("P", "c", "G", "h_l", "h_u", "x_l", "x_u")}
    ds = piqp.DenseSolver()
    ds.settings.eps_abs, ds.settings.eps_rel = ampc.settings.eps_abs, ampc.settings.eps_rel
    ds.settings.max_iter = ampc.settings.max_iter
    ds.settings.preconditioner_scale_cost = True
    ds.setup(**data)
    out["condensed"] = _timed(ds.solve, repeats)
    if ds.solve() != piqp.PIQP_SOLVED:
        raise RuntimeError(f"N = {N}, n = {n}: the condensed re-solve failed")
    out["condensed_iterations"] = int(ds.result.info.iter)
    z_cond = z0 + Z @ np.array(ds.result.x)
    out["condense"] = condense
    # the screened condensed solve: the working set of rows the AMPC kept at its last step
    work = getattr(ampc, "_working", None)
    out["screened"], out["screened_rows"] = None, None
    if work is not None and len(work) == len(data["h_l"]):
        sd = piqp.DenseSolver()
        sd.settings.eps_abs, sd.settings.eps_rel = ampc.settings.eps_abs, ampc.settings.eps_rel
        sd.settings.max_iter = ampc.settings.max_iter
        sd.settings.preconditioner_scale_cost = True
        sd.setup(**{**data, "G": data["G"][work], "h_l": data["h_l"][work],
                    "h_u": data["h_u"][work]})
        out["screened"] = _timed(sd.solve, repeats)
        if sd.solve() == piqp.PIQP_SOLVED:
            z_scr = z0 + Z @ np.array(sd.result.x)
            out["screened_rows"] = int(work.sum())
            out["screened_first_move_difference"] = float(
                np.abs(ampc.layout.u(z_scr)[0] - ampc.layout.u(z_sparse)[0]).max())
    L = ampc.layout
    out["first_move_difference"] = float(np.abs(L.u(z_cond)[0] - L.u(z_sparse)[0]).max())
    out["daqp"] = None
    if importlib.util.find_spec("daqp") is not None:
        import daqp  # noqa: PLC0415  (an optional extra, imported only if present)

        big = 1e30  # DAQP's infinity
        bu = np.minimum(np.concatenate([data["x_u"], data["h_u"]]), big)
        bl = np.maximum(np.concatenate([data["x_l"], data["h_l"]]), -big)
        sense = np.zeros(len(bu), dtype=np.int32)
        H = np.ascontiguousarray(data["P"])
        Ac = np.ascontiguousarray(data["G"])

        def run_daqp():
            return daqp.solve(H, data["c"], Ac, bu, bl, sense)

        out["daqp"] = _timed(run_daqp, repeats)
        y, _, flag, _ = run_daqp()
        if flag != 1:
            raise RuntimeError(f"N = {N}, n = {n}: DAQP failed on the condensed QP: {flag}")
        z_daqp = z0 + Z @ np.asarray(y)
        out["daqp_first_move_difference"] = float(
            np.abs(L.u(z_daqp)[0] - L.u(z_sparse)[0]).max())
    return ampc, res_t, out


def _timed(fn, repeats: int) -> np.ndarray:
    t = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        t.append(time.perf_counter() - t0)
    return np.array(t)


def linear_problem(ampc: AMPC):
    """The AMPC's problem as a plain linear MPC: the discrete model at the operating point,
    the cost on omega_pcc and the speeds, the commands' ranges; deviation variables."""
    mp = ampc.model_plant
    m = mp.model
    st = ampc.predictor.at(mp.x0, mp.u0)
    Ad, Bd, C = st.Ad[0], st.Bd[0][:, ampc._iu_ctrl], st.C[0]
    rows = [m.index("output", "omega_pcc")] + [m.index("output", f"omega_r[{i + 1}]")
                                              for i in range(ampc.n)]
    s = ampc.settings
    W = np.diag([s.p_pcc] + [s.p_i] * ampc.n)
    Q = C[rows].T @ W @ C[rows]
    R = np.diag([s.r_p, s.r_g] * ampc.n)
    u0 = mp.u0[ampc._iu_ctrl]
    lo = np.concatenate([[lim.p_min, lim.g_min] for lim in ampc.limits]) - u0
    hi = np.concatenate([[lim.p_max, lim.g_max] for lim in ampc.limits]) - u0
    x0 = np.zeros(len(m.states))
    x0[m.index("state", "omega_pcc")] = -0.005  # a frequency dip to answer
    return Ad, Bd, Q, R, lo, hi, x0


def python_control_time(ampc: AMPC, N: int) -> float:
    Ad, Bd, Q, R, lo, hi, x0 = linear_problem(ampc)
    sysd = control.ss(Ad, Bd, np.eye(len(Ad)), 0, ampc.sample_time)
    cost = opt.quadratic_cost(sysd, Q, R)
    ctrl = opt.create_mpc_iosystem(sysd, np.arange(N) * ampc.sample_time, cost,
                                   [opt.input_range_constraint(sysd, lo, hi)])
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ctrl.output(0.0, np.zeros(ctrl.nstates), x0)
    return time.perf_counter() - t0


def do_mpc_time(ampc: AMPC, N: int) -> float | None:
    if importlib.util.find_spec("do_mpc") is None:
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import do_mpc  # noqa: PLC0415  (an optional extra, imported only if present)
    Ad, Bd, Q, R, lo, hi, x0 = linear_problem(ampc)
    model = do_mpc.model.Model("discrete")
    x = model.set_variable("_x", "x", (len(Ad), 1))
    u = model.set_variable("_u", "u", (Bd.shape[1], 1))
    model.set_rhs("x", Ad @ x + Bd @ u)
    model.setup()
    mpc = do_mpc.controller.MPC(model)
    mpc.settings.n_horizon = N
    mpc.settings.t_step = ampc.sample_time
    mpc.settings.store_full_solution = False
    mpc.settings.nlpsol_opts = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes"}
    stage = x.T @ Q @ x
    mpc.set_objective(lterm=stage, mterm=stage)
    mpc.set_rterm(u=np.diag(R))
    mpc.bounds["lower", "_u", "u"] = lo
    mpc.bounds["upper", "_u", "u"] = hi
    mpc.setup()
    mpc.x0 = x0
    mpc.set_initial_guess()
    t0 = time.perf_counter()
    mpc.make_step(x0)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizons", default="10,20,50,100")
    ap.add_argument("--units", default="1,2,4,8")
    ap.add_argument("--steps", type=int, default=30, help="AMPC steps per configuration")
    ap.add_argument("--repeats", type=int, default=30, help="bare solves per configuration")
    ap.add_argument("--slack-scope", default="horizon", choices=("horizon", "step"),
                    help="the AMPC's slacks (default horizon: the condensed QP stays small)")
    ap.add_argument("--json")
    args = ap.parse_args()
    rows = []
    print(f"{'N':>4} {'n':>2} {'full med ms':>11} {'full p99':>9} {'bare med':>9} {'ratio':>6} "
          f"{'iters':>5} {'ms/iter':>7} {'overhead':>8} {'python-control ms':>17} "
          f"{'do-mpc ms':>10} {'form':>9} {'sparse':>7} {'condensed':>9} {'daqp':>7}")
    for N in map(int, args.horizons.split(",")):
        for n in map(int, args.units.split(",")):
            ampc, steps, bare = full_and_bare(n, N, args.steps, args.repeats, args.slack_scope)
            steps = steps[1:]  # the first step sets the solver up
            full, solve, iters = steps[:, 0], steps[:, 1], steps[:, 2]
            pc = python_control_time(ampc, N) * 1e3 if N <= 20 and n <= 2 else None
            dm = do_mpc_time(ampc, N)
            row = {"N": N, "units": n, "full_median_ms": float(np.median(full) * 1e3),
                   "full_p99_ms": float(np.percentile(full, 99) * 1e3),
                   "bare_median_ms": float(np.median(bare["sparse"]) * 1e3),
                   "bare_iterations": bare["sparse_iterations"],
                   "overhead_median_ms": float(np.median(full - solve) * 1e3),
                   "iterations_median": float(np.median(iters)),
                   "solve_per_iteration_ms": float(np.median(solve / iters) * 1e3),
                   "python_control_median_ms": pc,
                   "do_mpc_median_ms": None if dm is None else dm * 1e3,
                   "formulation": ampc.formulation,
                   "slack_scope": args.slack_scope,
                   "sparse_median_ms": float(np.median(bare["sparse"]) * 1e3),
                   "condensed_median_ms": float(np.median(bare["condensed"]) * 1e3),
                   "condensed_iterations": bare["condensed_iterations"],
                   "condense_median_ms": float(np.median(bare["condense"]) * 1e3),
                   "first_move_difference": bare["first_move_difference"],
                   "daqp_median_ms": (None if bare["daqp"] is None else
                                      float(np.median(bare["daqp"]) * 1e3)),
                   "daqp_first_move_difference": bare.get("daqp_first_move_difference"),
                   "screened_median_ms": (None if bare["screened"] is None else
                                          float(np.median(bare["screened"]) * 1e3)),
                   "screened_rows": bare["screened_rows"],
                   "rows": int(ampc.layout.n_in),
                   "screened_first_move_difference": bare.get(
                       "screened_first_move_difference")}
            rows.append(row)
            fmt = (lambda v: "-" if v is None else f"{v:.1f}")  # noqa: E731
            print(f"{N:>4} {n:>2} {row['full_median_ms']:>11.2f} {row['full_p99_ms']:>9.2f} "
                  f"{row['bare_median_ms']:>9.2f} "
                  f"{row['full_median_ms'] / row['bare_median_ms']:>6.2f} "
                  f"{row['iterations_median']:>5.0f} {row['solve_per_iteration_ms']:>7.3f} "
                  f"{row['overhead_median_ms']:>8.2f} {fmt(pc):>17} "
                  f"{fmt(row['do_mpc_median_ms']):>10} {row['formulation']:>9} "
                  f"{row['sparse_median_ms']:>7.2f} {row['condensed_median_ms']:>9.2f} "
                  f"{fmt(row['daqp_median_ms']):>7}", flush=True)
    ref = [r for r in rows if r["N"] == 20 and r["units"] == 2]
    if ref:
        ratio = ref[0]["full_median_ms"] / ref[0]["bare_median_ms"]
        print(f"requirement: full step / bare solve at N = 20, n = 2: {ratio:.2f} (<= 2: "
              f"{'met' if ratio <= 2 else 'NOT met'})")
    for n in sorted({r["units"] for r in rows}):
        rs = sorted((r for r in rows if r["units"] == n), key=lambda r: r["N"])
        if len(rs) > 1:
            a, b = rs[0], rs[-1]
            k = b["N"] / a["N"]
            parts = {key: (b[key] / a[key]) / k for key in
                     ("full_median_ms", "overhead_median_ms", "solve_per_iteration_ms")}
            print(f"n = {n}, N = {a['N']} -> {b['N']}, growth over linear: full step "
                  f"{parts['full_median_ms']:.2f}, the step without the solve "
                  f"{parts['overhead_median_ms']:.2f}, PIQP per iteration "
                  f"{parts['solve_per_iteration_ms']:.2f}; iterations "
                  f"{a['iterations_median']:.0f} -> {b['iterations_median']:.0f}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"rows": rows}, fh, indent=2)


if __name__ == "__main__":
    main()
