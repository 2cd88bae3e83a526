"""``taichi-dem sweep`` and ``taichi-dem calibrate``: their arguments and what they print."""
from __future__ import annotations

import argparse
import sys

from ..core.arguments import positive_int


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {value}")
    return value


def add_cluster_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("spec", help="the spec: a TOML file (see taichi_dem.sweep.spec, or the README)")
    p.add_argument("--out", help="output folder (default: renders/sweeps/<spec file name>)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="an existing Dask scheduler, e.g. tcp://10.0.0.5:8786 (default: a local cluster)")
    p.add_argument("--workers", type=positive_int, help="local workers (default: as many as points and cores allow)")
    p.add_argument("--threads", type=positive_int,
                   help="Taichi threads per point (default: the cores shared out between the local workers; "
                        "1 on a --scheduler cluster)")
    p.add_argument("--timeout", type=positive_float, help="seconds a point may run before it counts as failed")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def add_sweep_arguments(p: argparse.ArgumentParser) -> None:
    add_cluster_arguments(p)
    p.add_argument("--dry-run", action="store_true", help="list the points and which are done; run nothing")


def sweep(args) -> None:
    from . import SpecError, describe, run
    try:
        summary = run(args.spec, args.out, scheduler=args.scheduler, workers=args.workers, threads=args.threads,
                      timeout=args.timeout, dry_run=args.dry_run, progress=not args.quiet)
    except (SpecError, ValueError, ImportError) as e:
        sys.exit(f"taichi-dem sweep: {e}")
    except KeyboardInterrupt:
        interrupted("sweep", args)
    if args.dry_run:
        done = {p.id for p in summary["points"]} - {p.id for p in summary["todo"]}
        for p in summary["points"]:
            print(f"{p.id}  {'done   ' if p.id in done else 'to run '} {p.params}")
    print(describe(summary))


def add_calibrate_arguments(p: argparse.ArgumentParser) -> None:
    add_cluster_arguments(p)


def calibrate(args) -> None:
    from . import SpecError
    from .calibrate import describe, run
    try:
        result = run(args.spec, args.out, scheduler=args.scheduler, workers=args.workers, threads=args.threads,
                     timeout=args.timeout, progress=not args.quiet)
    except (SpecError, ValueError, ImportError) as e:
        sys.exit(f"taichi-dem calibrate: {e}")
    except KeyboardInterrupt:
        interrupted("calibrate", args)
    print(describe(result))


def interrupted(command: str, args) -> None:
    """Ctrl-C: the finished points' rows are kept; say how to go on (exit status 130)."""
    print(f"\ntaichi-dem {command}: interrupted; the points finished so far are in results.csv; "
          f"run the same command again to continue", file=sys.stderr)
    sys.exit(130)
