"""Detector robustness: views found with the right pose under noise, shadow and blur.

Side by side on the same degraded images: ``robust`` (seeprobe's Geiger et al. detector),
``opencv`` (``findChessboardCornersSB`` with ``CALIB_CB_ACCURACY``) and, on the webcam set,
the classic ``findChessboardCorners`` (+ ``cornerSubPix``). A view counts as **found** only
when its pose is right: rotation within 1 deg and translation within 2 % of the reference
(the pose from the clean image for the real webcam views, the true pose for renders). A
view reported ok with a wrong pose is a **false pose** -- the failure that matters most.

Levels (grey levels on 0..255): Gaussian noise sigma 30 and 60; then a shadow (gain falling
linearly from 1.0 to 0.4 across the image along 40 deg) + Gaussian blur sigma 1.2 px + noise
sigma 90 and 120. The paper's sigma is a *variance* on [0, 1] intensities; its range
0.0003 .. 0.0015 (std 4.4 .. 9.9 grey levels) and beyond (0.005, 0.02) is swept too.

Run: ``python benchmarks/detector_robustness.py [--renders N]`` (writes
``benchmarks/results/detector_robustness.json``).
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from seeprobe.vision.boards import parse_board
from seeprobe.vision.camera_model import CameraModel
from seeprobe.vision.synthetic import PlanarLayer, RenderEffects, checkerboard_texture, render
from seeprobe.vision.target_pose import estimate_target_pose, pose_from_corners

OUT = Path(__file__).parent / "results" / "detector_robustness.json"
SHARED = Path(os.environ.get("SEEPROBE_SHARED", Path(__file__).resolve().parents[1].parent / "shared"))
WEBCAM = SHARED / "data" / "webcam-checkerboard-7x7"

LEVELS = [
    {"name": "clean", "noise": 0.0, "shadow": False},
    {"name": "paper var 0.0003", "noise": 255 * np.sqrt(0.0003), "shadow": False},
    {"name": "paper var 0.0015", "noise": 255 * np.sqrt(0.0015), "shadow": False},
    {"name": "paper var 0.005", "noise": 255 * np.sqrt(0.005), "shadow": False},
    {"name": "paper var 0.02", "noise": 255 * np.sqrt(0.02), "shadow": False},
    {"name": "noise 30", "noise": 30.0, "shadow": False},
    {"name": "noise 60", "noise": 60.0, "shadow": False},
    {"name": "shadow+blur+noise 90", "noise": 90.0, "shadow": True},
    {"name": "shadow+blur+noise 120", "noise": 120.0, "shadow": True},
]


def degrade(grey: np.ndarray, noise: float, shadow: bool, rng: np.random.Generator) -> np.ndarray:
    """The issue's degradations on a grey uint8 image."""
    x = grey.astype(np.float32)
    if shadow:
        h, w = x.shape
        yy, xx = np.mgrid[0:h, 0:w]
        a = np.radians(40.0)
        s = xx * np.cos(a) + yy * np.sin(a)
        x *= 1.0 - 0.6 * (s - s.min()) / np.ptp(s)
        x = cv2.GaussianBlur(x, (0, 0), 1.2)
    if noise > 0:
        x += rng.standard_normal(x.shape).astype(np.float32) * np.float32(noise)
    return np.clip(np.rint(x), 0, 255).astype(np.uint8)


def pose_right(p, R_ref, t_ref) -> bool:
    ang = np.degrees(np.linalg.norm(Rotation.from_matrix(p.R.T @ R_ref).as_rotvec()))
    return bool(ang < 1.0 and np.linalg.norm(p.t_mm - t_ref) < 0.02 * np.linalg.norm(t_ref))


def classic_pose(img, cam, board, prior):
    found, corners = cv2.findChessboardCorners(img, board.pattern_size,
                                               flags=cv2.CALIB_CB_ADAPTIVE_THRESH
                                               | cv2.CALIB_CB_NORMALIZE_IMAGE)
    if not found:
        return None
    corners = cv2.cornerSubPix(img, corners, (5, 5), (-1, -1),
                               (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 40, 1e-3))
    return pose_from_corners(corners.reshape(board.rows, board.cols, 2), cam, board, prior=prior,
                             detector="classic")


