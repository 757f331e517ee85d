"""``bow-cloth results``: docs/results.md, the paper's section IV-B compared with our runs, figure by figure.

Reads ``<results>/<path>/summary.json`` (from ``bow-cloth run --all``) and, when present, the comparison runs of
:data:`COMPARISONS` (``<results>/<path>_paper``: the paper's controller as written, judged claim by claim by
:mod:`bow_cloth_bringup.paper_claims` beside ours; ``<results>/backwards_turn_no_ff``: eq. 5 without feed-forward;
...); copies each run's plots to ``docs/results/`` and writes the page. ``--run`` makes all of them first.
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

from bow_cloth_bringup import paper_claims as pc
from bow_cloth_bringup.cotransport import KEYFRAMES, PATH_NAMES, RunConfig, run
from bow_cloth_bringup.paper_claims import PAPER_V_OPTIMUM, PAPER_V_SPIKE, contact_list, judge
from bow_cloth_control.resources import pose_table_path
from bow_cloth_planner.table import PoseTable

SENSITIVITY_GAINS = (1.5, 6.0)  # [1/s] K_t at half and twice the shipped 3 /s
PREDICT_PATHS = PATH_NAMES + ("backwards_turn_tight", "rotate_in_place_fast")  # the paper's and two harder ones
_PAPER_SIGHT = {"wholebody_qp": {"sight_clearance": 0.10}}  # ours' line-of-sight rows, on the paper's controller
COMPARISONS = {"backwards_turn_no_ff": dict(path="backwards_turn", feed_forward=False),
               "forward_park_no_ff": dict(path="forward_park", feed_forward=False),
               "rotate_in_place_no_ff": dict(path="rotate_in_place", feed_forward=False),
               "backwards_turn_gt": dict(path="backwards_turn", perception="ground_truth"),
               "backwards_turn_gt_no_ff": dict(path="backwards_turn", perception="ground_truth", feed_forward=False),
               "backwards_turn_no_sight": dict(path="backwards_turn", overrides={
                   "wholebody_qp": {"sight_clearance": 0.0, "head_tracking": False}}),
               # the paper's controller as written (config/paper/), on each path
               **{f"{p}_paper": dict(path=p, controller="paper") for p in PATH_NAMES},
               # how much the paper's results depend on K_t, which it does not give (ours: 3 /s)
               **{f"backwards_turn_paper_kt{k:g}": dict(path="backwards_turn", controller="paper", overrides={
                   "task_controller": {f"gain_{e}": k for e in ("orientation", "position", "width")}})
                  for k in SENSITIVITY_GAINS},
               # the smallest change found to let it complete the forward park: the line-of-sight rows
               "forward_park_paper_sight": dict(path="forward_park", controller="paper",
                                                overrides=_PAPER_SIGHT),
               # the predictive layer on and off, the control alone (ground-truth hands), on the paper's paths and
               # the harder ones (backwards_turn_gt is the first row's "on")
               **{f"{p}_gt": dict(path=p, perception="ground_truth") for p in PREDICT_PATHS if p != "backwards_turn"},
               **{f"{p}_gt_no_predict": dict(path=p, perception="ground_truth", predict=False) for p in PREDICT_PATHS}}
# the profiles' differences changed singly (or ours' arm terms together, then all three that bear on the arms), on
# the path of a claim one profile misses: which of them decides it.
# name -> (path, profile changed, the change (words), the claims it is judged on, the run)
_EFFORT = 0.04  # ours' lambda_3, as in config/wholebody_qp.yaml (a test holds them equal)
_PLAN_WEIGHT = 0.1  # ours' weight_base_plan, as in config/wholebody_qp.yaml (a test holds them equal)
_NO_ARM_TERMS = {"wholebody_qp": {"weight_arm_effort": 0.0, "posture_gain": 0.0}}
ABLATIONS = {
    "backwards_turn_paper_effort": (
        "backwards_turn", "paper", f"+ ours' arm-effort weight (lambda_3 = {_EFFORT:g})", (pc.STRAIGHT, pc.TURN_ARMS),
        dict(path="backwards_turn", controller="paper", overrides={"wholebody_qp": {"weight_arm_effort": _EFFORT}})),
    "backwards_turn_paper_sight": (
        "backwards_turn", "paper", "+ ours' line-of-sight rows", (pc.STRAIGHT, pc.TURN_ARMS),
        dict(path="backwards_turn", controller="paper", overrides=_PAPER_SIGHT)),
    "backwards_turn_paper_ff": (
        "backwards_turn", "paper", "+ ours' feed-forward", (pc.STRAIGHT, pc.TURN_ARMS),
        dict(path="backwards_turn", controller="paper", feed_forward=True)),
    "backwards_turn_paper_predict": (
        "backwards_turn", "paper", "+ ours' predictive layer (the plan, and the QP following it)",
        (pc.TURN_ARMS, pc.TURN_LIMIT),
        dict(path="backwards_turn", controller="paper", predict=True,
             overrides={"wholebody_qp": {"weight_base_plan": _PLAN_WEIGHT}})),
    "backwards_turn_no_predict": (
        "backwards_turn", "ours", "without the predictive layer", (pc.TURN_ARMS, pc.TURN_LIMIT),
        dict(path="backwards_turn", predict=False)),
    "forward_park_no_predict": (
        "forward_park", "ours", "without the predictive layer", (pc.DRIVING, pc.FINAL_ROTATION),
        dict(path="forward_park", predict=False)),
    "forward_park_no_arm_terms": (
        "forward_park", "ours", "without the arm-effort weight and the carry posture", (pc.DRIVING, pc.FINAL_ROTATION),
        dict(path="forward_park", overrides=_NO_ARM_TERMS)),
    "forward_park_no_predict_no_arm_terms": (
        "forward_park", "ours", "without all three", (pc.DRIVING, pc.FINAL_ROTATION),
        dict(path="forward_park", predict=False, overrides=_NO_ARM_TERMS)),
}
COMPARISONS.update({name: a[-1] for name, a in ABLATIONS.items()})
PAPER = {  # what section IV-B reports, for the table
    "backwards_turn": "completes; initial spike to V = 0.3 vs optimum 0.108; arms engage in the turn (t = 12 s), "
                      "base leads in the straight parts (t = 5 s, 18 s); left gripper out of position at a joint limit",
    "forward_park": "completes; the same initial spike; arms rotate until a joint limit, then the base with the arms "
                    "locked; final rotation by the arms until the right shoulder's limit",
    "rotate_in_place": "the robot tries with its arms, then zig-zags in the no-slip direction, and ultimately fails",
}


def run_all(results: str | Path) -> None:
    results = Path(results)
    for p in PATH_NAMES:  # as the main job runs: as fast as the graph allows, the sim waiting for the controllers
        run(RunConfig(path=p, out=str(results / p)))
    for name, kw in COMPARISONS.items():
        run(RunConfig(out=str(results / name), **kw))


def _paper_grip_optimum() -> float | None:
    """V* [m^2] of the shipped table at the paper's grip (w_H 0.4 m, alpha 0)."""
    try:
        return float(PoseTable.load(pose_table_path()).optimum_V(0.4, 0.0))
    except (OSError, ValueError, KeyError):
        return None


