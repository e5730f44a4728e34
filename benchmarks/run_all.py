"""Run every benchmark, one after the other, and record the numbers the docs show.

    python benchmarks/run_all.py [--out docs/benchmarks_results] [--quick]

Each script writes its JSON (``--json``); ``machine.json`` records where. The documentation's
benchmarks page is generated from these files (rerun this on your machine to get yours; run it
on an idle machine: the ratios are against baselines in the same run, the absolute times are
the machine's).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def machine() -> dict:
    cpu = "unknown"
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            cpu = next((ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name")), cpu)
    except OSError:
        pass
    return {"date": datetime.date.today().isoformat(), "cpus": os.cpu_count(), "cpu": cpu,
            "python": platform.python_version(), "platform": platform.platform(terse=True)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(HERE.parent / "docs" / "benchmarks_results"))
    ap.add_argument("--quick", action="store_true", help="smaller grids (a check, not a record)")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs = {"startup": [], "derive": [], "analyze": [], "simulate": [],
            "ampc": ["--horizons", "10,20,50", "--units", "1,2"], "bound": []}
    if args.quick:
        runs.update(derive=["--points", "20"], analyze=["--points", "4"],
                    simulate=["--duration", "5", "--ampc-duration", "5"],
                    ampc=["--horizons", "10", "--units", "1", "--steps", "5", "--repeats", "5"],
                    bound=["--horizon", "2"])
    for name, extra in runs.items():
        print(f"benchmarks/{name}.py {' '.join(extra)}", flush=True)
        subprocess.run([sys.executable, str(HERE / f"{name}.py"), *extra, "--json",
                        str(out / f"{name}.json")], check=True)
    (out / "machine.json").write_text(json.dumps(machine(), indent=1) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
