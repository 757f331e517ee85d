"""``bow-cloth build-lookup`` / ``ros2 run bow_cloth_planner build_lookup``: the table of eq. 4's optima.

    ros2 run bow_cloth_planner build_lookup --jobs 2            # -> results/pose_lookup.json
    ros2 run bow_cloth_planner build_lookup --update-shipped   # -> the checkout's config/pose_lookup.json
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from bow_cloth_control.resources import config_dir

DESCRIPTION = ("Build the optimal relative pose table (eq. 4) over hand separation x hand tilt, rows in parallel, "
               "resumable (partial results beside the output file).")
DEFAULT_OUT = Path("results") / "pose_lookup.json"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--out", default=None, help=f"table file (default: {DEFAULT_OUT})")
    where.add_argument("--update-shipped", action="store_true",
                       help="replace the shipped table, the checkout's config/pose_lookup.json, which the lookup "
                            "node loads by default")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="processes (default: the cores)")
    parser.add_argument("--max-evaluations", type=int, default=30,
                        help="COBYLA's V evaluations per cell (default 30)")


def output_path(args: argparse.Namespace) -> Path:
    """Where the table goes: ``--out``, the shipped file with ``--update-shipped``, else
    ``results/pose_lookup.json``."""
    if args.update_shipped:
        return config_dir() / "pose_lookup.json"
    return Path(args.out) if args.out else DEFAULT_OUT


def run(args: argparse.Namespace, prog: str = "build-lookup") -> int:
    """Build the table ``args`` ask for; 2 on bad arguments, else 0."""
    if args.jobs < 1:
        print(f"{prog}: --jobs must be >= 1", file=sys.stderr)
        return 2
    from bow_cloth_planner import optimal_pose, table  # heavy (numba, scipy): not for `--help`

    out = output_path(args)
    out.parent.mkdir(parents=True, exist_ok=True)
    table.build(str(out), settings=optimal_pose.PlannerSettings(max_evaluations=args.max_evaluations),
                jobs=args.jobs)
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="build_lookup", description=DESCRIPTION)
    add_arguments(parser)
    return run(parser.parse_args(argv), prog="build_lookup")


if __name__ == "__main__":
    sys.exit(main())