def _load(results: Path, name: str, controller: str | None = None):
    """A run's summary, or None; with ``controller``, None also when the run used another controller profile
    (``bow-cloth run --all --controller paper`` writes to the same folders as ours)."""
    f = results / name / "summary.json"
    s = json.loads(f.read_text()) if f.exists() else None
    if s is not None and controller is not None and s.get("controller", "ours") != controller:
        print(f"bow-cloth results: {f} is a run of the {s['controller']!r} controller, not {controller!r}: left out")
        return None
    return s


def _clip(text: str, n: int) -> str:
    """``text`` cut at a word's end to at most ``n`` characters, an ellipsis included."""
    return text if len(text) <= n else text[:n - 1].rsplit(" ", 1)[0] + " …"


def _g(x, fmt="{:.3g}"):
    return "n/a" if x is None else fmt.format(x)


def _findings(runs: dict) -> list[str]:
    """The paper's claims, one by one, against the numbers of our runs."""
    out = ["## The paper's claims against ours", ""]
    bt = runs.get("backwards_turn")
    if bt:
        settle = bt["phases"][0]["strain"]
        first = next((p for p in bt["phases"] if p["name"] != "settle"), None)
        if first and first["strain"]["max"] is not None and settle["max"] is not None:
            out.append(f"- **Initial transient** (figs. 9, 11: V spikes to {PAPER_V_SPIKE} against the optimum "
                       f"{PAPER_V_OPTIMUM}, settling in 2 time steps): ours peaks at V = {settle['max']:.3g} while "
                       f"the sheet settles from its flat start (mean {settle['mean']:.3g}), and at "
                       f"V = {first['strain']['max']:.3g} (V/V* {first['strain']['ratio_to_optimum_max']:.2f}) when "
                       f"the person steps off at 0.25 m/s. The sheet alone (`bow-cloth transient`, "
                       f"`docs/sheet_and_person.md`) gives the same peak for grippers that start moving when this "
                       f"run's did; the paper's ratio needs them in the optimal pose within ~0.1 s of the start.")
        straight = [p for p in bt["phases"] if p["name"] == "back up" and p["base_share_of_gripper_motion"]]
        turn = [p for p in bt["phases"] if p["name"] == "turn" and p["base_share_of_gripper_motion"]]
        if straight and turn:
            shares = ", ".join("%.2f" % p["base_share_of_gripper_motion"] for p in straight)
            out.append(f"- **Base leads straight, arms engage in the turn** (fig. 8): the base's share of the "
                       f"grippers' motion is {shares} in the straight segments and "
                       f"{turn[0]['base_share_of_gripper_motion']:.2f} in the turn.")
        out.append(f"- **Backwards turn completes**: {'yes' if bt['completed'] else 'no'} ({bt['reason']}).")
    fp = runs.get("forward_park")
    if fp:
        out.append(f"- **Forward park completes**: {'yes' if fp['completed'] else 'no'} ({fp['reason']}); lowest "
                   f"joint-limit margin {fp['joint_limit_margin_min_rad']:.2f} rad (the paper: the arms rotate "
                   f"until a joint limit, then the base).")
    rip = runs.get("rotate_in_place")
    if rip:
        out.append(f"- **Rotate in place, where the paper's robot ultimately fails**: ours "
                   f"{'stopped' if not rip['completed'] else 'completed'}: {rip['reason']}.")
    out.append("")
    return out


