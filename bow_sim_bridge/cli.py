"""``bow-cloth``: the project's front door.

    bow-cloth run [PATH] [--out DIR]    a simulated run that writes its plots and summary
    bow-cloth bench NAME                a benchmark; its last line is one JSON object of figures

Each subcommand imports what it needs only when it runs, so ``bow-cloth --help`` is instant.
"""
from __future__ import annotations

import argparse
import json
import os
import sys


def _prepare_environment() -> None:
    """DDS on loopback and an ament prefix, as the README exports them, for runs started any other way."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)


def _run(args: argparse.Namespace) -> int:
    from bow_sim_bridge import bringup_demo

    if args.path not in bringup_demo.PATHS:
        print(f"bow-cloth run: unknown path '{args.path}' (known: {', '.join(bringup_demo.PATHS)})", file=sys.stderr)
        return 2
    summary = bringup_demo.run(args.path, args.out or os.path.join("results", args.path),
                               real_time_factor=args.real_time_factor, domain_id=args.domain_id)
    return 0 if summary["completed"] and summary["stopped_safely"] else 1


def _bench(args: argparse.Namespace) -> int:
    from bow_sim_bridge import bench

    figures = bench.BENCHMARKS[args.name](seconds=args.seconds)
    print(json.dumps(figures, sort_keys=True))
    return 0


def parser() -> argparse.ArgumentParser:
    from bow_sim_bridge.bench import BENCHMARKS  # light: no rclpy or pybullet at import
    from bow_sim_bridge.bringup_demo import PATHS

    p = argparse.ArgumentParser(prog="bow-cloth", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser("run", help="run the fake BOW through a scripted scenario and write plots and a summary",
                         description="Bring the fake BOW up in this process, run a scenario on sim time and write "
                                     "summary.json, plots and a camera key frame to --out.")
    run.add_argument("path", nargs="?", default=next(iter(PATHS)), help=f"scenario: {', '.join(PATHS)}")
    run.add_argument("--out", help="results folder (default: results/PATH)")
    run.add_argument("--real-time-factor", type=float, default=1.0,
                     help="sim seconds per wall second (default 1)")
    run.add_argument("--domain-id", type=int, default=None,
                     help="ROS domain id (default: $ROS_DOMAIN_ID or 0)")
    run.set_defaults(func=_run)

    bench = sub.add_parser("bench", help="run a benchmark; prints its figures as JSON on the last line",
                           description="Benchmarks: " + "; ".join(f"{k}: {v.__doc__.splitlines()[0]}"
                                                                   for k, v in BENCHMARKS.items()))
    bench.add_argument("name", choices=sorted(BENCHMARKS))
    bench.add_argument("--seconds", type=float, default=4.0, help="wall time per measured case (default 4)")
    bench.set_defaults(func=_bench)
    return p


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    _prepare_environment()
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