def webcam_set():
    board = parse_board("checkerboard:7x7:25")
    paths = sorted(WEBCAM.glob("*.jpg"))
    imgs = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in paths]
    objp = board.object_points().astype(np.float32)
    corners = [cv2.findChessboardCornersSB(g, (7, 7), flags=cv2.CALIB_CB_ACCURACY)[1] for g in imgs]
    _, K, d, _, _ = cv2.calibrateCamera([objp] * len(imgs), corners, (640, 480), None, None)
    cam = CameraModel(K, d.ravel()[:5], (640, 480))
    refs = []
    for g in imgs:
        p = estimate_target_pose(g, cam, board, detector="opencv")
        refs.append((p.R, p.t_mm))
    return board, cam, [(p.name, g, ref) for p, g, ref in zip(paths, imgs, refs, strict=True)]


def render_set(n: int, rng: np.random.Generator):
    board = parse_board("checkerboard:14x14:2")
    cam = CameraModel.from_focal(3500, (1280, 800), dist_coeffs=(-0.05, 0.1, 0, 0, 0))
    tex = checkerboard_texture(board)
    views = []
    while len(views) < n:
        tilt = rng.uniform(0, np.radians(35))
        axis = rng.normal(size=2)
        axis /= np.linalg.norm(axis)
        R = (Rotation.from_rotvec([axis[0] * tilt, axis[1] * tilt, 0])
             * Rotation.from_rotvec([0, 0, rng.uniform(-np.pi, np.pi)])).as_matrix()
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = np.array([rng.uniform(-4, 4), rng.uniform(-2, 2), rng.uniform(190, 230)]) \
            - R @ np.array([13.0, 13.0, 0])
        outer = np.array([[-2.0, -2, 0], [28, -2, 0], [28, 28, 0], [-2, 28, 0]])
        uv = cam.project(outer, T)
        if not np.all((uv > 10) & (uv < np.array(cam.image_size) - 10)):
            continue
        img = render(cam, [PlanarLayer(tex, T)], RenderEffects(supersample=3,
                     background=0.45), rng=rng)
        views.append((f"render{len(views):02d}", img, (T[:3, :3], T[:3, 3])))
    return board, cam, views


def sweep(board, cam, views, detectors, seed):
    out = []
    for li, level in enumerate(LEVELS):
        rng = np.random.default_rng([seed, li])
        counts = {d: {"found": 0, "false_pose": 0, "not_found": 0} for d in detectors}
        for _, grey, (R_ref, t_ref) in views:
            img = degrade(grey, level["noise"], level["shadow"], rng)
            for det in detectors:
                if det == "classic":
                    p = classic_pose(img, cam, board, (R_ref, t_ref))
                else:
                    p = estimate_target_pose(img, cam, board, detector=det, prior=(R_ref, t_ref))
                if p is None or not p.ok:
                    counts[det]["not_found"] += 1
                elif pose_right(p, R_ref, t_ref):
                    counts[det]["found"] += 1
                else:
                    counts[det]["false_pose"] += 1
        row = {"level": level["name"], "noise_sigma_grey": round(float(level["noise"]), 2),
               "noise_variance_01": round(float((level["noise"] / 255) ** 2), 5),
               "shadow_blur": level["shadow"], "views": len(views), **counts}
        print(json.dumps(row), flush=True)
        out.append(row)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--renders", type=int, default=8)
    ap.add_argument("--seed", type=int, default=2026)
    args = ap.parse_args()
    doc = {"benchmark": "detector_robustness",
           "rule": "found = ok and rotation within 1 deg and translation within 2 % of the "
                   "reference pose; false_pose = ok but wrong",
           "levels": [{k: (float(v) if isinstance(v, (float, np.floating)) else v)
                       for k, v in lv.items()} for lv in LEVELS]}
    if WEBCAM.is_dir():
        board, cam, views = webcam_set()
        doc["webcam"] = {"data": str(WEBCAM), "reference": "pose from the clean image "
                         "(SB ACCURACY), camera calibrated from the 19 clean views",
                         "results": sweep(board, cam, views, ("robust", "opencv", "classic"),
                                          args.seed)}
    board, cam, views = render_set(args.renders, np.random.default_rng(args.seed))
    doc["renders"] = {"setup": "14x14 x 2 mm board at 190-230 mm, 1280x800 px, f 3500 px, "
                      "tilt 0-35 deg, supersample 3; reference = true pose",
                      "results": sweep(board, cam, views, ("robust", "opencv"), args.seed)}
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(doc, indent=2) + "\n")


if __name__ == "__main__":
    main()