def _phase_table(s: dict) -> list[str]:
    lines = ["| phase | from [s] | to [s] | V mean | V* mean | V/V* mean | V/V* max | tracking err mean [m] | "
             "base share of gripper motion |", "|---|---|---|---|---|---|---|---|---|"]
    for ph in s["phases"]:
        st = ph["strain"]
        lines.append(f"| {ph['name']} | {ph['start_s']:.1f} | {ph['end_s']:.1f} | {_g(st['mean'])} | "
                     f"{_g(st['optimum_mean'])} | {_g(st['ratio_to_optimum_mean'])} | "
                     f"{_g(st['ratio_to_optimum_max'])} | {_g(ph['tracking_error']['position_m']['mean'])} | "
                     f"{_g(ph['base_share_of_gripper_motion'])} |")
    return lines


def _paper_profile_pictures(results: Path, pictures: Path, p: str, s: dict) -> list[str]:
    """The paper profile's run of ``p``: its phases, V over time and key frames, copied beside ours."""
    name = f"{p}_paper"
    lines = [f"The `paper` profile's run ({s['reason']}):", ""] + _phase_table(s) + [""]
    if (results / name / "strain.png").exists():
        shutil.copy(results / name / "strain.png", pictures / f"{name}_strain.png")
        lines += [f"![strain, paper profile]({pictures.name}/{name}_strain.png)", ""]
    return lines + _keyframes(results, pictures, name, ", paper profile")


def _keyframes(results: Path, pictures: Path, name: str, label: str = "") -> list[str]:
    """Copy run ``name``'s key frames beside the page (its earlier ones removed: not this run's); their lines."""
    for old in pictures.glob(f"{name}_keyframe_*.png"):
        old.unlink()
    lines = []
    for f in sorted((results / name).glob("keyframe_*.png")):
        shutil.copy(f, pictures / f"{name}_{f.name}")
        lines += [f"![{f.stem}{label}]({pictures.name}/{name}_{f.name})", ""]
    return lines


