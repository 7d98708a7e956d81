"""Detector speed on 1920x1200 images: robust vs findChessboardCornersSB, side by side.

Each repetition times, on the same image and interleaved (so machine load hits all alike):
``robust`` (seeprobe's Geiger et al. detector, corners only), ``robust+pose`` (the whole
``estimate_target_pose``), ``SB`` (``findChessboardCornersSB`` without flags, the issue's
yardstick: robust <= 2x) and ``SB(ACCURACY)``. Medians over views x repetitions.

Run: ``python benchmarks/detector_speed.py [--views N] [--repeats N]`` (writes
``benchmarks/results/detector_speed.json``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from seeprobe.vision.boards import parse_board
from seeprobe.vision.camera_model import CameraModel
from seeprobe.vision.cbdetect import detect_checkerboard
from seeprobe.vision.synthetic import PlanarLayer, RenderEffects, checkerboard_texture, render
from seeprobe.vision.target_pose import estimate_target_pose

OUT = Path(__file__).parent / "results" / "detector_speed.json"
BOARD = parse_board("checkerboard:14x14:2")
CAM = CameraModel.from_focal(5500, (1920, 1200), dist_coeffs=(-0.05, 0.1, 0, 0, 0))


def views(n: int, rng: np.random.Generator):
    tex = checkerboard_texture(BOARD)
    out = []
    while len(out) < n:
        R = (Rotation.from_rotvec([*rng.uniform(-0.3, 0.3, 2), 0])
             * Rotation.from_rotvec([0, 0, rng.uniform(-np.pi, np.pi)])).as_matrix()
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = np.array([*rng.uniform(-2, 2, 2), 200.0]) - R @ np.array([13.0, 13.0, 0])
        img = render(CAM, [PlanarLayer(tex, T)], RenderEffects(noise_sigma=2.0, supersample=2),
                     rng=rng)
        out.append(img)
    return out


def timed(fn):
    t0 = time.perf_counter()
    ok = fn()
    return time.perf_counter() - t0, bool(ok)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--views", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=2026)
    args = ap.parse_args()
    imgs = views(args.views, np.random.default_rng(args.seed))
    methods = {
        "robust": lambda im: detect_checkerboard(im, BOARD.pattern_size).ok,
        "robust+pose": lambda im: estimate_target_pose(im, CAM, BOARD).ok,
        "SB": lambda im: cv2.findChessboardCornersSB(im, BOARD.pattern_size)[0],
        "SB(ACCURACY)": lambda im: cv2.findChessboardCornersSB(
            im, BOARD.pattern_size, flags=cv2.CALIB_CB_ACCURACY)[0],
    }
    times = {k: [] for k in methods}
    found = {k: 0 for k in methods}
    for im in imgs:
        methods["robust"](im)  # warm-up (kernel construction, caches)
        for _ in range(args.repeats):
            for name, fn in methods.items():
                dt, ok = timed(lambda fn=fn, im=im: fn(im))
                times[name].append(dt)
                found[name] += ok
    med = {k: float(np.median(v)) for k, v in times.items()}
    doc = {
        "benchmark": "detector_speed",
        "setup": {"image_px": [1920, 1200], "board": BOARD.spec(), "views": args.views,
                  "repeats": args.repeats, "cpu_threads_cv2": cv2.getNumThreads(),
                  "note": "shared 2-core machine under load from other jobs; the ratios, "
                          "timed interleaved on the same images, are the result"},
        "median_s": med,
        "found": {k: f"{found[k]}/{len(times[k])}" for k in methods},
        "ratio_robust_to_SB": med["robust"] / med["SB"],
        "ratio_robust_pose_to_SB": med["robust+pose"] / med["SB"],
        "ratio_robust_to_SB_ACCURACY": med["robust"] / med["SB(ACCURACY)"],
        "target": "robust <= 2x SB without flags",
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(doc, indent=2) + "\n")
    print(json.dumps(doc, indent=2))


if __name__ == "__main__":
    main()
