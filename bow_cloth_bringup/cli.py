"""``bow-cloth``: the project's front door.

    bow-cloth run [PATH] [--all] [--out DIR]   the co-transport run: plots, summary and recording
    bow-cloth results                   docs/results.md from the results of `run --all`
    bow-cloth check                     bring-up check against a running robot (fake or real)
    bow-cloth rehearse                  the robot's graph against stand-ins of the lab's hosts, on the wall clock
    bow-cloth bringup                   the robot alone through a scripted drive, turn and arm motion
    bow-cloth bench NAME                a benchmark; its last line is one JSON object of figures
    bow-cloth reach                     where both arms hold the sheet's edge; a person turning in place
    bow-cloth transient                 the start spike of figs. 9 and 11 on the sheet alone
    bow-cloth kinematic                 the controllers alone on the kinematic model, a person turning in place
    bow-cloth build-lookup              the optimal relative pose table of eq. 4
    bow-cloth plot-lookup               its pictures

Each subcommand's module is imported only when it runs (:func:`_module`), so ``bow-cloth --help`` is instant.
"""
from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import sys
from pathlib import Path

import yaml

from bow_cloth_bringup.bench import BENCHMARKS
from bow_cloth_bringup.middleware import prepare_environment
from bow_cloth_bringup.shipped import shipped_parameters
from bow_cloth_control.resources import config_dir, pose_table_path
from bow_cloth_planner import build_lookup

RUN_NODES = ("fake_bow", "hand_extraction", "ground_truth_hands", "pose_lookup", "task_controller", "wholebody_qp")


def _module(name: str):
    """A module of this package, imported when its subcommand runs: they load rclpy, pybullet and numba (~1.5 s)."""
    return importlib.import_module(f"bow_cloth_bringup.{name}")


def run_output_dir(path: str, out: str | None, every_path: bool, named) -> str:
    """The folder a run of ``path`` (a name in ``named`` or a YAML file) writes to: ``out`` itself for one run,
    ``out/<name>`` for each of ``--all``; without ``--out``, ``results/<name>`` for a named path and
    ``results/run/<file stem>`` for a YAML file, wherever it lies."""
    name = path if path in named else Path(path).stem
    if out:
        return os.path.join(out, name) if every_path else out
    return os.path.join("results", name) if path in named else os.path.join("results", "run", name)


# [s] when a run's arms first move (summary.json's initial_transient.arms_first_move_s): 17/120 s in every run
# with the camera (the first frame, exposed at 1/15 s, goes out one camera period later; hand extraction, the
# lookup and the next control tick follow; lock-stepped, so the same in each)
RUN_FIRST_MOTION = 0.1417


