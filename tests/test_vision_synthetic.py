"""Synthetic camera: geometry against cv2.projectPoints, textures, effects."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from seeprobe.kinematics.se3 import make_T
from seeprobe.vision.boards import parse_board
from seeprobe.vision.camera_model import CameraModel
from seeprobe.vision.synthetic import (
    PlanarLayer,
    RenderEffects,
    Texture,
    aruco_marker_texture,
    charuco_texture,
    checkerboard_texture,
    look_at,
    render,
    synthetic_camera,
    translate,
    uniform_texture,
)

DIST = (-0.12, 0.08, 0.001, -0.0005, -0.02)


@pytest.fixture(scope="module")
def camera() -> CameraModel:
    return CameraModel.from_focal(1400, (1280, 800), dist_coeffs=DIST)


def pose_matrix(rvec, tvec) -> np.ndarray:
    """4x4 pose from an OpenCV rotation vector (rad) and a translation (mm)."""
    return make_T(cv2.Rodrigues(np.asarray(rvec, np.float64))[0], tvec)


def _subpix(img, corners):
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-4)
    return cv2.cornerSubPix(img, corners.astype(np.float32), (7, 7), (-1, -1), crit).reshape(-1, 2)


def test_checkerboard_corners_land_on_projectpoints(camera):
    board = parse_board("checkerboard:9x6:25")
    T = pose_matrix(np.deg2rad([20, -15, 5]), [-100, -60, 600])
    img = render(camera, [PlanarLayer(checkerboard_texture(board, margin_mm=25), T)],
                 RenderEffects(supersample=3))
    found, corners = cv2.findChessboardCorners(img, board.pattern_size)
    assert found
    truth = camera.project(board.object_points(), T)
    measured = _subpix(img, corners)
    if np.linalg.norm(measured[0] - truth[0]) > 5:  # OpenCV may start from the other end
        measured = measured[::-1]
    err = np.linalg.norm(measured - truth, axis=1)
    assert err.max() < 0.05, err.max()


def test_marker_corner_order_in_y_up_plane(camera):
    T_cam_map = look_at([0, 0, 700], [0, 0, 0], up=(0, 1, 0))  # map y up = image up
    tex = aruco_marker_texture("DICT_4X4_50", 7, 60.0)
    layers = [PlanarLayer(uniform_texture((300, 300), 1.0, (-150, -150)), T_cam_map),
              PlanarLayer(tex, translate(T_cam_map, [20, -10, 0]))]
    img = render(camera, layers, RenderEffects(supersample=3))
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50))
    corners, ids, _ = det.detectMarkers(img)
    assert ids is not None and ids.ravel().tolist() == [7]
    L = 30.0
    expect = np.array([[-L, L, 0], [L, L, 0], [L, -L, 0], [-L, -L, 0]]) + [20, -10, 0]
    truth = camera.project(expect, T_cam_map)
    measured = _subpix(img, corners[0].reshape(-1, 2))
    assert np.abs(measured - truth).max() < 0.3


def test_charuco_texture_detects_with_right_ids(camera):
    board = parse_board("charuco:6x5:30:22:DICT_4X4_50")
    T = pose_matrix(np.deg2rad([10, 5, 0]), [-60, -60, 600])
    img = render(camera, [PlanarLayer(charuco_texture(board), T)], RenderEffects(supersample=2))
    corners, ids, _, _ = cv2.aruco.CharucoDetector(board.cv_board()).detectBoard(img)
    assert ids is not None and len(ids) == board.n_corners
    truth = camera.project(board.object_points()[ids.ravel()], T)
    assert np.abs(_subpix(img, corners.reshape(-1, 2)) - truth).max() < 0.05


def test_noise_and_shadow_need_rng_and_are_reproducible(camera):
    layer = PlanarLayer(uniform_texture((400, 400), 0.5, (-200, -200)),
                        pose_matrix([0, 0, 0], [0, 0, 500]))
    eff = RenderEffects(noise_sigma=3.0, shadow_strength=0.3)
    with pytest.raises(ValueError, match="rng"):
        render(camera, [layer], eff)
    a = render(camera, [layer], eff, rng=np.random.default_rng(4))
    b = render(camera, [layer], eff, rng=np.random.default_rng(4))
    c = render(camera, [layer], eff, rng=np.random.default_rng(5))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    clean = render(camera, [layer], RenderEffects(quantize=False))
    noisy = render(camera, [layer], RenderEffects(noise_sigma=3.0, quantize=False),
                   rng=np.random.default_rng(1))
    assert np.std(noisy - clean) == pytest.approx(3.0, rel=0.02)


def _edge_width(img_row: np.ndarray) -> float:
    g = np.abs(np.diff(img_row.astype(float)))
    g /= g.sum()
    x = np.arange(g.size)
    mu = (g * x).sum()
    return float(np.sqrt((g * (x - mu) ** 2).sum()))


def test_depth_of_field_blur_grows_away_from_focus():
    cam = CameraModel.from_focal(1500, (400, 300))
    # A black/white edge on a plane at each distance; focus at 500 mm.
    edge = np.repeat([[0.0, 1.0]], 1000, axis=1)  # black x < 0, white x > 0, 0.1 mm texels
    tex = Texture(np.repeat(edge, 100, axis=0), 0.1, (-100, -5))
    widths = []
    for z in (500.0, 550.0, 650.0):
        T = pose_matrix([0, 0, 0], [0, 0, z])
        img = render(cam, [PlanarLayer(tex, T)],
                     RenderEffects(focus_distance_mm=500.0, aperture_mm=8.0, quantize=False))
        widths.append(_edge_width(img[150, 150:250]))
    assert widths[0] < widths[1] < widths[2]
    # Predicted blur sigma = aperture * f * |1/z - 1/zf| / 4 at 650 mm: ~1.38 px
    sigma = 8.0 * 1500 * abs(1 / 650 - 1 / 500) / 4
    assert widths[2] == pytest.approx(np.hypot(sigma, widths[0]), rel=0.15)


def test_layers_paint_back_to_front_and_behind_camera_is_skipped(camera):
    T = pose_matrix([0, 0, 0], [0, 0, 500])
    white = PlanarLayer(uniform_texture((200, 200), 1.0, (-100, -100)), T)
    black = PlanarLayer(uniform_texture((50, 50), 0.0, (-25, -25)), translate(T, [0, 0, -50]))
    behind = PlanarLayer(uniform_texture((50, 50), 0.0, (-25, -25)),
                         pose_matrix([0, 0, 0], [0, 0, -100]))
    img = render(camera, [white, black, behind], RenderEffects())
    h, w = img.shape
    assert img[h // 2, w // 2] < 30 and img[h // 2, w // 2 + 150] > 200


def test_ray_grid_is_exact(camera):
    sc = synthetic_camera(camera, 2)
    rng = np.random.default_rng(0)
    r = rng.integers(0, sc._xn.shape[0], 500)
    c = rng.integers(0, sc._xn.shape[1], 500)
    px = camera.distort_normalized(np.column_stack([sc._xn[r, c], sc._yn[r, c]]))
    expect = np.column_stack([(c + 0.5) / 2 - 0.5, (r + 0.5) / 2 - 0.5])
    assert np.abs(px - expect).max() < 1e-3


def test_axis_aligned_edges_are_not_quantised():
    cam = CameraModel.from_focal(1500, (800, 600))
    T = look_at([0, 0, 1100], [0, 0, 0])
    layers = [PlanarLayer(uniform_texture((300, 300), 1.0, (-150, -150)), T),
              PlanarLayer(uniform_texture((60, 60), 0.0, (-30, -30)), T)]
    img = render(cam, layers, RenderEffects(supersample=2, quantize=False))
    truth = cam.project(np.array([[-30.0, 0, 0]]), T)[0, 0]  # 358.59 px: between samples
    rows = img[250:350, 350:370]
    white, black = rows[:, 0].mean(), rows[:, -1].mean()
    edge = 349.5 + ((rows - black) / (white - black)).sum(axis=1).mean()
    assert edge == pytest.approx(truth, abs=0.01)