def _verdict(c) -> str:
    word = {True: "reproduced", False: "**not reproduced**", None: "not reached"}[c.verdict]
    return f"{word}: {c.measured}"


def _claims_section(results: Path, pictures: Path, runs: dict) -> list[str]:
    """Every observation the paper makes, with its figure, against the paper's controller (``--controller paper``)
    and ours, one line each."""
    out = ["## The paper's controller beside ours, claim by claim", "",
           "`paper`: eqs. 5-11 as written (`bow-cloth run --controller paper`: no feed-forward, give-up latch, "
           "arm-effort weight, posture target, line-of-sight or person rows, predictive layer, and eq. 7 an "
           "equality; `docs/control.md`). `ours`: the default "
           "profile. Both on the authors' sheet with camera perception; the criteria are in "
           "`bow_cloth_bringup/paper_claims.py`.", "",
           "What a path asks of the arms (figs. 8 and 12): the share of the wanted grippers' planar motion (from the "
           "person's true hands through the table) that the base by itself could not give from where it was (the "
           "least-squares unicycle input v, omega for both grippers' velocities; `metrics.base_alone`). The "
           "grippers ride ~0.8 m ahead of the wheels' axle, and a unicycle moves a point off its axle in any "
           "direction: that the base cannot slide leaves the arms only the frame's turning against the base's.", ""]
    for p in PATH_NAMES:
        ours, paper = runs.get(p), _load(results, f"{p}_paper", "paper")
        columns = [("`paper` profile", "`paper`", paper), ("ours", "ours", ours)]
        sight = _load(results, f"{p}_paper_sight", "paper")
        if sight is not None:  # the paper's controller where it is stopped early, made to get further
            columns.insert(1, ("`paper` + line-of-sight rows", "`paper` + sight rows", sight))
        out += [f"### {p}", "", "| fig. | the paper | " + " | ".join(c[0] for c in columns) + " |",
                "|---|---|" + "---|" * len(columns)]
        if ours is None and paper is None:
            out += ["| | not run |" + " |" * len(columns), ""]
            continue
        judged = [{(c.figure, c.paper): c for c in judge(p, s)} if s is not None else {} for _, _, s in columns]
        for key in dict.fromkeys(k for j in judged for k in j):  # every claim once, in the judge's order
            cells = [_verdict(j[key]) if key in j else "not run" for j in judged]
            out.append(f"| {key[0]} | {key[1]} | " + " | ".join(cells) + " |")
        out.append("")
        for _, label, s in columns:
            if s is not None and s.get("joint_limit_contacts") is not None:
                contacts = s["joint_limit_contacts"]
                listed = contact_list(contacts[:12])
                out.append(f"Joint-limit contacts, {label}: {listed or 'none'}"
                           f"{' (and more)' if len(contacts) > 12 else ''}.")
        out.append("")
        if paper is not None:
            out += _paper_profile_pictures(results, pictures, p, paper)
    out += ["The paper gives no gains; both profiles use K_t = 3 /s (`docs/control.md`). The `paper` profile's "
            "backwards turn at half and twice that:", "",
            "| K_t [1/s] | completed | V/V* mean | V/V* max | tracking err mean [m] | base share turn / backing up | "
            "joint-limit contacts |", "|---|---|---|---|---|---|---|"]
    for k, s in [(3.0, _load(results, "backwards_turn_paper"))] + \
            [(k, _load(results, f"backwards_turn_paper_kt{k:g}")) for k in SENSITIVITY_GAINS]:
        if s is None:
            out.append(f"| {k:g} | not run | | | | | |")
            continue
        shares = [next((_g(p["base_share_of_gripper_motion"]) for p in s["phases"] if p["name"] == name), "n/a")
                  for name in ("turn", "back up")]
        contacts = s.get("joint_limit_contacts")
        out.append(f"| {k:g} | {s['completed']} | {_g(s['strain']['ratio_to_optimum_mean'])} | "
                   f"{_g(s['strain']['ratio_to_optimum_max'])} | {_g(s['tracking_error']['position_m']['mean'])} | "
                   f"{' / '.join(shares)} | {'n/a' if contacts is None else len(contacts)} |")
    out.append("")
    sight = _load(results, "forward_park_paper_sight")
    if sight is not None:
        out += [f"The forward park with the `paper` profile plus the line-of-sight rows (`sight_clearance` 0.10 m, "
                f"the smallest change found): {'completed' if sight['completed'] else 'not completed'} "
                f"({sight['reason']}); its claims are the middle column of the forward park's table.", ""]
    return out


