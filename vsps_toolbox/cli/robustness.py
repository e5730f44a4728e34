"""``vsps robustness``: a controller design over an uncertain plant, noise and disturbances."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import VSPSError
from ..params import OutputSet
from .common import FORCE_HINT, _as_option, _Help, _local_workers


def add_robustness(sub) -> None:
    ro = sub.add_parser("robustness", formatter_class=_Help,
                        help="robustness Monte Carlo: the controllers over an uncertain plant, "
                        "noisy measurements and uncertain disturbances",
                        description="Draws samples of a study's uncertainty (a TOML file: "
                        "[study] and one [uncertainty.NAME] table per uncertain quantity; "
                        "--example for the shipped one, --parameters for the quantities) by "
                        "Latin hypercube or Sobol from --seed, runs every controller on each "
                        "sample's perturbed plant with its nominal model (a paired "
                        "comparison), and reports per controller the success rate (no "
                        "error, no fallback, every limit kept), the violation rate per "
                        "limit, the maximum frequency deviation's median, p5, p95 and worst, "
                        "the paired improvement over FSPS and VIC and the rank correlation "
                        "of the deviation with each uncertain quantity; writes "
                        "robustness.json, robustness.txt, robustness.png and the worst "
                        "samples' files (replay one with vsps simulate --replay FILE) all "
                        "or nothing.")
    ro.add_argument("study", nargs="?", metavar="STUDY.toml", help="the study's file")
    ro.add_argument("--example", action="store_true",
                    help="the shipped example study (the uncertainty of the docs' example)")
    ro.add_argument("--parameters", action="store_true",
                    help="list the quantities a study may make uncertain, and exit")
    ro.add_argument("--replay", metavar="FILE",
                    help="run one sample again from its file (DIR/sample-17.toml, written "
                    "with --out) and print its record")
    ro.add_argument("--samples", type=int, default=100, help="how many samples (1 to 100000)")
    ro.add_argument("--seed", type=int, default=0, help="the samples' and the noise's seed")
    ro.add_argument("--controllers", metavar="NAME[,NAME...]", default=None,
                    help="registered controller names, each compared with every one before "
                    "it (vsps controllers lists them); default: the paper's comparison, the "
                    "fixed-speed units first")
    ro.add_argument("--workers", type=int, default=1, help="worker processes (1: serial)")
    ro.add_argument("--scheduler", metavar="ADDRESS", default=None,
                    help="run on an existing Dask distributed scheduler (tcp://host:8786)")
    ro.add_argument("--store", metavar="DIR",
                    help="keep each sample's result here as it comes (default with --resume: "
                    "OUT/store)")
    ro.add_argument("--resume", action="store_true",
                    help="take the finished samples from the store and compute the others")
    ro.add_argument("--out", metavar="DIR", help="write the record, the table, the figure and "
                    "the worst samples' files")
    ro.add_argument("--json", metavar="FILE", help="write the record as JSON")
    ro.add_argument("--force", action="store_true", help="replace existing output files")
    ro.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _parameters() -> int:
    from ..studies.robustness import PARAMETERS, RobustnessStudy

    nominal = RobustnessStudy({}).nominal()
    print(f"{'quantity':<20} {'unit':<14} {'nominal':>9}  what")
    for k, (what, unit, _) in PARAMETERS.items():
        print(f"{k:<20} {unit:<14} {nominal[k]:>9.4g}  {what}")
    return 0


def _replay(path: str) -> int:
    from ..studies.robustness import read_sample, run_sample

    spec = read_sample(path)
    res = run_sample(spec["sample"], spec["controllers"], **spec["options"])
    print(f"sample {spec['index']} of {path}:")
    for name, rec in res.items():
        if "error" in rec:
            print(f"  {name:<8} error: {rec['error']}")
            continue
        print(f"  {name:<8} max deviation {rec['max_deviation_hz']:.4f} Hz at "
              f"{rec['time_s']:.2f} s, success {rec['success']}, fallbacks {rec['fallbacks']}"
              + (f", limits kept {rec['limits_kept']}" if "limits_kept" in rec else ""))
    stored = spec.get("result")
    if stored:
        same = all(abs(stored[c].get("max_deviation_hz", 0.0) - res[c].get(
            "max_deviation_hz", 0.0)) <= 1e-9 for c in stored if c in res)
        print(f"  the stored result {'is reproduced' if same else 'differs'}")
        return 0 if same else 1
    return 0


def _robustness(args: argparse.Namespace) -> int:
    from ..studies.robustness import EXAMPLE, RobustnessStudy, robustness

    if args.parameters:
        return _parameters()
    if args.replay:
        return _replay(args.replay)
    if bool(args.study) == bool(args.example):
        raise VSPSError("name a study file or pass --example (one of them)")
    if not 1 <= args.samples <= 100_000:
        raise VSPSError(f"--samples {args.samples}: valid range [1, 100000]")
    if args.seed < 0:
        raise VSPSError(f"--seed {args.seed}: expected an integer >= 0")
    if not 1 <= args.workers <= 64:
        raise VSPSError(f"--workers {args.workers}: valid range [1, 64]")
    if args.scheduler and args.workers > 1:
        raise VSPSError("--scheduler runs on the cluster's workers: leave out --workers")
    if args.out and Path(args.out).exists() and not Path(args.out).is_dir():
        raise VSPSError(f"--out {args.out}: not a directory")
    study = EXAMPLE if args.example else RobustnessStudy.from_toml(args.study)
    from ..controllers import registry
    from ..studies.case_study import study_controllers

    try:
        names = (study_controllers(None) if args.controllers is None else
                 [c.strip() for c in args.controllers.split(",") if c.strip()])
        for c in names:
            registry.get(c)
    except VSPSError as exc:
        raise _as_option(exc, args) from None
    store = args.store or (str(Path(args.out) / "store") if args.resume and args.out else None)
    if args.resume and store is None:
        raise VSPSError("--resume needs the store: pass --store DIR (or --out DIR)")
    if store and not args.resume and Path(store, "study.json").exists():
        raise VSPSError(f"--store {store}: holds a study already; pass --resume to continue "
                        "it, or use another folder")
    outputs = OutputSet(args.force, FORCE_HINT)
    from ..studies.robustness import Robustness

    for name in Robustness.FILES if args.out else ():
        outputs.add(Path(args.out) / name)
    if args.json:
        outputs.add(args.json)
    if not args.quiet:
        print(f"robustness study {study.name!r}: {args.samples} samples (seed {args.seed}, "
              f"{study.sampling}), {', '.join(names)} on each for {study.duration_s:g} s; "
              f"uncertain: {', '.join(study.random) or 'nothing'}", file=sys.stderr)
    with outputs:
        kw = {"seed": args.seed, "controllers": names, "progress": not args.quiet,
              "store": store}
        if args.scheduler:
            try:
                from distributed import Client
            except ImportError:
                raise VSPSError("--scheduler needs Dask: pip install 'vsps-toolbox[cluster]'"
                                ) from None
            try:
                client = Client(args.scheduler, timeout=30)
            except OSError as exc:
                raise VSPSError(f"--scheduler {args.scheduler}: cannot connect ({exc})") from None
            with client:
                result = robustness(study, args.samples, executor=client, **kw)
        elif args.workers > 1:
            with _local_workers(args.workers, args.quiet) as ex:
                result = robustness(study, args.samples, executor=ex, **kw)
        else:
            result = robustness(study, args.samples, **kw)
        result.write(args.out, json_file=args.json, outputs=outputs)
        if args.out:
            result.write_worst(args.out, outputs=outputs)
    print(result.table())
    if args.out:
        worst = result.worst_files()
        if worst:
            print(f"the worst samples: vsps robustness --replay "
                  f"{Path(args.out) / worst[0]} (and {', '.join(worst[1:]) or 'no other'})")
    return 0
