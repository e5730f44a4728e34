"""A seeded, per-file stratified sample of mutmut's mutants (not a test; run by hand).

A full ``mutmut run`` over the configured scope (``[tool.mutmut]`` in ``pyproject.toml``:
about 6500 mutants) takes about 4.5 hours on two cores. A kill rate measured on a sample of
each file's mutants estimates the full one (binomial standard error ``sqrt(p (1 - p) / n)``):

    mutmut run "vsps_toolbox.models.blocks*"          # once, to generate the mutants (^C)
    mutmut run $(python tests/mutation_sample.py --fraction 0.12 --seed 8)
    mutmut results --all true

Reads the mutant names from ``mutants/**/*.meta`` (written when mutmut generates them).
"""

from __future__ import annotations

import argparse
import glob
import json
import random


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fraction", type=float, default=0.12)
    ap.add_argument("--seed", type=int, default=8)
    ap.add_argument("--mutants", default="mutants")
    args = ap.parse_args()
    rng = random.Random(args.seed)
    picked: list[str] = []
    for meta in sorted(glob.glob(f"{args.mutants}/**/*.meta", recursive=True)):
        with open(meta, encoding="utf-8") as fh:
            names = sorted(json.load(fh)["exit_code_by_key"])
        k = round(args.fraction * len(names))
        picked += sorted(rng.sample(names, k)) if k else []
    print("\n".join(picked))


if __name__ == "__main__":
    main()
