"""A hidden glove placed from the seen one (:mod:`bow_cloth_perception.pairing`), against the exact hands of a
person who turns in place or walks: the yaw rate comes from the both-seen offsets, and a fixed offset misses by the
chord the turn leaves behind."""
import math

import numpy as np
import pytest

from bow_cloth_perception.pairing import MAX_TURN, MAX_TURN_RATE, HandPair

RATE = 15.0  # [Hz] the camera's
WIDTH = 0.5  # [m] between the hands
BEHIND = 0.35  # [m] the body axis behind the hands' midpoint
NOISE = 0.005  # [m] a detection's


def hands(t: float, turn: float, walk=(0.0, 0.0), yaw0: float = 0.0):
    """(left, right) [m] at ``t`` of a person at the origin plus ``walk`` * t facing +x turned by yaw0 + turn * t
    [rad]."""
    yaw = yaw0 + turn * t
    c, s = math.cos(yaw), math.sin(yaw)
    centre = np.array([walk[0] * t, walk[1] * t, 1.0])
    out = []
    for y in (WIDTH / 2, -WIDTH / 2):  # left hand on the person's left
        local = np.array([BEHIND, y])
        out.append(centre + np.array([c * local[0] - s * local[1], s * local[0] + c * local[1], 0.0]))
    return out


def seen_for(pair: HandPair, t0: float, t1: float, turn: float, rng, walk=(0.0, 0.0), yaw0: float = 0.0) -> float:
    """Feed both hands (with detection noise) from t0 to t1 [s]; returns the last stamp."""
    t = t0
    for t in np.arange(t0, t1, 1.0 / RATE):
        left, right = hands(t, turn, walk, yaw0)
        pair.both_seen(t, left + rng.normal(0, NOISE, 3), right + rng.normal(0, NOISE, 3))
    return float(t)


@pytest.mark.parametrize("deg_s", [11.25, 22.5, -22.5])
def test_a_hidden_glove_keeps_turning_with_the_person(deg_s):
    turn = math.radians(deg_s)
    rng = np.random.default_rng(1)
    pair, fixed = HandPair(3.0, 1.0), HandPair(3.0, 0.0)
    t_last = seen_for(pair, 0.0, 2.0, turn, rng)
    seen_for(fixed, 0.0, 2.0, turn, np.random.default_rng(1))
    assert pair.rate == pytest.approx(turn, abs=math.radians(1.5))
    assert fixed.rate == 0.0
    for t in np.arange(t_last + 1 / RATE, t_last + 2.5, 1 / RATE):
        left, right = hands(t, turn)
        placed_left, placed_right = pair.place(t, None, right)
        assert np.array_equal(placed_right, right)
        # the rate's error over the hide, plus the last offset's noise
        bound = WIDTH * math.radians(1.5) * (t - t_last) + 3 * NOISE
        assert np.linalg.norm(placed_left - left) < bound
        kept_left, _ = fixed.place(t, None, right)
        chord = 2 * WIDTH * math.sin(abs(turn) * (t - t_last) / 2)  # what a fixed offset leaves behind
        assert np.linalg.norm(kept_left - left) == pytest.approx(chord, abs=3 * NOISE)
    placed_left, placed_right = pair.place(t_last + 1.0, hands(t_last + 1.0, turn)[0], None)
    assert np.linalg.norm(placed_right - hands(t_last + 1.0, turn)[1]) < WIDTH * math.radians(1.5) + 3 * NOISE


def test_a_walk_without_a_turn_keeps_the_offset():
    rng = np.random.default_rng(2)
    pair = HandPair(3.0, 1.0)
    t_last = seen_for(pair, 0.0, 2.0, 0.0, rng, walk=(-0.25, 0.1))
    assert abs(pair.rate) < math.radians(1.5)
    t = t_last + 2.0
    left, right = hands(t, 0.0, walk=(-0.25, 0.1))
    placed_left, _ = pair.place(t, None, right)
    assert np.linalg.norm(placed_left - left) < WIDTH * math.radians(1.5) * 2.0 + 3 * NOISE


def test_nothing_is_placed_outside_its_case():
    pair = HandPair(1.0, 1.0)
    left, right = hands(0.0, 0.0)
    assert pair.place(0.1, None, right) is None  # nothing recorded yet
    seen_for(pair, 0.0, 1.0, 0.0, np.random.default_rng(3))
    assert pair.place(1.2, left, right) is None and pair.place(1.2, None, None) is None  # both, or neither
    assert pair.place(1.0, None, right) is not None
    assert pair.place(2.1, None, right) is None  # the last both-seen offset is older than the timeout
    assert pair.place(0.5, None, right) is None  # before the last both-seen offset
    off = HandPair(0.0, 1.0)
    off.both_seen(0.0, left, right)
    assert off.place(1 / RATE, None, right) is None  # timeout 0: never


def test_a_short_or_thin_history_fits_no_rate():
    turn = math.radians(20.0)
    pair = HandPair(3.0, 1.0)
    for t in (0.0, 1 / RATE):
        pair.both_seen(t, *hands(t, turn))
    assert pair.rate == 0.0  # two samples
    seen_for(pair, 2 / RATE, 0.4, turn, np.random.default_rng(4))
    assert pair.rate == 0.0  # under half the window
    seen_for(pair, 0.4, 0.6, turn, np.random.default_rng(4))
    assert pair.rate == pytest.approx(turn, abs=math.radians(3.0))


def test_a_turn_through_the_offsets_half_turn_is_unwrapped():
    """The offset's heading (right - left: the person's yaw - 90 deg) crosses +-180 deg inside the window."""
    pair = HandPair(3.0, 1.0)
    seen_for(pair, 0.0, 2.0, math.radians(-22.5), np.random.default_rng(6), yaw0=math.radians(-56.25))
    assert pair.rate == pytest.approx(math.radians(-22.5), abs=math.radians(1.5))


def test_a_person_who_stops_turning_while_a_glove_is_hidden_costs_at_most_the_capped_turn():
    turn = math.radians(22.5)
    pair = HandPair(3.0, 1.0)
    t_last = seen_for(pair, 0.0, 2.0, turn, np.random.default_rng(7))
    for dt in (1.0, 2.0, 3.0):  # the person stood still from t_last on
        left, right = hands(t_last, turn)
        placed_left, _ = pair.place(t_last + dt, None, right)
        wrong = min(abs(pair.rate) * dt, MAX_TURN)  # what the model turned the hidden hand by
        assert np.linalg.norm(placed_left - left) == pytest.approx(2 * WIDTH * math.sin(wrong / 2), abs=0.02)
    assert abs(pair.rate) * 3.0 > MAX_TURN  # the cap acted on the last one


def test_a_rate_beyond_a_persons_turn_is_clipped_and_time_going_back_starts_afresh():
    pair = HandPair(3.0, 1.0)
    seen_for(pair, 0.0, 1.0, math.radians(180.0), np.random.default_rng(5))
    assert pair.rate == MAX_TURN_RATE
    seen_for(pair, 0.0, 1.0, math.radians(10.0), np.random.default_rng(5))  # the sim restarted
    assert pair.rate == pytest.approx(math.radians(10.0), abs=math.radians(1.5))
