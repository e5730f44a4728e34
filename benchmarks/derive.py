"""Benchmark of the derivation and of row evaluation, as ratios within one run.

Measures
  1. cold derivation: a fresh interpreter importing the package, deriving under the paper's
     assumptions and generating the numeric code (and, separately, EquivalentConstraints set-up);
  2. evaluating all rows at a new operating point: the generated code
     (EquivalentConstraints.matrices) against evaluating the same SymPy expressions directly
     (evalf with the values substituted), which is what a controller would pay without the
     generated code.

Run: python benchmarks/derive.py [--json FILE] [--points N]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

import numpy as np
import sympy as sp

from vsps_toolbox import EquivalentConstraints, load_unit
from vsps_toolbox.symbolic import derive
from vsps_toolbox.symbolic.derivation import LIMITS, inductance_substitution
from vsps_toolbox.symbolic.numeric import ARGS, X, numeric_functions, parameter_values

COLD = """
import time
t0 = time.perf_counter()
from vsps_toolbox.symbolic import derive, numeric_functions
t1 = time.perf_counter()
derive()
t2 = time.perf_counter()
numeric_functions()
t3 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2)
"""


def cold(repeats: int = 3) -> dict[str, float]:
    runs = []
    for _ in range(repeats):
        out = subprocess.run([sys.executable, "-c", COLD], capture_output=True, text=True,
                             check=True).stdout.split()
        runs.append([float(x) for x in out])
    imp, der, gen = (statistics.median(c) for c in zip(*runs, strict=True))
    return {"import_s": imp, "derive_s": der, "codegen_s": gen}


def sympy_direct(unit, points) -> float:
    """Seconds per operating point evaluating the SymPy expressions of all rows with evalf."""
    d = derive()
    ind = inductance_substitution()
    exprs = []
    for name in LIMITS:
        f = d.limits[name].subs(ind)
        exprs += [f] + [sp.diff(f, x) for x in X]
    exprs += [d.dynamic[k].subs(ind) for k in ("K_Ur2P", "T_r", "K_P2Ur")]
    pv = parameter_values(unit)
    t0 = time.perf_counter()
    for p, w in points:
        vals = dict(zip(ARGS, (p, 1.0, w, 1.0, 0.0, 0.0, *pv), strict=True))
        for e in exprs:
            e.evalf(subs=vals)
    return (time.perf_counter() - t0) / len(points)


def generated(ec, points, repeat: int = 5) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for p, w in points:
            ec.matrices(p, w)
        best = min(best, (time.perf_counter() - t0) / len(points))
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the results to this file")
    ap.add_argument("--points", type=int, default=200, help="operating points for SymPy direct")
    args = ap.parse_args()
    unit = load_unit("paper-250MW")
    c = cold()
    numeric_functions()  # warm: the set-up below then measures only what is per unit
    t0 = time.perf_counter()
    ec = EquivalentConstraints(unit)
    setup = time.perf_counter() - t0
    rng = np.random.default_rng(1)
    pts = list(zip(rng.uniform(0.2, 0.9, 20000), rng.uniform(0.86, 1.14, 20000), strict=True))
    t_gen = generated(ec, pts)
    t_sym = sympy_direct(unit, pts[: args.points])
    res = {**c, "constraints_setup_s": setup, "generated_us_per_point": t_gen * 1e6,
           "sympy_us_per_point": t_sym * 1e6, "speedup": t_sym / t_gen,
           "python": sys.version.split()[0], "sympy": sp.__version__}
    print(f"cold import             {c['import_s']:8.3f} s")
    print(f"cold derivation         {c['derive_s']:8.3f} s")
    print(f"code generation         {c['codegen_s']:8.3f} s")
    print(f"EquivalentConstraints() {setup:8.3f} s  (per unit: rated-range check and r_Ur)")
    print(f"all rows, generated     {t_gen * 1e6:8.2f} us per operating point")
    print(f"all rows, SymPy evalf   {t_sym * 1e6:8.0f} us per operating point")
    print(f"ratio                   {t_sym / t_gen:8.0f} x")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(res, fh, indent=2)


if __name__ == "__main__":
    main()