def _finite(text: str, zero_ok: bool) -> float:
    """A finite number > 0 (>= 0 if ``zero_ok``) from ``text``, or argparse's error."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(value) and (value >= 0 if zero_ok else value > 0)):
        raise argparse.ArgumentTypeError(f"must be {'>=' if zero_ok else '>'} 0, not {text}")
    return value


def _positive(text: str) -> float:
    """argparse type: a finite number > 0."""
    return _finite(text, zero_ok=False)


def _non_negative(text: str) -> float:
    """argparse type: a finite number >= 0."""
    return _finite(text, zero_ok=True)


def parameter_overrides(items, nodes, profile: str = "ours") -> dict:
    """``NODE.PARAM=VALUE`` items (VALUE read as YAML: 0.03, true, 'text'; a number for a float parameter also as
    Python reads it, 1e-3) as {node: {param: value}}, each naming a node of ``nodes`` and a parameter of its file in
    the controller ``profile`` with a value of that parameter's type (the node checks its range when it starts);
    raises ``ValueError`` saying which item is wrong."""
    out: dict = {}
    for item in items or ():
        target, sep, text = item.partition("=")
        node, dot, name = target.partition(".")
        if not (sep and dot and node and name):
            raise ValueError(f"--set {item!r}: expected NODE.PARAM=VALUE")
        if node not in nodes:
            raise ValueError(f"--set {item!r}: no node {node!r} (nodes: {', '.join(sorted(nodes))})")
        try:
            shipped = shipped_parameters(node, profile)
        except FileNotFoundError:
            raise ValueError(f"--set {item!r}: node {node!r} has no parameter file") from None
        if name not in shipped:
            raise ValueError(f"--set {item!r}: {name!r} is not in {node}'s parameter file")
        value = yaml.safe_load(text)
        want = type(shipped[name])
        if want is float and type(value) in (int, str):
            try:  # YAML 1.1 reads 1e-3 as text
                value = float(value)
            except ValueError:
                pass
        if type(value) is not want:
            raise ValueError(f"--set {item!r}: {node}.{name} takes a {want.__name__}, not {text!r}")
        out.setdefault(node, {})[name] = value
    return out


def _run(args: argparse.Namespace) -> int:
    cotransport, person = _module("cotransport"), importlib.import_module("bow_sim_bridge.person")
    PATH_NAMES, RunConfig, run = cotransport.PATH_NAMES, cotransport.RunConfig, cotransport.run
    PathError, load_path = person.PathError, person.load_path
    paths = list(PATH_NAMES) if args.all else [args.path]
    for p in paths:
        try:
            load_path(p)
        except PathError as err:
            print(f"bow-cloth run: {err}", file=sys.stderr)
            return 2
    try:
        overrides = parameter_overrides(args.set, RUN_NODES, args.controller)
    except ValueError as err:
        print(f"bow-cloth run: {err}", file=sys.stderr)
        return 2
    status = 0
    for p in paths:
        out = run_output_dir(p, args.out, args.all, PATH_NAMES)
        try:
            config = RunConfig(path=p, out=out, real_time_factor=args.real_time_factor, real_time=args.real_time,
                               perception=args.perception or _fault_perception(args.fault),
                               controller=args.controller, feed_forward=False if args.no_feed_forward else None,
                               predict=False if args.no_predict else None, **_layout(args),
                               realtime_priority=args.rt_priority,
                               duration=args.duration, domain_id=args.domain_id, fault=args.fault or "",
                               fault_start=args.fault_start, fault_duration=args.fault_duration,
                               overrides=overrides)
        except ValueError as err:
            print(f"bow-cloth run: {err}", file=sys.stderr)
            return 2
        summary = run(config)
        if not (summary["completed"] and summary["stopped_safely"]):
            status = 1
    return status


def _reach(args: argparse.Namespace) -> int:
    fig = _module("reach_report").report(args.out, args.write, args.step, args.grid)
    print(f"steady orbit possible: {fig['steady_orbit_possible']} "
          f"(shortfall at least {fig['orbit_shortfall_min_m']} m); "
          f"zig-zag with the edge on target up to {fig['zigzag_turn_deg_s_at_1_1']} deg/s at 1 m/s, 1 rad/s "
          f"({fig['zigzag_turn_deg_s_at_0.8_0.8']} at 0.8); the path turns at {fig['path_turn_deg_s']} deg/s")
    print(json.dumps(fig))
    return 0


def _transient(args: argparse.Namespace) -> int:
    fig = _module("transient_report").report(args.out, args.delay, args.gain)
    for name, f in fig["starts"].items():
        print(f"{name}: peak V {f['peak_V']} at {f['peak_at_s']} s (x{f['peak_over_V_star']} of V* {fig['V_star']}), "
              + ("not settled" if f["settling_time_s"] is None else f"settled in {f['settling_time_s']} s")
              + (f"; diverged: {f['diverged']}" if f["diverged"] else ""))
    print(f"the paper's x{fig['paper_ratio']}: a straight move into the pose in {fig['ramp_s_for_paper_ratio']} s "
          f"(the grippers start {fig['start_distance_m']} m from it)")
    print(json.dumps(fig))
    return 0


def _kinematic(args: argparse.Namespace) -> int:
    loop = _module("kinematic_loop")
    try:
        overrides = parameter_overrides(args.set, ("task_controller", "wholebody_qp"), args.controller)
        if args.path and args.turn is not None:
            raise ValueError("--turn is the turning person's; a --path is walked as it is")
        walk = loop.WalkingPerson.named(args.path) if args.path else None
    except ValueError as err:  # a PathError is one too
        print(f"bow-cloth kinematic: {err}", file=sys.stderr)
        return 2
    predict = False if args.no_predict else None
    if walk is not None:
        r = loop.run_loop(walk, args.controller, predict, overrides=overrides)
        print(f"{args.path}: {_loop_line(r)}")
        for ph in r.phases:
            print(f"  {ph['phase'] or '-'} {ph['t_s'][0]:g}-{ph['t_s'][1]:g} s: base yaw {ph['base_yaw_deg'][0]:g} -> "
                  f"{ph['base_yaw_deg'][1]:g} deg, travelling {_deg(ph['base_travel_deg'])}, the person "
                  f"{_deg(ph['person_travel_deg'])}; the grippers' sideways speed from the base's rotation "
                  f"{ph['sideways_from_base_rotation_m_s']:g} m/s, from the arms {ph['sideways_from_arms_m_s']:g} m/s"
                  f"; the arms {_arms(ph['arms_from_path_start_rad'])} rad from where they started the path")
        print(json.dumps({"controller": args.controller, "path": args.path, "overrides": overrides,
                          "result": r.summary()}))
        return 0
    out, turn = {}, 180.0 if args.turn is None else args.turn
    for rate in args.rate:
        r = loop.run_loop(loop.TurningPerson(math.radians(rate), math.radians(turn)), args.controller, predict,
                          overrides=overrides)
        out[f"{rate:g}"] = r.summary()
        print(f"{rate:g} deg/s: {_loop_line(r)}")
    print(json.dumps({"controller": args.controller, "turn_deg": turn, "overrides": overrides,
                      "rates_deg_s": out}))
    return 0


def _layout(args) -> dict:
    """How a run lays its nodes out, as :class:`RunConfig` fields: every node its own process as asked, else on
    the wall clock (as on the robot); unless asked, a fault that kills a node runs that node as a process of its
    own beside the rest in one process; else one process."""
    processes = args.processes if args.processes is not None else bool(args.real_time)
    spec = _module("faults").FAULTS.get(args.fault) if args.fault else None
    kills = spec is not None and spec.needs_own_process and args.processes is None and not processes
    return {"processes": processes, "own_process": (spec.node,) if kills else ()}


def _fault_perception(fault: str | None) -> str:
    """The hands' source of a run: the fault suite's for ``fault`` (an unknown one is refused later), else the
    camera."""
    spec = _module("faults").FAULTS.get(fault) if fault else None
    return spec.perception if spec is not None else "camera"


def _loop_line(r) -> str:
    """One kinematic loop's outcome in words."""
    s = r.summary()
    ended = ("followed to the end" if r.stopped_at is None else
             f"{'stops' if r.give_up else 'would stop (no give-up latch)'} at t = {r.stopped_at:g} s")
    limits = ", ".join(f"{j} {t:g} s" for j, t in s["first_at_limit_s"].items()) or "none"
    return (f"{ended}, the person's net turn {s['turned_deg']:g} deg; largest error "
            f"{s['position_error_max_m']:g} m / {s['orientation_error_max_deg']:g} deg; base to person at least "
            f"{s['person_clearance_min_m']:g} m, its arms {s['person_arm_clearance_min_m']:g} m"
            f"{' (overlapping them)' if min(r.person_clearance_min, r.person_arm_clearance_min) < 0 else ''}; "
            f"joints at a limit: {limits}")


