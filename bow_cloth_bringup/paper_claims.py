"""The paper's observations of section IV-B (figs. 7-12), one by one, judged on a run's ``summary.json``.

Each :class:`Claim` names its figure, says what the paper observed, and :func:`judge` turns a run into a verdict
(reproduced or not, or None where the run did not get that far) with the number it rests on. The criteria are
written out here, next to the paper's words, so that a verdict can be checked by hand against the run.
"""
from __future__ import annotations

from dataclasses import dataclass

# the paper's V at its optimum and its start spike (figs. 9 and 11)
PAPER_V_OPTIMUM = 0.108  # [m^2]
PAPER_V_SPIKE = 0.3  # [m^2]
# "the robot is able to match the human speed mostly with base motion and the arms stay static" (t = 5 s)
BASE_LEADS = 0.9  # base share of the grippers' motion on a straight segment at least this
# "the arms become more engaged" in the turn: the turn's base share this much below the straight segment's
ARMS_ENGAGE = 0.05
# a spike "up to V = 0.3" against 0.108: at least twice the value the sheet settles to
SPIKE_RATIO = 2.0
# the sheet is pulled apart when a link is stretched past this (docs/reliability.md)
TORN_STRETCH = 3.0
# "zig-zags in the no-slip direction": the base reverses its driving direction at least this often
ZIGZAG_REVERSALS = 2
# "tries with its arms, then zig-zags": the arms give most of the grippers' motion (base share below a half) over
# the rotation's first seconds, before the base takes part; the whole rotation's share is said beside it
ARMS_FIRST_S = 2.0  # [s] (the verdicts of docs/results.md are the same with 1 or 3 s)


@dataclass(frozen=True)
class Claim:
    figure: str
    paper: str  # what the paper observed
    verdict: bool | None  # reproduced; None: the run did not reach that part
    measured: str  # the figure the verdict rests on


def _phases(s: dict, name: str) -> list[dict]:
    """The run's phases called ``name`` that ended before a final hold began: the one a hold cut short (the robot
    stood, its inputs untrustworthy, until the run ended) says nothing of the motion the paper describes."""
    held = s.get("held_from_s")
    return [p for p in s["phases"] if p["name"] == name and (held is None or p["end_s"] <= held)]


def _contacts(s: dict, side: str, t0: float, t1: float, joints: tuple = ()) -> list[dict]:
    """The run's joint-limit contacts of ``side`` ("left", "right"; "" both) arm overlapping [t0, t1] (sim time)."""
    return [c for c in s.get("joint_limit_contacts", []) if c["joint"].startswith(side)
            and c["to_s"] >= t0 and c["from_s"] <= t1 and (not joints or c["joint"] in joints)]


def contact_list(contacts: list[dict]) -> str:
    """Joint-limit contacts (``summary["joint_limit_contacts"]``) as "joint from-to s; ..."."""
    return "; ".join(f"{c['joint']} {c['from_s']:.1f}-{c['to_s']:.1f} s" for c in contacts)


def _contact_text(contacts: list[dict]) -> str:
    return contact_list(contacts[:4]) if contacts else "no joint at its limit"


def _share(p: dict | None) -> float | None:
    return None if p is None else p["base_share_of_gripper_motion"]


def _first_share(p: dict, seconds: float) -> float | None:
    """The base share of the grippers' motion over phase ``p``'s first ``seconds`` (whole 1-s slices of its
    ``base_arm_motion_by_second``); None where the run lacks them or nothing moved."""
    rows = [r for r in (p.get("base_arm_motion_by_second") or [])[:int(seconds)] if None not in r]
    base, total = sum(r[0] for r in rows), sum(r[0] + r[1] for r in rows)
    return base / total if rows and total > 1e-9 else None


def _fmt(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.3f}"


def _speed_text(p: dict) -> str:
    """The base's fastest driving and turning in phase ``p``: a unicycle that needs neither at its limit (1 m/s,
    1 rad/s) follows a turn of radius v / omega without sliding."""
    speed = p.get("base_speed_max")
    if not speed or speed["v_m_s"] is None:
        return ""
    return f"; the base at most {speed['v_m_s']:.2f} m/s and {speed['omega_rad_s']:.2f} rad/s there"


def _shortfall_text(phase: dict, beside: dict | None) -> str:
    """What the path asks of the arms in ``phase`` (metrics' ``base_alone_shortfall``), with ``beside``'s in
    parentheses (backing up): the grippers ride ~0.8 m ahead of the wheels' axle, and a unicycle moves a point off
    its axle in any direction, so only the wanted frame's turning against the base's is left to the arms."""
    a, b = phase.get("base_alone_shortfall"), (beside or {}).get("base_alone_shortfall")
    if a is None:
        return ""
    also = "" if b is None else f" ({100 * b:.1f} % backing up)"
    return f"; the base alone could give all but {100 * a:.1f} % of the grippers' wanted planar motion there{also}"


