"""Calibration on the real webcam set (../shared/data/webcam-checkerboard-7x7).

19 views of a 7x7-inner-corner checkerboard, 640x480. Side by side in one run:

- ``seeprobe``: :func:`seeprobe.api.calibrate_camera` (classic corners with
  an adaptive cornerSubPix window, ``cv2.calibrateCameraExtended``, warnings);
- ``opencv``: ``cv2.calibrateCamera`` on exactly the same corners (the agreement check);
- ``opencv-tutorial``: the OpenCV tutorial pipeline the study used (findChessboardCorners +
  cornerSubPix 11x11, calibrateCamera) — its own corners.

Reports RMS, intrinsics, k3 ± std and the warnings; also times both.
Run: ``python benchmarks/calibration_webcam.py [--data DIR]``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import cv2
import numpy as np

from seeprobe.api import calibrate_camera
from seeprobe.vision.boards import parse_board
from seeprobe.vision.calibration import detect_board

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", type=Path, default=REPO.parent / "shared/data/webcam-checkerboard-7x7")
    ap.add_argument("--out", type=Path,
                    default=REPO / "benchmarks/results/calibration_webcam.json")
    args = ap.parse_args()
    images = sorted(args.data.glob("*.jpg"))
    board = parse_board("checkerboard:7x7:25")

    t0 = time.perf_counter()
    ours = calibrate_camera(images, board.spec(), workers=1)
    t_ours = time.perf_counter() - t0

    views = [detect_board(p, board) for p in images]
    obj = [v.object_points.astype(np.float32) for v in views]
    img = [v.image_points.astype(np.float32) for v in views]
    t0 = time.perf_counter()
    rms_cv, K_cv, d_cv, _, _ = cv2.calibrateCamera(obj, img, (640, 480), None, None)
    t_cv = time.perf_counter() - t0

    # The OpenCV tutorial's pipeline (the study's Task 3 code), its own corners.
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
    objp = board.object_points().astype(np.float32)
    o2, i2 = [], []
    t0 = time.perf_counter()
    for p in images:
        g = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
        ok, c = cv2.findChessboardCorners(g, board.pattern_size, None)
        if ok:
            o2.append(objp)
            i2.append(cv2.cornerSubPix(g, c, (11, 11), (-1, -1), crit))
    rms_tut, K_tut, d_tut, _, _ = cv2.calibrateCamera(o2, i2, (640, 480), None, None)
    t_tut = time.perf_counter() - t0

    def intr(K, d):
        return {"fx": float(K[0, 0]), "fy": float(K[1, 1]), "cx": float(K[0, 2]),
                "cy": float(K[1, 2]), "dist_coeffs": [float(v) for v in np.ravel(d)[:5]]}

    doc = {
        "data": str(args.data), "images": len(images), "board": board.spec(),
        "seeprobe": {"rms_px": ours.rms_px, **intr(ours.camera.camera_matrix,
                                                   ours.camera.dist_coeffs),
                     "std": ours.std, "images_used": ours.images_used,
                     "warnings": list(ours.warnings), "time_s": t_ours},
        "opencv_same_corners": {"rms_px": float(rms_cv), **intr(K_cv, d_cv),
                                "calibrate_time_s": t_cv},
        "opencv_tutorial_pipeline": {"rms_px": float(rms_tut), **intr(K_tut, d_tut),
                                     "views": len(o2), "time_s": t_tut},
        "rms_difference_px": abs(ours.rms_px - float(rms_cv)),
        "target": "RMS within 0.02 px of cv2.calibrateCamera on the same corners; warn about "
                  "k3 (3.3 ± 1.1)",
        "k3": {"value": float(ours.camera.dist_coeffs[4]), "std": ours.std["k3"],
               "warned": any(w.startswith("k3") for w in ours.warnings)},
    }
    args.out.write_text(json.dumps(doc, indent=2) + "\n")
    print(json.dumps(doc, indent=2))


if __name__ == "__main__":
    main()
