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


@dataclass(frozen=True)
class Claim:
    figure: str
    paper: str  # what the paper observed
    verdict: bool | None  # reproduced; None: the run did not reach that part
    measured: str  # the figure the verdict rests on


# a phase whose motion is judged must have run this long before the run's final hold began (the robot stood)
MIN_MOTION = 1.0  # [s]


def _phases(s: dict, name: str) -> list[dict]:
    """The run's phases called ``name`` in which the robot moved for at least MIN_MOTION before a final hold."""
    held = s.get("held_from_s")
    return [p for p in s["phases"] if p["name"] == name and (held is None or held - p["start_s"] >= MIN_MOTION)]


def _contacts(s: dict, side: str, t0: float, t1: float, joints: tuple = ()) -> list[dict]:
    """The run's joint-limit contacts of ``side`` ("left"/"right") arm overlapping [t0, t1] (sim time)."""
    return [c for c in s.get("joint_limit_contacts", []) if c["joint"].startswith(side)
            and c["to_s"] >= t0 and c["from_s"] <= t1 and (not joints or c["joint"] in joints)]


def _contact_text(contacts: list[dict]) -> str:
    if not contacts:
        return "no joint at its limit"
    return "; ".join(f"{c['joint']} {c['from_s']:.1f}-{c['to_s']:.1f} s" for c in contacts[:4])


def _share(p: dict | None) -> float | None:
    return None if p is None else p["base_share_of_gripper_motion"]


def _fmt(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.3f}"


def _speed_text(p: dict) -> str:
    """The base's fastest driving and turning in phase ``p``: a unicycle that needs neither at its limit (1 m/s,
    1 rad/s) follows a turn of radius v / omega without sliding."""
    speed = p.get("base_speed_max")
    if not speed or speed["v_m_s"] is None:
        return ""
    return f"; the base at most {speed['v_m_s']:.2f} m/s and {speed['omega_rad_s']:.2f} rad/s there"


def _transient(s: dict, fig: str) -> Claim:
    tr = s.get("initial_transient") or {}
    peak, settled, settling = tr.get("peak_V"), tr.get("settled_V"), tr.get("settling_time_s")
    verdict = None if peak is None or not settled else peak >= SPIKE_RATIO * settled
    settle_text = "not settled before the person walks" if settling is None else f"settled in {settling:.2f} s"
    settle = (_phases(s, "settle") or [None])[0]
    step = None if settle is None else settle["tracking_error"]["position_m"]["max"]
    step_text = "" if step is None else f"; the grippers start up to {step:.3f} m from the pose the lookup asks for"
    measured = "n/a" if peak is None else (f"peak V {peak:.3g} at {tr['peak_at_s']:.2f} s, settles to {settled:.3g} "
                                           f"(x{peak / settled:.2f}); {settle_text}{step_text}")
    ratio = PAPER_V_SPIKE / PAPER_V_OPTIMUM
    return Claim(fig, f"a start spike to V = {PAPER_V_SPIKE} against {PAPER_V_OPTIMUM} (x{ratio:.1f}), settling after "
                 "2 time steps", verdict, measured)


def _completes(s: dict, fig: str) -> Claim:
    torn = (s["strain"].get("max_stretch") or 0.0) >= TORN_STRETCH
    return Claim(fig, "the path completes with the sheet held", bool(s["completed"] and not torn),
                 f"{'completed' if s['completed'] else 'ended: ' + s['reason'][:160]}; max stretch "
                 f"{s['strain'].get('max_stretch') or float('nan'):.2f}")