def _transient(s: dict, fig: str) -> Claim:
    tr = s.get("initial_transient") or {}
    peak, settled, settling = tr.get("peak_V"), tr.get("settled_V"), tr.get("settling_time_s")
    verdict = None if peak is None or not settled else peak >= SPIKE_RATIO * settled
    settle_text = "not settled before the person walks" if settling is None else f"settled in {settling:.2f} s"
    settle = (_phases(s, "settle") or [None])[0]
    step = None if settle is None else settle["tracking_error"]["position_m"]["max"]
    step_text = "" if step is None else f"; the grippers start up to {step:.3f} m from the pose the lookup asks for"
    moved = tr.get("arms_first_move_s")
    moved_text = "" if moved is None else (f"; the arms first move at {moved:.2f} s (`bow-cloth transient` "
                                           "simulates such starts on the sheet alone: the paper's ratio needs the "
                                           "grippers in the pose within ~0.1 s)")
    measured = "n/a" if peak is None else (f"peak V {peak:.3g} at {tr['peak_at_s']:.2f} s, settles to {settled:.3g} "
                                           f"(x{peak / settled:.2f}); {settle_text}{step_text}{moved_text}")
    ratio = PAPER_V_SPIKE / PAPER_V_OPTIMUM
    return Claim(fig, f"a start spike to V = {PAPER_V_SPIKE} against {PAPER_V_OPTIMUM} (x{ratio:.1f}), settling after "
                 "2 time steps", verdict, measured)


def _ended(s: dict) -> str:
    reason = s["reason"].split("; then")[0]
    return "completed" if s["completed"] else f"ended: {reason[:200]}"


def _torn(s: dict) -> bool:
    return (s["strain"].get("max_stretch") or 0.0) >= TORN_STRETCH


def _completes(s: dict, fig: str) -> Claim:
    return Claim(fig, COMPLETES, bool(s["completed"] and not _torn(s)),
                 f"{_ended(s)}; max stretch {_fmt(s['strain'].get('max_stretch'))}")


def _not_reached(s: dict) -> str:
    held = s.get("held_from_s")
    return "the run did not get there" if held is None else f"the robot held still from t = {held:.1f} s"


def _mean_V(p: dict | None) -> float | None:
    return None if p is None else p["strain"]["mean"]


COMPLETES = "the path completes with the sheet held"
STRAIGHT = "on the straight the base matches the person; the arms stay static"
TURN_ARMS = "in the turn the arms become more engaged (the base cannot slide)"
TURN_LIMIT = "in the turn the left gripper is out of position at a joint limit"
TURN_V = "V rises in the faster turn and falls back once the person slows (t = 16 s)"
FIRST_ROTATION = "in the first rotation the arms turn until a joint limit, then the base moves with the arms locked"
DRIVING = "backing up (here: driving forward), the base dominates and the arms relax"
FINAL_ROTATION = "in the final rotation the arms turn until the right shoulder's joint limit"
FAILS = "the robot ultimately fails"
ARMS_FIRST = "it tries with its arms first"
ZIGZAG = "then zig-zags in the no-slip direction"


def backwards_turn(s: dict) -> list[Claim]:
    backing = _phases(s, "back up")
    straight, after = (backing + [None, None])[:2]
    turn = (_phases(s, "turn") or [None])[0]
    b_straight, b_turn = _share(straight), _share(turn)
    claims = [_completes(s, "7a, 9"), _transient(s, "9"),
              Claim("8 (t = 5 s)", STRAIGHT, None if b_straight is None else b_straight >= BASE_LEADS,
                    _not_reached(s) if b_straight is None else f"base share {b_straight:.3f} backing up")]
    if turn is None:
        return claims + [Claim(fig, text, None, _not_reached(s))
                         for fig, text in (("8 (t = 12 s)", TURN_ARMS), ("8 (t = 12 s)", TURN_LIMIT), ("9", TURN_V))]
    left = _contacts(s, "left", turn["start_s"], turn["end_s"])
    V = [_mean_V(straight), _mean_V(turn), _mean_V(after)]
    return claims + [
        Claim("8 (t = 12 s)", TURN_ARMS,
              None if b_turn is None or b_straight is None else b_turn <= b_straight - ARMS_ENGAGE,
              f"base share {_fmt(b_turn)} in the turn against {_fmt(b_straight)} backing up" + _speed_text(turn)
              + _shortfall_text(turn, straight)),
        Claim("8 (t = 12 s)", TURN_LIMIT, bool(left), _contact_text(left)),
        Claim("9", TURN_V, None if None in V else V[0] < V[1] > V[2],
              f"V mean {' / '.join(_fmt(v) for v in V)} (back up / turn / back up)")]


