"""Glove segmentation and sphere-fitted hand centres against exact synthetic ground truth."""
import numpy as np
import pytest
from synthetic import GREEN, PURPLE, K, frame

from bow_cloth_perception.hands import DetectorParams, detect_hands, fit_sphere

R = 0.045


@pytest.mark.parametrize("z", [0.6, 1.0, 1.5, 2.5])
def test_centres_at_working_distances(z):
    left, right = np.array([0.15, 0.1, z]), np.array([-0.2, 0.05, z + 0.1])
    rgb, depth = frame([(left, R, GREEN), (right, R, PURPLE)])
    obs_l, obs_r = detect_hands(rgb, depth, K)
    assert obs_l.valid and obs_r.valid, (obs_l.reason, obs_r.reason)
    assert np.linalg.norm(obs_l.position - left) < 2e-3
    assert np.linalg.norm(obs_r.position - right) < 2e-3
    # not the visible surface: that would be about one radius nearer
    assert obs_l.position[2] > depth[depth < 2.9].min() + 0.8 * R
    assert 0.5 < obs_l.confidence <= 1.0


def test_a_bigger_thing_of_the_gloves_colour_is_passed_over():
    """A green box nearer than the person (the forward park's workstation is green too): the largest green
    blob is not the glove; the glove is found all the same, and alone the box is rejected with a reason."""
    left, right = np.array([0.15, 0.05, 1.8]), np.array([-0.2, 0.05, 1.8])
    box = (np.array([-0.1, 0.25, 0.9]), 0.12, GREEN)  # a big green ball, 25x the glove's image area
    rgb, depth = frame([box, (left, R, GREEN), (right, R, PURPLE)])
    obs_l, obs_r = detect_hands(rgb, depth, K)
    assert obs_l.valid and obs_r.valid, (obs_l.reason, obs_r.reason)
    assert np.linalg.norm(obs_l.position - left) < 3e-3
    alone, _ = detect_hands(*frame([box, (right, R, PURPLE)]), K)
    assert not alone.valid and "too big for a glove" in alone.reason


def test_half_hidden_glove():
    centre = np.array([0.1, 0.0, 1.0])
    v_centre = K[1, 1] * centre[1] / centre[2] + K[1, 2]
    rgb, depth = frame([(centre, R, GREEN), (np.array([-0.2, 0.0, 1.0]), R, PURPLE)],
                       occluder=(v_centre, 0.95, (240, 220, 150)))  # the sheet covers the lower half
    obs, _ = detect_hands(rgb, depth, K)
    assert obs.valid, obs.reason
    assert np.linalg.norm(obs.position - centre) < 4e-3
    full, _ = detect_hands(*frame([(centre, R, GREEN)]), K)
    assert obs.confidence < 0.7 * full.confidence  # it knows it saw less


def test_hands_crossed_do_not_swap():
    left, right = np.array([-0.25, 0.0, 1.0]), np.array([0.25, 0.0, 1.0])  # left glove on the image's left
    obs_l, obs_r = detect_hands(*frame([(left, R, GREEN), (right, R, PURPLE)]), K)
    assert obs_l.position[0] < 0 < obs_r.position[0]


def test_missing_glove_and_bad_depth():
    c = np.array([0.1, 0.0, 1.0])
    rgb, depth = frame([(c, R, GREEN)])
    obs_l, obs_r = detect_hands(rgb, depth, K)
    assert obs_l.valid and not obs_r.valid and "right glove not seen" in obs_r.reason and obs_r.position is None
    no_depth = depth.copy()
    no_depth[depth < 2.0] = np.nan
    obs, _ = detect_hands(rgb, no_depth, K)
    assert not obs.valid and "no valid depth" in obs.reason
    far_rgb, far_depth = frame([(np.array([0.0, 0.0, 5.0]), 0.2, GREEN)], background=8.0)
    obs, _ = detect_hands(far_rgb, far_depth, K)
    assert not obs.valid and "too far" in obs.reason
    tiny, tiny_depth = frame([(np.array([0.0, 0.0, 1.5]), 0.004, GREEN)])
    obs, _ = detect_hands(tiny, tiny_depth, K)
    assert not obs.valid and ("too small" in obs.reason or "not seen" in obs.reason)


def test_inconsistent_inputs_raise():
    rgb, depth = frame([])
    with pytest.raises(ValueError, match="sizes differ"):
        detect_hands(rgb, depth[:-1], K)
    with pytest.raises(ValueError, match="uint8"):
        detect_hands(rgb.astype(np.float32), depth, K)


def test_sphere_fit_exact_on_a_cap():
    rng = np.random.default_rng(4)
    c = np.array([0.3, -0.1, 1.2])
    directions = rng.normal(size=(200, 3))
    directions[:, 2] = -np.abs(directions[:, 2])  # the half facing the camera
    pts = c + R * directions / np.linalg.norm(directions, axis=1, keepdims=True)
    centre, rms = fit_sphere(pts, R)
    assert np.linalg.norm(centre - c) < 1e-9 and rms < 1e-9


def test_hue_wrap_thresholds():
    from bow_cloth_perception.hands import GloveColour
    red = GloveColour("left", (170, 120, 40), (8, 255, 255))  # wraps through 0
    c = np.array([0.0, 0.0, 1.0])
    obs, _ = detect_hands(*frame([(c, R, (220, 20, 20))]), K, DetectorParams(left=red))
    assert obs.valid and np.linalg.norm(obs.position - c) < 2e-3
