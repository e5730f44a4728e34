"""Benchmark of the sampled-data simulator: real-time factors of the reduced and detailed plants
for the paper's 300 MW step, against a baseline in the same run.

Baseline: the same plant, controllers and breakpoints integrated by SciPy's ``solve_ivp`` (BDF)
with the same CasADi right-hand side and exact Jacobian, so the ratio isolates the integrator
(CasADi's CVODES against SciPy's BDF), not the model.

Configurations: FSPS units, VSPS units on the reduced and on the detailed plant with their
governors, VSPS units on the reduced plant with VIC. Each runs twice: with its controllers
sampled at 100 Hz (the default), and with their laws integrated with the plant
(``laws="continuous"``), whose baseline is SciPy's
BDF on the same continuous closed loop in one call per interval between events; the
difference between the two runs' grid frequency is recorded (``continuous_max_diff_hz``).

Run: python benchmarks/simulate.py [--duration 20] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import time

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from vsps_toolbox.cases import ieee24
from vsps_toolbox.simulation import simulate
from vsps_toolbox.simulation.engine import _Integrated


def scipy_baseline(case, duration: float, dt: float = 0.01) -> tuple[float, np.ndarray]:
    """Wall time and final state of the same closed loop integrated by solve_ivp (BDF)."""
    plant = case.plant
    m = plant.model
    x = plant.x0.copy()
    u = dict(zip(m.inputs, plant.u0.tolist(), strict=True))
    for c in case.controllers:
        c.reset(plant.outputs_at(x, plant.u0), u)
    for e in case.scenario.events:
        e.apply(u)
    t0 = time.perf_counter()
    for t in np.arange(0.0, duration - 1e-9, dt):
        uvec = np.array([u[n] for n in m.inputs])
        y = plant.outputs_at(x, uvec)
        for c in case.controllers:
            u.update(c.step(float(t), y))
        uvec = np.array([u[n] for n in m.inputs])
        sol = solve_ivp(lambda _t, xx, uu=uvec: np.asarray(m.f(xx, uu, m.p0)).ravel(),
                        (t, t + dt), x, method="BDF", rtol=1e-7, atol=1e-9,
                        jac=lambda _t, xx, uu=uvec: m.linearization(xx, uu)[2])
        x = sol.y[:, -1]
    return time.perf_counter() - t0, x


def scipy_continuous_baseline(case, duration: float) -> tuple[float, np.ndarray]:
    """Wall time and final plant state of the continuous closed loop (the governors' laws
    integrated with the plant) by solve_ivp (BDF), the system's exact Jacobian from CasADi."""
    plant = case.plant
    m = plant.model
    u = dict(zip(m.inputs, plant.u0.tolist(), strict=True))
    y0 = plant.outputs_at(plant.x0, plant.u0)
    for c in case.controllers:
        c.reset({k: y0[k] for k in c.measurements}, {k: u[k] for k in c.outputs})
    folded = [(c, c.continuous_law()) for c in case.controllers]
    system = _Integrated(plant, folded)
    f = ca.Function("f", [system.x, system.u, system.p],
                    [system.xdot, ca.jacobian(system.xdot, system.x)])
    x = np.concatenate([plant.x0, *[law.x0 for _, law in folded]])
    times = sorted({e.t for e in case.scenario.events} | {0.0, duration})
    events = sorted(case.scenario.events, key=lambda e: e.t)
    t0 = time.perf_counter()
    for a, b in zip(times[:-1], times[1:], strict=True):
        for e in events:
            if abs(e.t - a) < 1e-12:
                e.apply(u)
        uvec = np.array([u[n] for n in m.inputs])
        sol = solve_ivp(lambda _t, xx, uu=uvec: np.asarray(f(xx, uu, m.p0)[0]).ravel(),
                        (a, b), x, method="BDF", rtol=1e-7, atol=1e-9,
                        jac=lambda _t, xx, uu=uvec: np.asarray(f(xx, uu, m.p0)[1]))
        x = sol.y[:, -1]
    return time.perf_counter() - t0, x[:len(m.states)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--repeats", type=int, default=5,
                    help="runs of each configuration (the median is kept, the spread reported)")
    ap.add_argument("--ampc-duration", type=float, default=30.0,
                    help="the closed-loop AMPC run on the reduced plant, s (0: skipped)")
    ap.add_argument("--json")
    args = ap.parse_args()
    out = {}
    for units, plant, ctl in (("fsps", "reduced", "governor"), ("vsps", "reduced", "governor"),
                              ("vsps", "detailed", "governor"), ("vsps", "reduced", "vic")):
        walls = []
        for _ in range(max(1, args.repeats)):
            case = ieee24(units, ctl, plant=plant)
            res = simulate(case.plant, case.controllers, case.scenario, args.duration,
                           progress=False)
            walls.append(res.meta["wall_time_s"])
        wall = float(np.median(walls))
        case = ieee24(units, ctl, plant=plant)  # fresh controllers for the baseline
        base_wall, x_end = scipy_baseline(case, args.duration)
        x_ours = np.array([res[n][-1] for n in case.plant.model.states])
        key = f"{units}-{plant}" + ("-vic" if ctl == "vic" else "")
        out[key] = {"realtime_factor": args.duration / wall,
                    "realtime_factor_min": args.duration / max(walls),
                    "realtime_factor_max": args.duration / min(walls),
                    "repeats": len(walls),
                    "scipy_bdf_realtime_factor": args.duration / base_wall,
                    "speedup_vs_scipy_bdf": base_wall / wall,
                    "final_state_max_diff": float(np.max(np.abs(x_end - x_ours)))}
        # the governors' laws integrated with the plant
        walls_c = []
        for _ in range(max(1, args.repeats)):
            case = ieee24(units, ctl, plant=plant)
            res_c = simulate(case.plant, case.controllers, case.scenario, args.duration,
                             progress=False, laws="continuous")
            walls_c.append(res_c.meta["wall_time_s"])
        wall_c = float(np.median(walls_c))
        case = ieee24(units, ctl, plant=plant)
        base_c, x_end_c = scipy_continuous_baseline(case, args.duration)
        x_c = np.array([res_c[n][-1] for n in case.plant.model.states])
        f_hz = res.meta["frequency_hz"]
        out[key].update({
            "continuous_laws": res_c.meta["continuous_laws"],
            "continuous_realtime_factor": args.duration / wall_c,
            "continuous_realtime_factor_min": args.duration / max(walls_c),
            "continuous_realtime_factor_max": args.duration / min(walls_c),
            "continuous_scipy_bdf_realtime_factor": args.duration / base_c,
            "continuous_speedup_vs_scipy_bdf": base_c / wall_c,
            "continuous_speedup_vs_sampled_scipy_bdf": base_wall / wall_c,
            "continuous_final_state_max_diff": float(np.max(np.abs(x_end_c - x_c))),
            "continuous_max_diff_hz": float(f_hz * np.max(np.abs(res["omega_pcc"]
                                                                 - res_c["omega_pcc"]))),
            "continuous_nadir_diff_hz": float(f_hz * abs(res["omega_pcc"].min()
                                                         - res_c["omega_pcc"].min()))})
        print(f"{key:16s} real-time factor {args.duration / wall:7.1f} "
              f"({out[key]['realtime_factor_min']:.1f}-{out[key]['realtime_factor_max']:.1f})   SciPy BDF "
              f"{args.duration / base_wall:6.1f}   ratio {base_wall / wall:5.1f} x   "
              f"(final states agree to {out[key]['final_state_max_diff']:.1e})")
        print(f"{'  continuous':16s} real-time factor {args.duration / wall_c:7.1f}   SciPy BDF "
              f"{args.duration / base_c:6.1f}   ratio {base_c / wall_c:5.1f} x   (final states "
              f"agree to {out[key]['continuous_final_state_max_diff']:.1e}; the frequency "
              f"differs from the sampled run's by {out[key]['continuous_max_diff_hz']:.1e} Hz)")
    if args.ampc_duration > 0:
        # the AMPC (the AMPCSettings defaults) in closed loop on the stock case's reduced
        # plant: the whole run against real time
        case = ieee24("vsps", "ampc")
        res = simulate(case.plant, case.controllers, case.scenario, args.ampc_duration,
                       progress=False)
        steps = [1e3 * d["t_step_s"] for d in res.diagnostics.get("ampc", [])
                 if "t_step_s" in d]
        out["closed_loop_ampc"] = {
            "duration_s": args.ampc_duration, "wall_time_s": res.meta["wall_time_s"],
            "realtime_factor": res.meta["realtime_factor"],
            "sample_time_s": case.controllers[0].sample_time,
            "step_median_ms": float(np.median(steps)) if steps else None,
            "max_deviation_hz": float(res.meta["frequency_hz"]
                                      * (1.0 - res["omega_pcc"].min()))}
        c = out["closed_loop_ampc"]
        print(f"AMPC closed loop {args.ampc_duration:g} s: {c['wall_time_s']:.1f} s wall, "
              f"{c['realtime_factor']:.2f} x real time, step median {c['step_median_ms']:.1f} ms")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