def _arms(span) -> str:
    """A phase's [start, end] distances of the arms' joints from the path's start, or '-'."""
    return "-" if span is None else f"{span[0]:g} -> {span[1]:g}"


def _deg(x) -> str:
    """A direction [deg] from the loop's figures, or '-' where there was none."""
    return "-" if x is None else f"{x:g} deg"


def _faults(args: argparse.Namespace) -> int:
    FAULTS, run_suite = _module("faults").FAULTS, _module("fault_suite").run_suite
    if args.list:
        for f in FAULTS.values():
            print(f"{f.name:24s} {f.kind:8s} {f.description}")
        return 0
    unknown = [n for n in args.only or () if n not in FAULTS]
    if unknown:
        print(f"bow-cloth faults: unknown fault(s) {unknown}", file=sys.stderr)
        return 2
    rows = run_suite(args.out, str(_docs_page("reliability.md")) if args.update_docs else args.doc, args.only,
                     quiet=True)
    return 0 if all(r["safe_in_time"] and not r["limits_crossed"] and not r["crashed"] for r in rows) else 1


def _bringup(args: argparse.Namespace) -> int:
    summary = _module("bringup_demo").run("bringup", args.out, real_time_factor=args.real_time_factor,
                                          domain_id=args.domain_id)
    return 0 if summary["completed"] and summary["stopped_safely"] else 1


