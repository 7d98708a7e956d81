"""Camera calibration on synthetic views (known truth) and the real webcam set."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from seeprobe.vision.boards import parse_board
from seeprobe.vision.calibration import (
    BoardView,
    Rejection,
    calibrate_images,
    calibrate_views,
    detect_board,
)
from seeprobe.vision.camera_model import CameraModel
from seeprobe.vision.synthetic import (
    PlanarLayer,
    RenderEffects,
    charuco_texture,
    checkerboard_texture,
    render,
)

TRUTH = CameraModel(np.array([[820.0, 0, 331.0], [0, 818.0, 236.0], [0, 0, 1]]),
                    np.array([-0.21, 0.09, 0.0008, -0.0005, 0.0]), (640, 480))


def _views(board, texture, tilts):
    rng = np.random.default_rng(7)
    centre = board.object_points()[:, :2].mean(axis=0)
    views = []
    for k, (ax, ay, az) in enumerate(tilts):
        R = cv2.Rodrigues(np.deg2rad([ax, ay, az]))[0]
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = [rng.uniform(-15, 15), rng.uniform(-10, 10), rng.uniform(330, 420)]
        T[:3, 3] -= R @ [centre[0], centre[1], 0.0]
        img = render(TRUTH, [PlanarLayer(texture, T)], RenderEffects(noise_sigma=1.0),
                     rng=rng)
        views.append((f"view{k:02d}", img))
    return views


TILTS = [(25, 0, 0), (-25, 5, 10), (0, 30, -5), (5, -30, 20), (20, 20, 45), (-20, -20, -30),
         (30, -10, 90), (-10, 30, 0), (15, 15, 10), (-30, 0, -15)]


def test_checkerboard_calibration_recovers_the_camera():
    board = parse_board("checkerboard:9x6:20")
    found = [detect_board(img, board, name) for name, img in
             _views(board, checkerboard_texture(board), TILTS)]
    assert all(isinstance(v, BoardView) for v in found)
    result = calibrate_views(found, board=board.spec())
    K = result.camera
    assert result.rms_px < 0.1
    assert K.fx == pytest.approx(820.0, rel=5e-3) and K.fy == pytest.approx(818.0, rel=5e-3)
    assert K.cx == pytest.approx(331.0, abs=2.0) and K.cy == pytest.approx(236.0, abs=2.0)
    assert K.dist_coeffs[0] == pytest.approx(-0.21, abs=0.02)
    assert set(result.std) == {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"}
    assert not any("too alike in tilt" in w for w in result.warnings)
    # The reported standard deviations explain the actual errors.
    for key, true in (("fx", 820.0), ("fy", 818.0), ("cx", 331.0), ("cy", 236.0)):
        assert abs(getattr(K, key) - true) < 4 * result.std[key] + 1e-9, key
    # Boards kept near the image centre leave k2/k3 loose: the warning says so.
    assert any(w.startswith("k3 is poorly constrained") for w in result.warnings)
    doc = result.to_dict()
    assert doc["images_used"] == 10 and len(doc["per_view_rms_px"]) == 10


def test_charuco_calibration_and_rejections():
    board = parse_board("charuco:8x6:18:13:DICT_4X4_50")
    views = _views(board, charuco_texture(board), TILTS[:8])
    found = [detect_board(img, board, name) for name, img in views]
    found.append(detect_board(np.full((480, 640), 200, np.uint8), board, "blank.png"))
    views_ok = [v for v in found if isinstance(v, BoardView)]
    rejected = [v for v in found if isinstance(v, Rejection)]
    assert len(views_ok) == 8 and rejected[0].reason.startswith("blank")
    result = calibrate_views(views_ok, rejected=rejected)
    assert result.camera.fx == pytest.approx(820.0, rel=1e-2)
    assert result.to_dict()["images_rejected"] == [{"image": "blank.png",
                                                    "reason": "blank image (no contrast)"}]


def test_views_too_alike_in_tilt_warn():
    board = parse_board("checkerboard:9x6:20")
    flat = [(2, 1, a) for a in (0, 20, 40, 60, 80)]
    found = [detect_board(img, board, name) for name, img in
             _views(board, checkerboard_texture(board), flat)]
    result = calibrate_views(found)
    assert any("too alike in tilt" in w for w in result.warnings)
    assert any("only 5 views" in w for w in result.warnings)


def test_too_few_views_is_an_error():
    with pytest.raises(ValueError, match="at least 3 usable views"):
        calibrate_views([], rejected=[Rejection("a.png", "cannot be read as an image")])


def test_webcam_set_agrees_with_opencv_and_warns_about_k3(webcam_dir):
    board = parse_board("checkerboard:7x7:25")
    images = sorted(webcam_dir.glob("*.jpg"))
    result = calibrate_images(images, board)
    assert result.images_used == 19 and not result.images_rejected
    # The same corners through the plain OpenCV call.
    views = [detect_board(p, board) for p in images]
    rms_cv, K_cv, d_cv, _, _ = cv2.calibrateCamera(
        [v.object_points.astype(np.float32) for v in views],
        [v.image_points.astype(np.float32) for v in views], (640, 480), None, None)
    assert abs(result.rms_px - rms_cv) < 0.02
    assert result.camera.fx == pytest.approx(K_cv[0, 0], rel=1e-3)
    k3, s3 = result.camera.dist_coeffs[4], result.std["k3"]
    assert k3 == pytest.approx(3.3, abs=0.5) and s3 == pytest.approx(1.1, abs=0.3)
    assert any(w.startswith("k3 is poorly constrained") for w in result.warnings)
    assert any("principal point cx" in w for w in result.warnings)
    # Fixing k3 removes that warning.
    fixed = calibrate_images(images, board, fix_k3=True)
    assert fixed.camera.dist_coeffs[4] == 0.0
    assert not any(w.startswith("k3") for w in fixed.warnings)