def backwards_turn(s: dict) -> list[Claim]:
    claims = [_completes(s, "7a, 9"), _transient(s, "9")]
    straight = (_phases(s, "back up") or [None])[0]
    turn = (_phases(s, "turn") or [None])[0]
    b_straight, b_turn = _share(straight), _share(turn)
    claims.append(Claim("8 (t = 5 s)", "on the straight the base matches the person; the arms stay static",
                        None if b_straight is None else b_straight >= BASE_LEADS,
                        "n/a" if b_straight is None else f"base share {b_straight:.3f} backing up"))
    claims.append(Claim("8 (t = 12 s)", "in the turn the arms become more engaged (the base cannot slide)",
                        None if b_turn is None or b_straight is None else b_turn <= b_straight - ARMS_ENGAGE,
                        "n/a" if b_turn is None else f"base share {b_turn:.3f} in the turn against "
                        f"{b_straight:.3f} backing up" + _speed_text(turn)))
    if turn is not None:
        left = _contacts(s, "left", turn["start_s"], turn["end_s"])
        claims.append(Claim("8 (t = 12 s)", "in the turn the left gripper is out of position at a joint limit",
                            bool(left), _contact_text(left)))
        claims.append(Claim("9", "V rises in the faster turn and falls back once the person slows (t = 16 s)",
                            None if len(_phases(s, "back up")) < 2 else
                            turn["strain"]["mean"] > straight["strain"]["mean"]
                            and _phases(s, "back up")[1]["strain"]["mean"] < turn["strain"]["mean"],
                            f"V mean {straight['strain']['mean']:.3g} / {turn['strain']['mean']:.3g} / "
                            + (f"{_phases(s, 'back up')[1]['strain']['mean']:.3g}" if len(_phases(s, 'back up')) > 1
                               else "n/a") + " (back up / turn / back up)"))
    else:
        claims.append(Claim("8 (t = 12 s)", "in the turn the left gripper is out of position at a joint limit",
                            None, _not_reached(s)))
        claims.append(Claim("9", "V rises in the faster turn and falls back once the person slows (t = 16 s)",
                            None, _not_reached(s)))
    return claims


def forward_park(s: dict) -> list[Claim]:
    claims = [_completes(s, "7b, 11"), _transient(s, "11")]
    rotate = (_phases(s, "rotate") or [None])[0]
    back = (_phases(s, "rotate back") or [None])[0]
    forward = (_phases(s, "forward") or [None])[0]
    if rotate is not None:
        at = _contacts(s, "left", rotate["start_s"], rotate["end_s"]) + \
            _contacts(s, "right", rotate["start_s"], rotate["end_s"])
        claims.append(Claim("10a", "in the first rotation the arms turn until a joint limit, then the base moves with "
                            "the arms locked", bool(at), _contact_text(at) + f"; base share {_fmt(_share(rotate))}"))
    else:
        claims.append(Claim("10a", "in the first rotation the arms turn until a joint limit, then the base moves "
                            "with the arms locked", None, _not_reached(s)))
    claims.append(Claim("10b", "backing up (here: driving forward), the base dominates and the arms relax",
                        None if _share(forward) is None else _share(forward) >= BASE_LEADS,
                        _not_reached(s) if forward is None else f"base share {_fmt(_share(forward))}"))
    if back is not None:
        shoulder = _contacts(s, "right", back["start_s"], back["end_s"], ("right_s0", "right_s1"))
        claims.append(Claim("10c", "in the final rotation the arms turn until the right shoulder's joint limit",
                            bool(shoulder), _contact_text(shoulder)))
    else:
        claims.append(Claim("10c", "in the final rotation the arms turn until the right shoulder's joint limit",
                            None, _not_reached(s)))
    return claims


def rotate_in_place(s: dict) -> list[Claim]:
    rotate = (_phases(s, "rotate") or [None])[0]
    torn = (s["strain"].get("max_stretch") or 0.0) >= TORN_STRETCH
    failed = not s["completed"] or torn
    claims = [Claim("12", "the robot ultimately fails", failed,
                    f"{'completed' if s['completed'] else s['reason'][:160]}; max stretch "
                    f"{s['strain'].get('max_stretch') or float('nan'):.2f}")]
    if rotate is None:
        return claims + [Claim("12", text, None, _not_reached(s)) for text in (ARMS_FIRST, ZIGZAG)]
    return claims + [
        Claim("12", ARMS_FIRST, None if _share(rotate) is None else _share(rotate) < 0.5,
              f"base share {_fmt(_share(rotate))} over the rotation"),
        Claim("12", ZIGZAG, rotate.get("base_reversals", 0) >= ZIGZAG_REVERSALS,
              f"{rotate.get('base_reversals', 'n/a')} reversals of the base's driving direction")]


ARMS_FIRST = "it tries with its arms first"
ZIGZAG = "then zig-zags in the no-slip direction"


def _not_reached(s: dict) -> str:
    held = s.get("held_from_s")
    return "the run did not get there" if held is None else f"the robot held still from t = {held:.1f} s"


JUDGES = {"backwards_turn": backwards_turn, "forward_park": forward_park, "rotate_in_place": rotate_in_place}


def judge(path: str, summary: dict) -> list[Claim]:
    """The paper's claims about ``path`` against one run's summary."""
    return JUDGES[path](summary)
