"""The Kinect's depth registered to its colour camera, against the stand-in scene's exact geometry."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from bow_robot_bridge.kinect_standin import PlaneScene
from bow_robot_bridge.registration import (
    ColorUndistortion,
    KinectCalibration,
    Registration,
    nominal_calibration,
    output_camera,
)


def _truth(scene: PlaneScene, out) -> np.ndarray:
    """The plane's z at every pixel centre of the output camera (an ideal pinhole), exactly."""
    w, h = out.size
    u, v = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    K = out.K
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1)
    return scene.depth_along(rays.reshape(-1, 3)).reshape(h, w)


@pytest.mark.parametrize("decimation, crop", [(1, None), (4, None), (3, (40, 30, 400, 260))])
def test_registered_depth_is_the_planes_depth_in_the_colour_camera(decimation, crop):
    calib = nominal_calibration()
    scene = PlaneScene(calib, distance=1.5)
    out = output_camera(calib, decimation, crop)
    depth = Registration(calib, out)(scene.depth_mm(np.random.default_rng(0)) / 1000.0)
    truth = _truth(scene, out)
    valid = np.isfinite(depth)
    err = np.abs(depth[valid] - truth[valid])
    near = np.abs(truth[valid] - 1.5) < 0.1
    assert err[near].max() < 0.002  # 2 mm at 1.5 m (measured 1.2 mm; 1 mm of it the depth's own step)
    # the plane runs from 1.3 to 2.3 m: farther, and where a pixel's ray leaves the depth image's interpolable
    # middle (one pixel from its border), up to 3.7 mm
    assert np.percentile(err, 99.9) < 0.002 and err.max() < 0.005
    # the depth camera sees the middle of the colour image: there, no holes once decimated; at full 1080p there
    # are (365 / 1060)^2 = 0.12 depth rays per pixel
    h, w = depth.shape
    middle = valid[h // 3: 2 * h // 3, w // 3: 2 * w // 3]
    assert middle.mean() > (0.95 if decimation > 1 else 0.10)


def test_a_wrong_extrinsic_direction_is_seen():
    # the same registration with t negated (colour -> depth taken for depth -> colour) misses by centimetres
    calib = nominal_calibration()
    scene = PlaneScene(calib, distance=1.5)
    out = output_camera(calib, 4)
    flipped = KinectCalibration(calib.color, calib.depth, calib.R.T, -calib.t)
    depth = Registration(flipped, out)(scene.depth_mm() / 1000.0)
    valid = np.isfinite(depth)
    assert np.abs(depth[valid] - _truth(scene, out)[valid]).max() > 0.01


def test_the_colour_image_is_undistorted_into_the_published_camera():
    # the disc's centre, seen in the raw (distorted) image, lands where the ideal output camera projects it
    calib = nominal_calibration()
    scene = PlaneScene(calib)
    out = output_camera(calib, 4)
    img = ColorUndistortion(calib.color, out)(scene.color_bgra())
    disc = np.all(img[:, :, :3] == np.array(scene.disc_rgb[::-1]), axis=2)
    v, u = np.nonzero(disc)
    c = scene.disc_center
    expected = out.K[:2, :2] @ (c[:2] / c[2]) + out.K[:2, 2]
    # the disc is a tilted circle: its image centroid is off its centre's image by < 1 px at this size
    assert np.hypot(u.mean() - expected[0], v.mean() - expected[1]) < 1.0


def test_calibration_files_round_trip(tmp_path):
    calib = nominal_calibration()
    calib.save(tmp_path)
    text = (tmp_path / "calib_pose.yaml").read_text()
    assert text.startswith("%YAML") and "!!opencv-matrix" in text  # OpenCV FileStorage, as iai_kinect2's
    back = KinectCalibration.load(tmp_path)
    for a, b in ((back.color.K, calib.color.K), (back.depth.dist, calib.depth.dist), (back.R, calib.R),
                 (back.t, calib.t)):
        np.testing.assert_allclose(a, b)
    assert back.depth_shift_mm == 0.0
    shifted = KinectCalibration(calib.color, calib.depth, calib.R, calib.t, depth_shift_mm=-18.5)
    shifted.save(tmp_path / "shifted")
    assert KinectCalibration.load(tmp_path / "shifted").depth_shift_mm == -18.5
    (tmp_path / "calib_ir.yaml").unlink()  # the depth (IR) camera's intrinsics, as kinect2_calibration names them
    with pytest.raises(ValueError, match="calib_ir.yaml"):
        KinectCalibration.load(tmp_path)
    fs = cv2.FileStorage(str(tmp_path / "calib_pose.yaml"), cv2.FILE_STORAGE_WRITE)
    fs.write("rotation", 2.0 * np.eye(3))
    fs.write("translation", np.zeros((3, 1)))
    fs.release()
    calib.save(tmp_path / "again")
    (tmp_path / "again" / "calib_pose.yaml").write_text((tmp_path / "calib_pose.yaml").read_text())
    with pytest.raises(ValueError, match="not a rotation"):
        KinectCalibration.load(tmp_path / "again")