def _relax_text(phase: dict) -> str:
    """How far the arms' joints were from where they started the path at the phase's start and end (metrics'
    ``arms_from_path_start_rad``): arms that relax come back towards it."""
    offsets = phase.get("arms_from_path_start_rad")
    if not offsets or None in offsets:
        return ""
    went = "towards it" if offsets[1] < offsets[0] else "further from it"
    return (f"; the arms' joints {offsets[0]:.2f} -> {offsets[1]:.2f} rad from where they started the path "
            f"({went})")


def in_line_heading(heading: float, travel: float, person_travel: float) -> float:
    """[deg, in (-180, 180]] the heading that would put a base with ``heading`` [deg], travelling along ``travel``
    [deg], in line with the person's ``person_travel`` [deg]: the person's direction for a base driving forward,
    its opposite for one backing up (travelling more than 90 deg from where it heads)."""
    backing = abs(_wrap(travel - heading)) > 90.0
    return _wrap(person_travel + 180.0 if backing else person_travel)


def _wrap(deg: float) -> float:
    w = (deg + 180.0) % 360.0 - 180.0
    return 180.0 if w == -180.0 else w


def _course_text(phase: dict) -> str:
    """The base's heading over the phase beside the heading in line with the person's travel (metrics'
    ``base_course``). A unicycle out of line cannot follow the person's sideways part: its arms must
    (docs/control.md explains the drive with this)."""
    c = phase.get("base_course")
    if not c or c.get("travel_deg") is None or c.get("person_travel_deg") is None:
        return ""
    (h0, h1) = c["heading_deg"]
    line = in_line_heading(h1, c["travel_deg"], c["person_travel_deg"])
    return (f"; the base's heading {h0:.1f} -> {h1:.1f} deg against {line:.1f} in line with the person, its "
            f"travel {c['travel_deg']:.1f} deg against the person's {c['person_travel_deg']:.1f} "
            f"(`docs/control.md`, fig. 10b)")


def forward_park(s: dict) -> list[Claim]:
    rotate = (_phases(s, "rotate") or [None])[0]
    forward = (_phases(s, "forward") or [None])[0]
    back = (_phases(s, "rotate back") or [None])[0]
    claims = [_completes(s, "7b, 11"), _transient(s, "11")]
    if rotate is None:
        claims.append(Claim("10a", FIRST_ROTATION, None, _not_reached(s)))
    else:
        at = _contacts(s, "", rotate["start_s"], rotate["end_s"])
        claims.append(Claim("10a", FIRST_ROTATION, bool(at),
                            _contact_text(at) + f"; base share {_fmt(_share(rotate))}"))
    claims.append(Claim("10b", DRIVING, None if _share(forward) is None else _share(forward) >= BASE_LEADS,
                        _not_reached(s) if forward is None else f"base share {_fmt(_share(forward))}"
                        + _shortfall_text(forward, None) + _relax_text(forward) + _course_text(forward)))
    if back is None:
        claims.append(Claim("10c", FINAL_ROTATION, None, _not_reached(s)))
    else:
        shoulder = _contacts(s, "right", back["start_s"], back["end_s"], ("right_s0", "right_s1"))
        claims.append(Claim("10c", FINAL_ROTATION, bool(shoulder), _contact_text(shoulder)))
    return claims


def rotate_in_place(s: dict) -> list[Claim]:
    rotate = (_phases(s, "rotate") or [None])[0]
    stretch = s["strain"].get("max_stretch")
    failed = not s["completed"] or _torn(s)
    if rotate is None:  # ended (or stood) before the rotation showed anything: not the paper's failure
        return [Claim("12", text, None, _not_reached(s) + (f"; {_ended(s)}" if text == FAILS else ""))
                for text in (FAILS, ARMS_FIRST, ZIGZAG)]
    reversals = rotate.get("base_reversals")
    first = _first_share(rotate, ARMS_FIRST_S)
    return [Claim("12", FAILS, failed, f"{_ended(s)}; max stretch {_fmt(stretch)}"),
            Claim("12", ARMS_FIRST, None if first is None else first < 0.5,
                  f"base share {_fmt(first)} over the rotation's first {ARMS_FIRST_S:g} s, "
                  f"{_fmt(_share(rotate))} over the whole rotation" + _shortfall_text(rotate, None)),
            Claim("12", ZIGZAG, None if reversals is None else reversals >= ZIGZAG_REVERSALS,
                  f"{'n/a' if reversals is None else reversals} reversals of the base's driving direction")]


JUDGES = {"backwards_turn": backwards_turn, "forward_park": forward_park, "rotate_in_place": rotate_in_place}


def judge(path: str, summary: dict) -> list[Claim]:
    """The paper's claims about ``path`` against one run's summary."""
    return JUDGES[path](summary)