def _ablations_section(results: Path, runs: dict) -> list[str]:
    """Each run of :data:`ABLATIONS` judged again on its claims, beside the unchanged profile's verdict."""
    out = ["## Which difference decides a claim", "",
           "Each run changes one of the differences between the profiles (or ours' arm-effort weight and carry "
           "posture together, and last all three of ours that bear on the arms), on the path of a claim one profile "
           "misses, and judges that claim and its neighbour again. A verdict that differs from the unchanged "
           "profile's names what decides the claim: added to the `paper` profile, what it lacks; taken from ours, "
           "what ours reproduces it by, or what keeps ours from it.", "",
           "Gloves seen: the share of camera frames in which hand extraction found each glove (left / right), "
           "unchanged and with the change; the task controller holds while it has no fresh desired frame.", "",
           "| path | profile | the change | fig. | the paper | unchanged | with the change | gloves seen |",
           "|---|---|---|---|---|---|---|---|"]
    for name, (path, profile, change, claims, _) in ABLATIONS.items():
        base = runs.get(path) if profile == "ours" else _load(results, f"{path}_paper", "paper")
        changed = _load(results, name, profile)
        judged = [{c.paper: c for c in judge(path, s)} if s is not None else {} for s in (base, changed)]
        seen = " → ".join(_gloves_seen(s) for s in (base, changed))
        for text in claims:
            cells = [_verdict(j[text]) if text in j else "not run" for j in judged]
            figure = next((j[text].figure for j in judged if text in j), "")
            out.append(f"| {path} | `{profile}` | {change} | {figure} | {text} | {cells[0]} | {cells[1]} | {seen} |")
    out.append("")
    return out


def _gloves_seen(s: dict | None) -> str:
    """Hand extraction's detection rates, "left / right", of a run ("n/a" without camera perception)."""
    values = ((s or {}).get("node_status", {}).get("hand_extraction: hand extraction") or {}).get("values", {})
    rates = [values.get(f"detection_rate_{side}") for side in ("left", "right")]
    return "n/a" if None in rates else " / ".join(_g(float(r), "{:.2f}") for r in rates)


