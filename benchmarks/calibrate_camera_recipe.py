"""calibrate-camera's default corner recipe, varied on the three real checkerboard sets.

The default (:func:`seeprobe.vision.calibration.detect_board`, ``detector="opencv"``) is
findChessboardCorners + cornerSubPix with a half-window of 40 % of how far each corner's edge
lines run clear (4..11 px, :func:`~seeprobe.vision.calibration.subpix_windows`), on the image
blurred by :func:`~seeprobe.vision.calibration.subpix_blur_px` (0.1 px per px of half-window,
at least 0.7 px), 50 iterations or a 1e-3 px step. This sweep varies one thing at a time --
the pre-blur (fixed, or in proportion to the window), the window fraction, floor and cap,
the termination -- and reports the plain ``cv2.calibrateCamera`` RMS of each variant over the best
OpenCV recipe's on the same views (webcam: SB with CALIB_CB_ACCURACY; OpenCV's left*/right*:
cornerSubPix 7x7, from benchmarks/results/detector_real_like.json). On the real ChArUco
tutorial views (see charuco_refinement.py) it varies CharucoDetector's refinement termination,
and on detector_real_like's rendered 9x6 sets (known truth, ~30/21/17 px squares, cut outer
squares) the pre-blur and the window floor.

Run: ``python benchmarks/calibrate_camera_recipe.py``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2
import numpy as np

# benchmarks/ is on sys.path when a benchmark runs as a script
from charuco_refinement import CHARUCO_VIEWS, TUTORIAL_BOARD
from detector_real_like import real_sets, rendered

from seeprobe.vision.calibration import line_reach_px

REPO = Path(__file__).resolve().parents[1]


def _crit(iterations: int, eps: float) -> tuple:
    return (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, iterations, eps)


def _plain_rms(obj: list, img: list, size) -> float:
    return float(cv2.calibrateCamera(obj, img, size, None, None)[0])


def _prepared(grays, board) -> list:
    """Per image: grey, findChessboardCorners' corners and their edge reach (px)."""
    out = []
    for g in grays:
        ok, c = cv2.findChessboardCorners(g, board.pattern_size,
                                          cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
        if not ok:
            return []
        smooth = cv2.GaussianBlur(g.astype(np.float32), (0, 0), 0.7)
        reach = line_reach_px(smooth, c.reshape(board.rows, board.cols, 2).astype(np.float64))
        near = reach.min(-1).ravel()
        near[~np.isfinite(near)] = 20.0
        out.append((g.astype(np.float32), c, near))
    return out


def _corners(prepared, blur, fraction: float, cap: int, crit, floor: int = 4) -> list:
    """cornerSubPix per distinct window; ``blur(w)`` the pre-blur sigma of half-window w."""
    out = []
    for g, c, near in prepared:
        win = np.clip((fraction * near).astype(int), floor, cap)
        ref = c.astype(np.float32).reshape(-1, 1, 2).copy()
        for w in np.unique(win):
            sel = win == w
            sigma = blur(int(w))
            img = cv2.GaussianBlur(g, (0, 0), sigma) if sigma > 0 else g
            ref[sel] = cv2.cornerSubPix(img, ref[sel].copy(), (int(w), int(w)), (-1, -1), crit)
        out.append(ref)
    return out


VARIANTS = {
    "default: blur max(0.7, 0.1 w), 0.4 reach, window 4..11, 50 it / 1e-3":
        (lambda w: max(0.7, 0.1 * w), 0.4, 11, _crit(50, 1e-3)),
    "before: blur 0.7 fixed, window 2..11": (lambda w: 0.7, 0.4, 11, _crit(50, 1e-3), 2),
    "blur 0.7 fixed": (lambda w: 0.7, 0.4, 11, _crit(50, 1e-3)),
    "window floor 2": (lambda w: max(0.7, 0.1 * w), 0.4, 11, _crit(50, 1e-3), 2),
    "window floor 3": (lambda w: max(0.7, 0.1 * w), 0.4, 11, _crit(50, 1e-3), 3),
    "window floor 5": (lambda w: max(0.7, 0.1 * w), 0.4, 11, _crit(50, 1e-3), 5),
    "no blur": (lambda w: 0.0, 0.4, 11, _crit(50, 1e-3)),
    "blur 1.0 fixed": (lambda w: 1.0, 0.4, 11, _crit(50, 1e-3)),
    "blur 1.5 fixed": (lambda w: 1.5, 0.4, 11, _crit(50, 1e-3)),
    "blur max(0.6, 0.08 w)": (lambda w: max(0.6, 0.08 * w), 0.4, 11, _crit(50, 1e-3)),
    "blur max(0.6, 0.12 w)": (lambda w: max(0.6, 0.12 * w), 0.4, 11, _crit(50, 1e-3)),
    "window 0.3 reach": (lambda w: max(0.7, 0.1 * w), 0.3, 11, _crit(50, 1e-3)),
    "window 0.5 reach": (lambda w: max(0.7, 0.1 * w), 0.5, 11, _crit(50, 1e-3)),
    "window cap 16": (lambda w: max(0.7, 0.1 * w), 0.4, 16, _crit(50, 1e-3)),
    "window cap 24": (lambda w: max(0.7, 0.1 * w), 0.4, 24, _crit(50, 1e-3)),
    "termination 200 it / 1e-5": (lambda w: max(0.7, 0.1 * w), 0.4, 11, _crit(200, 1e-5)),
    "termination 50 it / 1e-2": (lambda w: max(0.7, 0.1 * w), 0.4, 11, _crit(50, 1e-2)),
}


def checkerboard_sweep() -> dict:
    best = {k: v["best_opencv_rms_px"] for k, v in json.loads(
        (REPO / "benchmarks/results/detector_real_like.json").read_text())["real"].items()}
    out = {}
    for name, (images, board) in real_sets().items():
        if not images:
            continue
        prepared = _prepared([cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in images], board)
        size = (prepared[0][0].shape[1], prepared[0][0].shape[0])
        obj = [board.object_points().astype(np.float32)] * len(prepared)
        res = {}
        for label, variant in VARIANTS.items():
            rms = _plain_rms(obj, _corners(prepared, *variant), size)
            res[label] = {"rms_px": rms, "over_best_opencv": rms / best[name]}
        out[name] = {"best_opencv_rms_px": best[name], "variants": res}
        print(name, {k: round(v["over_best_opencv"], 4) for k, v in res.items()}, flush=True)
    return out


def _finder(*variant):
    """A (gray, board) -> corners function of one variant, for the rendered sets."""
    def find(gray, board):
        prepared = _prepared([gray], board)
        return _corners(prepared, *variant)[0].reshape(-1, 2) if prepared else None
    return find


def rendered_blur() -> dict:
    """The pre-blur variants on detector_real_like's rendered 9x6 sets (known truth): a fixed
    blur that helps the real sets' RMS may spoil small squares that are already blurred."""
    keep = ("default: blur max(0.7, 0.1 w), 0.4 reach, window 4..11, 50 it / 1e-3",
            "before: blur 0.7 fixed, window 2..11", "blur 0.7 fixed", "blur 1.0 fixed",
            "blur 1.5 fixed", "window floor 2", "window floor 3", "window floor 5")
    res = rendered(argparse.Namespace(views=12), {k: _finder(*VARIANTS[k]) for k in keep})
    return {label: {k: {m: v.get(m) for m in ("found", "corner_rms_error_px",
                                              "mean_radial_px_border", "calibration_rms_px")}
                    for k, v in r.items()} for label, r in res.items()}


def charuco_termination() -> dict | None:
    images = [CHARUCO_VIEWS / f"img_{k:02d}.jpg" for k in range(4)]
    if not all(p.exists() for p in images):
        return None
    grays = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in images]
    out = {}
    for accuracy, iterations in ((0.1, 30), (0.01, 100), (0.001, 100), (0.5, 30)):
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMinAccuracy, params.cornerRefinementMaxIterations = accuracy, iterations
        det = cv2.aruco.CharucoDetector(TUTORIAL_BOARD.cv_board(), cv2.aruco.CharucoParameters(), params)
        obj, img = [], []
        for g in grays:
            c, ids, _, _ = det.detectBoard(g)
            obj.append(TUTORIAL_BOARD.object_points()[ids.ravel()].astype(np.float32))
            img.append(c.astype(np.float32))
        rms, K = cv2.calibrateCamera(obj, img, (640, 480), None, None)[:2]
        out[f"min_accuracy {accuracy} px, {iterations} it"] = {"rms_px": float(rms),
                                                              "fx": float(K[0, 0])}
    print("charuco", out, flush=True)
    return out


def main() -> None:
    doc = {"benchmark": "calibrate_camera_recipe", "checkerboard": checkerboard_sweep(),
           "charuco_termination (OpenCV defaults: 0.1 px, 30 it)": charuco_termination(),
           "rendered_pre_blur (corner error against the truth)": rendered_blur()}
    (REPO / "benchmarks/results/calibrate_camera_recipe.json").write_text(
        json.dumps(doc, indent=2) + "\n")


if __name__ == "__main__":
    main()
