"""``python -m biocosim dask-sweep PLAN.json [--scheduler ADDRESS]``: the runs
``cosim sweep --dask ADDRESS`` planned, on that Dask scheduler (it starts this).
"""

import argparse
import sys


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m biocosim")
    sub = parser.add_subparsers(dest="command", required=True)
    dask = sub.add_parser("dask-sweep", help="run a sweep planned by `cosim sweep --dask` on a Dask scheduler")
    dask.add_argument("plan", help="the plan (JSON) cosim sweep wrote")
    dask.add_argument("--scheduler", help="the scheduler's address (default: the plan's)")
    args = parser.parse_args(argv)
    from .sweeps import sweep_plan

    return sweep_plan(args.plan, args.scheduler)


if __name__ == "__main__":
    sys.exit(main())