def write_results(results: str | Path = "results", out: str | Path = "docs/results.md") -> str:
    results, out = Path(results), Path(out)
    pictures = out.parent / "results"
    pictures.mkdir(parents=True, exist_ok=True)
    runs = {p: _load(results, p, "ours") for p in PATH_NAMES}
    missing = [p for p, s in runs.items() if s is None]
    if len(missing) == len(runs):
        raise SystemExit(f"bow-cloth results: no summaries under {results}/ (run `bow-cloth run --all` first)")
    lines = ["# Results: the paper's section IV-B, reproduced",
             "",
             "Generated by `bow-cloth results --update-docs` from the runs in `results/` (`--run` makes them first: "
             "the "
             "three paths with our controller, without feed-forward and with the paper's controller as written; the "
             "backwards turn with ground-truth perception, with and without feed-forward, and without the "
             "line-of-sight rows; the forward park with the paper's controller plus the line-of-sight rows; one "
             "or more of the profiles' differences changed, for the claims a profile misses). "
             "Do not edit by hand. Every figure below "
             "comes from the run's own MCAP recording.",
             "",
             "V is eq. 3 over the authors' sheet (31 x 31 nodes, kLST 0.1, kDP 0.1, 5 iterations at 1/120 s, "
             "every node linked to its 2-neighbourhood: `docs/sheet_and_person.md`), so it is on the paper's scale. "
             "**V / V\\*** is the strain against the lookup's optimum for the person's true configuration at that "
             "instant.",
             ""]
    v_grip = _paper_grip_optimum()
    if v_grip is not None:
        lines += [f"V at the optimum for the paper's grip (hands 0.4 m apart, level), from the shipped table: "
                  f"**{v_grip:.3g}** m^2 against the paper's {PAPER_V_OPTIMUM} (x{v_grip / PAPER_V_OPTIMUM:.2f}).", ""]
    if missing:
        lines += [f"Missing runs: {', '.join(missing)}.", ""]
    lines += ["## Overview", "",
              "| path | completed | stopped safely | sim time [s] | RTF | V/V* mean | V/V* max | max stretch | "
              "tracking err mean [m] | hand err RMS [mm] | base share | joint margin min [rad] | QP failures |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for p, s in runs.items():
        if s is None:
            continue
        st, te = s["strain"], s["tracking_error"]["position_m"]
        lines.append(f"| {p} | {s['completed']} | {s['stopped_safely']} | {s['sim_time_s']:.1f} | "
                     f"{s['real_time_factor']:.2f} | {_g(st['ratio_to_optimum_mean'])} | "
                     f"{_g(st['ratio_to_optimum_max'])} | {_g(st['max_stretch'])} | {_g(te['mean'])} | "
                     f"{_g(s['hand_error_m_rms'] and s['hand_error_m_rms'] * 1e3)} | "
                     f"{_g(s['base_share_of_gripper_motion'])} | {_g(s['joint_limit_margin_min_rad'])} | "
                     f"{s['qp_failures']} |")
    lines.append("")
    for p, s in runs.items():
        if s is None:
            continue
        for name in ("strain.png", "paths.png"):
            if (results / p / name).exists():
                shutil.copy(results / p / name, pictures / f"{p}_{name}")
        lines += [f"## {p}", "", f"**Paper:** {PAPER[p]}.", "", f"**Ours:** {s['reason']}.", ""]
        if s.get("task_controller_stopped"):
            ts = s["task_controller_stopped"]
            lines += [f"The task controller stopped the robot at t = {ts['t_s']:.1f} s: {ts['why']}", ""]
        lines += _phase_table(s)
        fig = {"backwards_turn": ("7a", "9", "8"), "forward_park": ("7b", "11", "10"),
               "rotate_in_place": ("-", "-", "12")}[p]
        lines += ["", f"V over time (as the paper's fig. {fig[1]}) and the paths from above (fig. {fig[0]}):", "",
                  f"![strain]({pictures.name}/{p}_strain.png)", "", f"![paths]({pictures.name}/{p}_paths.png)", ""]
        frames = _keyframes(results, pictures, p)
        if frames:
            lines += [f"Key frames at the paper's times (fig. {fig[2]}), path time "
                      f"{', '.join(f'{t:g}' for t in KEYFRAMES[p])} s:", ""] + frames
        lat = s.get("latency_s", {})
        lines += [f"Latency image -> desired frame {_g(lat.get('image_to_desired_frame_median'))} s median, image -> "
                  f"base command {_g(lat.get('image_to_base_command_median'))} s median "
                  f"(p95 {_g(lat.get('image_to_base_command_p95'))} s).", ""]
    lines += _claims_section(results, pictures, runs)
    lines += _ablations_section(results, runs)
    lines += _findings(runs)
    base = runs.get("backwards_turn")
    noff, gt = _load(results, "backwards_turn_no_ff"), _load(results, "backwards_turn_gt")
    gt_noff = _load(results, "backwards_turn_gt_no_ff")
    lines += ["## Eq. 5 as written against eq. 5 with feed-forward, on each path", "",
              "| path | controller | completed | V/V* mean | V/V* max | max stretch | tracking err mean [m] | "
              "run ended |",
              "|---|---|---|---|---|---|---|---|"]
    for p in PATH_NAMES:
        pair = (("eq. 5 with feed-forward (ours)", runs.get(p)), ("eq. 5 alone", _load(results, f"{p}_no_ff")))
        lines += [_outcome_row(p, label, s) for label, s in pair]
    lines.append("")
    lines += ["## Beyond the paper: feed-forward of the person's velocity", "",
              "The paper names prediction as the next step. Our task controller adds the desired frame's velocity, "
              "estimated from its stamped samples, to eq. 5 (`feed_forward`, default on). With camera perception "
              "a run may end early on a perception dropout, so the ground-truth rows compare the control alone.", ""]
    rows = [("camera, with feed-forward (default)", base), ("camera, eq. 5 alone (--no-feed-forward)", noff),
            ("ground-truth hands, with feed-forward", gt), ("ground-truth hands, eq. 5 alone", gt_noff)]
    lines += ["| backwards turn | completed | V/V* mean | V/V* max | tracking err mean [m] | tracking err max [m] |",
              "|---|---|---|---|---|---|"]
    for label, s in rows:
        if s is None:
            lines.append(f"| {label} | not run | | | | |")
            continue
        te = s["tracking_error"]["position_m"]
        lines.append(f"| {label} | {s['completed']} | {_g(s['strain']['ratio_to_optimum_mean'])} | "
                     f"{_g(s['strain']['ratio_to_optimum_max'])} | {_g(te['mean'])} | {_g(te['max'])} |")
    lines.append("")
    no_sight = _load(results, "backwards_turn_no_sight")
    lines += ["## Beyond the paper: keeping the gloves in view", "",
              "The robot follows the gloves its head camera sees, so its own arms must not hide them. The whole-body "
              "QP keeps the upper arms and forearms 0.10 m clear of the camera's sight lines to the hands (four rows "
              "in eq. 11's form) and turns the head towards the hands; the carry posture has the elbows out and low "
              "(`docs/control.md`).", "",
              "| backwards turn, camera | completed | sim time [s] | V/V* mean | tracking err mean [m] | "
              "hand err RMS [mm] | glove detection left / right |", "|---|---|---|---|---|---|---|"]
    for label, s in (("line of sight + head tracking (default)", base),
                     ("without (sight_clearance 0, head_tracking false; the same carry posture)", no_sight)):
        if s is None:
            lines.append(f"| {label} | not run | | | | | |")
            continue
        he = s["node_status"].get("hand_extraction: hand extraction", {}).get("values", {})
        lines.append(f"| {label} | {s['completed']} | {s['sim_time_s']:.1f} | "
                     f"{_g(s['strain']['ratio_to_optimum_mean'])} | {_g(s['tracking_error']['position_m']['mean'])} | "
                     f"{_g(s['hand_error_m_rms'] and s['hand_error_m_rms'] * 1e3)} | "
                     f"{he.get('detection_rate_left', 'n/a')} / {he.get('detection_rate_right', 'n/a')} |")
    lines.append("")
    lines += _prediction_section(results)
    out.write_text("\n".join(lines) + "\n")
    return str(out)


def _prediction_section(results: Path) -> list:
    lines = ["## Beyond the paper: the predictive layer, on the paper's paths and two harder ones", "",
             "The task controller plans the base over 2 s from the person's predicted twist and the arms' reach "
             "(`predict`, default on; `bow-cloth run --no-predict` turns it off) and the QP follows the plan "
             "(`docs/control.md`, \"The predictive layer\"). Ground-truth hands, so that the rows compare the control "
             "alone. `backwards_turn_tight`: the corner a 90-deg arc of radius 0.5 m at 0.3 m/s; "
             "`rotate_in_place_fast`: 180 deg at 22.5 deg/s.", "",
             "| path | prediction | completed | V/V* mean | V/V* max | max stretch | tracking err mean [m] | "
             "run ended |", "|---|---|---|---|---|---|---|---|"]
    for p in PREDICT_PATHS:
        lines += [_outcome_row(p, label, _load(results, name))
                  for label, name in (("on", f"{p}_gt"), ("off", f"{p}_gt_no_predict"))]
    return lines + [""]


def _outcome_row(path: str, label: str, s: dict | None) -> str:
    """| path | label | completed | V/V* mean | V/V* max | max stretch | tracking err mean | how it ended |"""
    if s is None:
        return f"| {path} | {label} | not run | | | | | |"
    st = s["strain"]
    return (f"| {path} | {label} | {s['completed']} | {_g(st['ratio_to_optimum_mean'])} | "
            f"{_g(st['ratio_to_optimum_max'])} | {_g(st['max_stretch'])} | "
            f"{_g(s['tracking_error']['position_m']['mean'])} | {_clip(s['reason'], 100)} |")