def _results(args: argparse.Namespace) -> int:
    results_doc = _module("results_doc")
    if args.run:
        results_doc.run_all(args.results)
    print(results_doc.write_results(args.results, _docs_page("results.md") if args.update_docs else args.out))
    return 0


def _docs_page(name: str) -> Path:
    """A generated page of the checkout's ``docs/`` (the commands write there only when asked to)."""
    return config_dir().parent / "docs" / name


def _check(args: argparse.Namespace) -> int:
    return 0 if _module("bringup_check").check(timeout=args.timeout, domain_id=args.domain_id) else 1


def _rehearse(args: argparse.Namespace) -> int:
    rehearsal = _module("rehearsal")
    summary = rehearsal.rehearse(rehearsal.RehearsalConfig(out=args.out, duration=args.duration, kill=args.kill,
                                                           domain_id=args.domain_id, realtime=args.realtime))
    print(json.dumps(summary, sort_keys=True))
    zeroed = [summary[k] for k in ("arm_zero_after_kill_s", "base_zero_after_kill_s")]
    ok = (summary["control_deadline_misses"] == 0 and not summary["nodes_died"] and summary["arm_commands_nonzero"] > 0
          and (not args.kill or all(z is not None and z <= rehearsal.ZERO_WITHIN for z in zeroed)))
    return 0 if ok else 1


def _bench(args: argparse.Namespace) -> int:
    kwargs = {} if args.seconds is None else {"seconds": args.seconds}
    figures = _module("bench").load(args.name)(**kwargs)
    print(json.dumps(figures, sort_keys=True))
    return 0


def _build_lookup(args: argparse.Namespace) -> int:
    return build_lookup.run(args)


