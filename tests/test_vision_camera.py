"""Camera model files and board specs."""

from __future__ import annotations

import numpy as np
import pytest

from seeprobe.kinematics.se3 import trans
from seeprobe.vision.boards import CharucoSpec, CheckerboardSpec, parse_board
from seeprobe.vision.camera_model import CameraModel, load_camera, save_camera


def test_load_opencv_filestorage(nxt_data_dir):
    cam = load_camera(nxt_data_dir / "calibration.yaml")
    assert cam.fx == pytest.approx(963.91237, rel=1e-6)
    assert cam.dist_coeffs[4] == pytest.approx(-0.71019, rel=1e-4)
    assert cam.image_size is None


def test_camera_yaml_round_trip(tmp_path):
    cam = CameraModel(np.array([[1000.0, 0, 640], [0, 1001, 360], [0, 0, 1]]),
                      np.array([-0.1, 0.02, 0.001, 0, 0.003]), (1280, 720), rms_px=0.2,
                      std={"fx": 1.5})
    path = save_camera(cam, tmp_path / "CAMERA.yaml")
    back = load_camera(path)
    assert np.array_equal(back.camera_matrix, cam.camera_matrix)
    assert np.array_equal(back.dist_coeffs, cam.dist_coeffs)
    assert back.image_size == (1280, 720) and back.rms_px == 0.2 and back.std == {"fx": 1.5}


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("camera_matrix: [[1, 0, 0], [0, 1, 0]]\ndist_coeffs: [0, 0, 0, 0, 0]\n", "camera_matrix"),
        ("camera_matrix: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\n", "dist_coeffs: missing"),
        ("camera_matrix: [[1,0,0],[0,1,0],[0,0,1]]\ndist_coeffs: [0, 0]\n", "dist_coeffs"),
        ("camera_matrix: [[1,0,0],[0,1,0],[0,0,1]]\ndist_coeffs: [0,0,0,0,0]\n"
         "image_size: [10]\n", "image_size"),
        ("camera_matrix: [\n", "not valid YAML"),
    ],
)
def test_bad_camera_files_name_file_and_field(tmp_path, text, match):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=match) as info:
        load_camera(path)
    assert "bad.yaml" in str(info.value)


def test_missing_camera_file_is_value_error(tmp_path):
    with pytest.raises(ValueError, match="no such camera file"):
        load_camera(tmp_path / "nope.yaml")


def test_project_matches_pinhole_without_distortion():
    cam = CameraModel.from_focal(1000, (641, 481))
    px = cam.project(np.array([[0.0, 0, 0], [50, 0, 0]]), trans([10, -20, 500]))
    assert np.allclose(px, [[320 + 20, 240 - 40], [320 + 120, 240 - 40]])


def test_parse_board_specs():
    b = parse_board("checkerboard:14x14:2")
    assert isinstance(b, CheckerboardSpec) and (b.cols, b.rows) == (14, 14) and b.n_corners == 196
    pts = b.object_points()
    assert np.allclose(pts[15], [2.0, 2.0, 0.0])  # k = j*cols + i
    c = parse_board("charuco:7x5:30:22:DICT_4X4_50")
    assert isinstance(c, CharucoSpec) and (c.cols, c.rows) == (6, 4)
    # OpenCV's chessboard corners are ours shifted by one square.
    cv_pts = np.asarray(c.cv_board().getChessboardCorners())
    assert np.allclose(cv_pts - [30, 30, 0], c.object_points())


@pytest.mark.parametrize("spec", ["checkerboard:7x7", "checkerboard:7by7:2", "checkerboard:7x7:-1",
                                  "charuco:7x5:30:35:DICT_4X4_50", "charuco:7x5:30:22:DICT_9X9",
                                  "circles:4x11:20", ""])
def test_malformed_board_specs(spec):
    with pytest.raises(ValueError, match="board spec"):
        parse_board(spec)


def test_undistort_round_trip_where_cv2_fixed_point_fails(nxt_data_dir):
    cam = load_camera(nxt_data_dir / "calibration.yaml")  # k2 = 0.34, k3 = -0.71
    rng = np.random.default_rng(0)
    px = rng.uniform([0, 0], [1280, 720], (400, 2))
    # Keep pixels inside the fold of the model (r_d below its maximum, ~0.75).
    r_d = np.hypot((px[:, 0] - cam.cx) / cam.fx, (px[:, 1] - cam.cy) / cam.fy)
    px = px[r_d < 0.7]
    back = cam.distort_normalized(cam.undistort_points(px))
    assert np.abs(back - px).max() < 1e-6
