"""`scout-host study list` and `scout-host study NAME [--out DIR] [--scheduler ADDRESS]`."""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..errors import UserError

EPILOG = """examples:
  scout-host study list
  scout-host study scout-coop-dlcc --out build/studies
  scout-host study all --out build/studies
  scout-host study planar-circle --scheduler tcp://10.0.0.5:8786
"""


def register(subparsers) -> None:
    p = subparsers.add_parser("study", help="reproduce a simulation study case (table, figures, JSON)",
                              description=__doc__, epilog=EPILOG,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("name", help="a case name, 'list', or 'all'")
    p.add_argument("--out", default="build/studies",
                   help="output directory; each case writes DIR/NAME/{table.md,results.json,*.png}")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the sweep's simulations on this Dask distributed scheduler")
    p.add_argument("--workers", type=int, default=None,
                   help="local worker processes (default: all cores); ignored with --scheduler")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(fn=cmd_study)


def cmd_study(args) -> int:
    # the case modules pull in the whole engine (sympy, scipy): loaded when a study runs, so
    # that every other scout-host command starts without them
    from .cases import load_all
    from .runner import Runner, single_thread_blas
    from .sweep import Ctx
    cases = load_all()
    if args.name == "list":
        w = max(len(n) for n in cases)
        for c in cases.values():
            print(f"{c.name:<{w}}  ~{c.minutes:g} min  {c.title}")
        return 0
    names = list(cases) if args.name == "all" else [args.name]
    unknown = [n for n in names if n not in cases]
    if unknown:
        raise UserError(f"unknown study {unknown[0]!r}; `scout-host study list` shows: "
                        + ", ".join(cases))
    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers must be >= 1, got {args.workers}")
    single_thread_blas()
    root = Path(args.out)
    from scout_model.model import load_robot
    for n in names:
        c = cases[n]
        ctx = Ctx(runner=None, out=root / n, quiet=args.quiet)
        ctx.out.mkdir(parents=True, exist_ok=True)
        ctx.say(f"study {n}: {c.title} (~{c.minutes:g} min)")
        for r in c.robots:            # compiled here, inherited by the forked workers
            load_robot(r)
        try:
            runner = Runner(scheduler=args.scheduler, workers=args.workers).__enter__()
        except OSError as e:
            raise UserError(f"cannot reach the Dask scheduler {args.scheduler}: {e}") from None
        ctx.runner = runner
        t = time.perf_counter()
        try:
            res = c.fn(ctx)
        finally:
            runner.__exit__(None, None, None)
        res.seconds = time.perf_counter() - t
        files = res.write(root / n)
        print(res.markdown())
        print("wrote " + ", ".join(str(f) for f in files))
    return 0


def main(argv=None) -> int:
    """`python -m scout_host.studies.cli NAME ...`: the same as `scout-host study NAME ...`."""
    ap = argparse.ArgumentParser(prog="scout-host")
    register(ap.add_subparsers(dest="cmd", required=True))
    args = ap.parse_args(["study"] + list(sys.argv[1:] if argv is None else argv))
    try:
        return args.fn(args)
    except UserError as e:
        print(f"scout-host: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