def _plot_lookup(args: argparse.Namespace) -> int:
    pictures, table = (importlib.import_module(f"bow_cloth_planner.{m}") for m in ("pictures", "table"))
    out = args.out
    os.makedirs(out, exist_ok=True)
    loaded = table.PoseTable.load(args.table or pose_table_path())
    print(pictures.plot_grid(loaded, os.path.join(out, "V_over_grid.png")))
    for w, a in (args.cell or [(0.4, 0.0)]):
        print(pictures.plot_cell(loaded, w, a, os.path.join(out, f"optimum_w{w:.2f}_tilt{a:+g}.png")))
    return 0


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="bow-cloth", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser("run", help="the co-transport run: the whole graph carries the sheet with the person",
                         description="Bring up fake BOW, hand extraction, pose lookup, task controller and whole-body "
                                     "QP, let the simulated person walk PATH and write summary.json, strain.png, "
                                     "paths.png, key frames and recording.mcap to --out.")
    run.add_argument("path", nargs="?", default="backwards_turn",
                     help="backwards_turn (default), forward_park, rotate_in_place (the paper's), "
                          "backwards_turn_tight, rotate_in_place_fast (harder) or a path .yaml file")
    run.add_argument("--all", action="store_true", help="run the three paper paths into --out/<path>")
    run.add_argument("--out", help="results folder (default: results/PATH)")
    run.add_argument("--processes", action=argparse.BooleanOptionalAction, default=None,
                     help="start every node as its own process, as `ros2 run` does (default: with --real-time, "
                          "as on the robot; a --fault that kills a node runs that node as its own process beside "
                          "the others in one; else one process)")
    run.add_argument("--perception", choices=("camera", "ground_truth"), default=None,
                     help="hands from the camera or the person's true hands (default: the camera; with --fault, "
                          "the fault suite's choice for that fault)")
    run.add_argument("--controller", choices=("ours", "paper"), default="ours",
                     help="the controllers' profile: ours (default: config/*.yaml) or paper (eqs. 5-11 as "
                     "written: no feed-forward, give-up latch, arm-effort weight, posture target, line-of-sight "
                     "or person rows, predictive layer, and eq. 7 an equality; config/paper/)")
    run.add_argument("--no-feed-forward", action="store_true", help="eq. 5 without feed-forward (the rest ours)")
    run.add_argument("--no-predict", action="store_true", help="without the predictive layer: the base moves by "
                     "the whole-body QP's reactive law alone (the rest ours)")
    run.add_argument("--duration", type=float, default=None, help="sim seconds of the path to run (default: all)")
    run.add_argument("--set", action="append", metavar="NODE.PARAM=VALUE",
                     help="a node's parameter for this run, on top of the profile's files (repeatable), e.g. "
                     "wholebody_qp.person_keep_out=1.1")
    pace = run.add_mutually_exclusive_group()
    pace.add_argument("--real-time-factor", type=_positive, default=None,
                      help="sim seconds per wall second at most (default: as fast as the graph allows; either way "
                           "the simulation waits for the controllers' commands)")
    pace.add_argument("--real-time", action="store_true",
                      help="on the wall clock, as against the robot: the fake BOW stamps wall-clock time and "
                           "publishes no /clock, every node runs with use_sim_time:=false; the 100 Hz loops' "
                           "deadline misses go to summary.json; as processes unless --no-processes (one "
                           "process's single executor cannot hold the 100 Hz on 2 cores)")
    run.add_argument("--rt-priority", action=argparse.BooleanOptionalAction, default=True,
                     help="with --real-time as processes: the fake BOW's threads at SCHED_FIFO priority 10 once "
                          "the clock runs, the task controller's at 11, the QP's at 12, the fake BOW's camera "
                          "renderer at 5, as on a robot computer, if allowed (default on)")
    run.add_argument("--domain-id", type=int, default=None, help="ROS domain id (default: $ROS_DOMAIN_ID or 0)")
    run.add_argument("--fault", default=None, help="inject a fault (see `bow-cloth faults --list`)")
    run.add_argument("--fault-start", type=float, default=2.0, help="path time the fault begins (default 2 s)")
    run.add_argument("--fault-duration", type=float, default=1.0, help="how long it acts (default 1 s)")
    run.set_defaults(func=_run)

    faults = sub.add_parser("faults", help="the fault-injection suite: each fault in a short run; docs/reliability.md",
                            description="Run every fault (or --only NAME ...) and write the table.")
    faults.add_argument("--list", action="store_true", help="list the faults and exit")
    faults.add_argument("--only", nargs="+", default=None, help="these faults only")
    faults.add_argument("--out", default="results/faults", help="the runs' folders (default results/faults)")
    where = faults.add_mutually_exclusive_group()
    where.add_argument("--doc", default="results/reliability.md", help="the table (default results/reliability.md)")
    where.add_argument("--update-docs", action="store_true", help="write the table to the checkout's "
                       "docs/reliability.md instead")
    faults.set_defaults(func=_faults)

    bringup = sub.add_parser("bringup", help="the fake BOW alone through a scripted drive, turn and arm motion",
                             description="The bring-up scenario: summary.json, bringup.png, camera.png.")
    bringup.add_argument("--out", default="results/bringup")
    bringup.add_argument("--real-time-factor", type=float, default=1.0)
    bringup.add_argument("--domain-id", type=int, default=None)
    bringup.set_defaults(func=_bringup)

    results = sub.add_parser("results", help="the results page from the runs of `run --all` (or --run)",
                             description="Compare the three runs in RESULTS with the paper, figure by figure.")
    results.add_argument("--results", default="results", help="folder holding <path>/summary.json (default results)")
    where = results.add_mutually_exclusive_group()
    where.add_argument("--out", default="results/results.md", help="the page (default results/results.md; its "
                       "pictures go to a results/ folder beside it)")
    where.add_argument("--update-docs", action="store_true", help="write the checkout's docs/results.md instead")
    results.add_argument("--run", action="store_true", help="make the runs first (the three paths with our "
                         "controller, without feed-forward and with the paper's controller; three comparisons of the "
                         "backwards turn; ~35 min)")
    results.set_defaults(func=_results)

    check = sub.add_parser("check", help="bring-up check of a running robot: topics, rates, joints, camera, clock",
                           description="Listen to a running robot (fake BOW or real) and print a pass/fail list.")
    check.add_argument("--timeout", type=float, default=5.0, help="seconds to listen (default 5)")
    check.add_argument("--domain-id", type=int, default=None)
    check.set_defaults(func=_check)

    rehearse = sub.add_parser("rehearse", help="the robot's graph against stand-ins of the lab's hosts, on the wall "
                              "clock", description="Every node of the physical BOW's graph (bridge and controllers) "
                              "in its own process against stand-ins of the lab's Robot Raconteur hosts; then one "
                              "stand-in is killed. Exit 0 with no deadline miss and every command zero within "
                              "0.2 s of the kill. docs/real_robot.md.")
    rehearse.add_argument("--duration", type=_positive, default=60.0, help="seconds of tracking (default 60)")
    rehearse.add_argument("--kill", default="arms", choices=["arms", "peripherals", "kinect", ""],
                          help="the stand-in killed at the end (default arms; '' none)")
    rehearse.add_argument("--realtime", action=argparse.BooleanOptionalAction, default=True,
                          help="the arms bridge and commanded odometry at SCHED_FIFO priority 10, the task "
                          "controller at 11, the QP at 12, as on a robot computer (default on; without the "
                          "permission, off, and the summary says so)")
    rehearse.add_argument("--out", default="results/rehearsal")
    rehearse.add_argument("--domain-id", type=int, default=None)
    rehearse.set_defaults(func=_rehearse)

    bench = sub.add_parser("bench", help="run a benchmark; prints its figures as JSON on the last line",
                           description="Benchmarks: " + "; ".join(f"{k}: {v[2]}" for k, v in BENCHMARKS.items()))
    bench.add_argument("name", choices=sorted(BENCHMARKS))
    bench.add_argument("--seconds", type=float, default=None,
                       help="wall time per measured case (default 4); soak: sim time (default 1800); "
                       "killed-reader: wall time counted after each kill (default 1.5)")
    bench.set_defaults(func=_bench)

    reach = sub.add_parser("reach", help="where both arms hold the sheet's edge; what a person turning in place "
                           "allows; the boxes the predictive layer plans in",
                           description="Map the edge poses both grippers can hold (inverse kinematics on the URDF, "
                           "the QP's joint margin and clearances), draw OUT/reach.png, print the steady-orbit "
                           "shortfall and the zig-zag estimate (last line JSON); --write stores the boxes the "
                           "predictive layer plans in. Takes minutes.")
    reach.add_argument("--out", default="results/reach",
                       help="folder of reach.png (default results/reach; the docs' picture: docs/results)")
    reach.add_argument("--grid", default="", metavar="FILE", help="also save the grid there (.npz)")
    reach.add_argument("--write", default="", metavar="FILE",
                       help="write the boxes there (the shipped ones: config/edge_reach.json)")
    reach.add_argument("--step", type=_positive, default=0.05, help="grid step [m] (default 0.05)")
    reach.set_defaults(func=_reach)

    transient = sub.add_parser("transient", help="the start spike of figs. 9 and 11 on the sheet alone",
                               description="Simulate the authors' sheet, the person's hands still, while the "
                               "grippers move from the flat sheet's edge (a run's start) into the table's optimum: "
                               "a run's timing (the arms from --delay, eq. 5 at K_t), faster and slower ones; draw "
                               "OUT/start_transient.png and print each peak of V (last line JSON).")
    transient.add_argument("--out", default="results/transient",
                           help="folder of start_transient.png (default results/transient; the docs' picture: "
                           "docs/results)")
    transient.add_argument("--delay", type=_non_negative, default=RUN_FIRST_MOTION,
                           help=f"[s] when the arms first move in a run (default {RUN_FIRST_MOTION:g}, measured)")
    transient.add_argument("--gain", type=_positive, default=None,
                           help="[1/s] K_t of the move (default: the shipped task controller's)")
    transient.set_defaults(func=_transient)

    kinematic = sub.add_parser("kinematic", help="the controllers alone on the kinematic model, a person turning in "
                               "place", description="The two controller nodes' arithmetic with their shipped "
                               "parameters (the pose table, feed-forward, the plan, the task law, the whole-body "
                               "QP, the give-up rule) closed on integrated joints and an exact unicycle, from a "
                               "run's start, the person's true hands turning on the spot: no sheet, camera, "
                               "latency or ROS; a second or a few a run. Per rate: where the give-up rule stops "
                               "the robot, which joints met a limit and how close its base and arms came to the person "
                               "(last line JSON). With --path, the person walks one of the fake BOW's paths "
                               "instead, and each of its phases says how the base turned and travelled and where "
                               "the grippers' sideways motion came from.")
    person = kinematic.add_mutually_exclusive_group()
    person.add_argument("--rate", type=_positive, nargs="+", default=[11.25], metavar="DEG_S",
                        help="[deg/s] the person's turn rates (default 11.25, the paper's)")
    person.add_argument("--path", default=None, metavar="NAME_OR_FILE",
                        help="the person walks this path (a shipped name or a YAML file) instead of turning")
    kinematic.add_argument("--turn", type=_positive, default=None, metavar="DEG",
                           help="[deg] how far the person turns (default 180)")
    kinematic.add_argument("--controller", choices=("ours", "paper"), default="ours",
                           help="the controller profile (default ours)")
    kinematic.add_argument("--no-predict", action="store_true", help="the predictive layer off")
    kinematic.add_argument("--set", action="append", metavar="NODE.PARAM=VALUE",
                           help="a task_controller or wholebody_qp parameter on top of the profile's (repeatable)")
    kinematic.set_defaults(func=_kinematic)

    lookup = sub.add_parser("build-lookup", help="optimise eq. 4 over the grid of human configurations",
                            description=build_lookup.DESCRIPTION)
    build_lookup.add_arguments(lookup)
    lookup.set_defaults(func=_build_lookup)

    plot = sub.add_parser("plot-lookup", help="pictures of the pose table: V over the grid, optimal sheets",
                          description="Write V_over_grid.png and, per --cell, the optimal sheet coloured by node cost.")
    plot.add_argument("--table", default=None, help="table file (default: the shipped one)")
    plot.add_argument("--cell", nargs=2, type=float, action="append", metavar=("W_H", "TILT_DEG"),
                      help="a configuration to draw (repeatable; default 0.4 0)")
    plot.add_argument("--out", default="results/lookup", help="folder (default results/lookup)")
    plot.set_defaults(func=_plot_lookup)
    return p


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    prepare_environment()  # before any ROS context: runs started any other way than the README's
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
