"""ArUco map tracking: accuracy and speed on renders of the NXT study's A0 sheet.

Scene (issue 3): the 952.5 x 685.8 mm sheet with four 60 mm corner markers, seen from
1.1 m by a 1920x1080 camera with f = 1500 px (mild distortion, 1.5°/1° tilt, 0.5 px blur,
a 20 % shadow field, Gaussian noise sigma = 2 and 4 grey levels); the robot's two 40 mm
markers 95 mm above the sheet at random poses. Side by side on the same frames:

- ``seeprobe``: :class:`seeprobe.vision.aruco_map.MapTracker` (edge-line corners,
  IPPE + Gauss-Newton on all corner-marker corners, rays intersected at marker height);
- ``opencv``: the plain OpenCV pipeline — ``CORNER_REFINE_SUBPIX`` corners,
  ``cv2.solvePnP`` on the corner markers, ``cv2.undistortPoints`` rays intersected at the
  marker height, centres = mean of the four intersected corners;
- ``opencv-no-height``: the same, intersected with the sheet plane (z = 0);
- ``homography``: seeprobe without a calibration (sheet-plane homography).

Speed: per-frame time of ``MapTracker.track(path)`` (with the uncertainties) against
``cv2.imread`` + ``ArucoDetector.detectMarkers`` alone, on the same PNG files, interleaved;
``--rounds`` rounds, the ratio their median, with the load average before and after and
the tracker's own breakdown (imread, detectMarkers, edge refinement, pose and u).

``--against REV`` also times the tracker of git revision ``REV`` (its ``seeprobe`` exported
to a temporary package) in the same interleaved loop, and checks that both give the same
tracks and u on every frame: speed changes side by side under the same load.

Run: ``python benchmarks/aruco_tracking.py [--frames N] [--rounds R] [--against REV]``
(writes ``benchmarks/results/aruco_tracking.json``).
"""

from __future__ import annotations

import argparse
import importlib
import io
import json
import math
import os
import re
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from seeprobe.vision.aruco_map import MapTracker, load_map, refine_markers
from seeprobe.vision.boards import aruco_dictionary
from seeprobe.vision.camera_model import CameraModel
from seeprobe.vision.synthetic import (
    RenderEffects,
    overhead_camera_pose,
    robot_layers,
    sheet_layers,
    synthetic_camera,
)

REPO = Path(__file__).resolve().parents[1]
MAP = REPO / "protocols" / "maps" / "nxt-a0.yaml"


def nxt_scene():
    """The scene: map, camera, ``T_cam_map``, the synthetic camera and the painted sheet
    (tests/test_vision_aruco.py pins the tracks of its first frames)."""
    amap = load_map(MAP)
    camera = CameraModel.from_focal(1500.0, (1920, 1080),
                                    dist_coeffs=(-0.06, 0.03, 0.0005, -0.0003, 0.0))
    T_cam_map = overhead_camera_pose(amap, camera, 1100.0, tilt_deg=(1.5, -1.0))
    sc = synthetic_camera(camera, 2)
    return amap, camera, T_cam_map, sc, sc.paint(sheet_layers(amap, T_cam_map),
                                                  sc.blank_canvas())


def opencv_pipeline(gray, aruco_map, camera, detector, height_mm):
    """The plain OpenCV pipeline of the issue; returns (x, y, theta_deg) or None."""
    corners, ids, _ = detector.detectMarkers(gray)
    if ids is None:
        return None
    found = {int(i): c.reshape(4, 2) for c, i in zip(corners, ids.ravel(), strict=True)}
    robot = aruco_map.robot
    if not all(i in found for i in list(aruco_map.corner_markers) + list(robot.ids)):
        return None
    obj = np.vstack([aruco_map.corner_object_points(i) for i in aruco_map.corner_markers])
    img = np.vstack([found[i] for i in aruco_map.corner_markers]).astype(np.float64)
    ok, rvec, tvec = cv2.solvePnP(obj, img, camera.camera_matrix, camera.dist_coeffs)
    if not ok:
        return None
    R = cv2.Rodrigues(rvec)[0]
    C = -R.T @ tvec.ravel()
    centres = []
    for mid in robot.ids:
        n = cv2.undistortPoints(found[mid].reshape(-1, 1, 2).astype(np.float64),
                                camera.camera_matrix, camera.dist_coeffs).reshape(-1, 2)
        d = np.column_stack([n, np.ones(4)]) @ R
        lam = (height_mm - C[2]) / d[:, 2]
        centres.append((C + lam[:, None] * d)[:, :2].mean(axis=0))
    v = centres[1] - centres[0]
    return (*centres[0], math.degrees(math.atan2(v[1], v[0])))


def errors(est, pose):
    if est is None:
        return None
    return (math.hypot(est[0] - pose[0], est[1] - pose[1]),
            abs((est[2] - pose[2] + 180) % 360 - 180))


def summarise(errs):
    good = [e for e in errs if e is not None]
    if not good:
        return {"n_ok": 0, "n_failed": len(errs)}
    pos = np.array([e[0] for e in good])
    ang = np.array([e[1] for e in good])
    return {"n_ok": len(good), "n_failed": len(errs) - len(good),
            "mean_position_error_mm": float(pos.mean()),
            "median_position_error_mm": float(np.median(pos)),
            "max_position_error_mm": float(pos.max()),
            "mean_heading_error_deg": float(ang.mean()),
            "median_heading_error_deg": float(np.median(ang))}


def _timed(fn, *args):
    t0 = time.perf_counter()
    out = fn(*args)
    return out, time.perf_counter() - t0


def previous_tracker(rev: str, tmp: str, amap_path: Path, dist_coeffs):
    """``MapTracker`` of git revision ``rev``: its ``seeprobe`` exported under ``tmp`` as
    the package ``seeprobe_<rev>`` (absolute imports renamed), on the same map and camera."""
    name = "seeprobe_" + re.sub(r"\W", "_", rev)
    tar = subprocess.run(["git", "-C", str(REPO), "archive", rev, "seeprobe"], check=True,
                         capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(tar)) as tf:
        tf.extractall(tmp, filter="data")
    root = Path(tmp) / name
    (Path(tmp) / "seeprobe").rename(root)
    for py in root.rglob("*.py"):
        text = py.read_text(encoding="utf-8")
        py.write_text(re.sub(r"\b(from|import) seeprobe\b", rf"\1 {name}", text),
                      encoding="utf-8")
    sys.path.insert(0, tmp)
    old = importlib.import_module(f"{name}.vision.aruco_map")
    cam = importlib.import_module(f"{name}.vision.camera_model").CameraModel
    return old.MapTracker(old.load_map(amap_path),
                          cam.from_focal(1500.0, (1920, 1080), dist_coeffs=dist_coeffs))


def same_tracks(paths, tracker, other) -> dict:
    """Largest relative difference of the two trackers' numbers over all frames."""
    worst: dict[str, float] = {}
    for path in paths:
        a, b = tracker.track(path).to_dict(), other.track(path).to_dict()
        for key, v in b.items():
            if isinstance(v, float) and key != "time_s":
                d = abs(a[key] - v) / max(abs(v), 1e-300)
                worst[key] = max(worst.get(key, 0.0), d)
    return {"max_relative_difference": max(worst.values()), "per_key": worst}


def speed(paths, tracker, plain_det, camera, amap, rounds, other=None):
    """Per-frame ``MapTracker.track(path)`` against ``imread + detectMarkers`` alone: each
    round runs both (and ``other``, a previous tracker, when given) on every file,
    interleaved (which goes first rotates), and gives the ratios of the medians; the
    answer is the median over rounds, with the load."""
    load_before = os.getloadavg()
    per_round = []
    for _ in range(rounds):
        t_base, t_ours, t_other = [], [], []
        for k, path in enumerate(paths):
            def base(path=path):
                plain_det.detectMarkers(cv2.imread(str(path), cv2.IMREAD_GRAYSCALE))
            runs = [(base, t_base), (lambda path=path: tracker.track(path), t_ours)]
            if other is not None:
                runs.append((lambda path=path: other.track(path), t_other))
            k %= len(runs)
            for fn, acc in runs[k:] + runs[:k]:
                acc.append(_timed(fn)[1])
        tb, to = float(np.median(t_base)), float(np.median(t_ours))
        per_round.append({"median_imread_detect_s": tb, "median_track_s": to,
                          "ratio": to / tb})
        if other is not None:
            per_round[-1]["ratio_previous"] = float(np.median(t_other)) / tb
    load_after = os.getloadavg()
    # where the tracker's time goes (medians per frame, one more pass)
    parts = {"imread": [], "detectMarkers": [], "refine_edges": [], "pose_and_u": []}
    for path in paths:
        gray, t = _timed(cv2.imread, str(path), cv2.IMREAD_GRAYSCALE)
        parts["imread"].append(t)
        (corners, ids, _), t = _timed(tracker.detector.detectMarkers, gray)
        parts["detectMarkers"].append(t)
        quads = np.array([c.reshape(4, 2) for c in corners], float)
        (refined, sig, npts), t = _timed(refine_markers, gray, quads, amap.marker_bits, camera)
        parts["refine_edges"].append(t)
        flat = ids.ravel().tolist()
        found = {int(i): refined[k] for k, i in enumerate(flat)}
        noise = {int(i): (float(sig[k]), npts[k]) for k, i in enumerate(flat)}
        parts["pose_and_u"].append(_timed(tracker.pose_from_corners, found, None, noise)[1])
    ratios = [r["ratio"] for r in per_round]
    previous = {} if other is None else {
        "ratio_previous": float(np.median([r["ratio_previous"] for r in per_round]))}
    return previous | {"frames": len(paths), "rounds": per_round,
            "median_imread_detect_s": float(np.median([r["median_imread_detect_s"]
                                                       for r in per_round])),
            "median_track_s": float(np.median([r["median_track_s"] for r in per_round])),
            "ratio": float(np.median(ratios)), "ratio_min": float(min(ratios)),
            "ratio_max": float(max(ratios)), "target_ratio": 1.1,
            "track_frames_per_s": 1.0 / float(np.median([r["median_track_s"]
                                                         for r in per_round])),
            "breakdown_median_ms": {k: 1e3 * float(np.median(v)) for k, v in parts.items()},
            "loadavg_1_5_15_before": list(load_before),
            "loadavg_1_5_15_after": list(load_after),
            "cpu_count": os.cpu_count(), "opencv_threads": cv2.getNumThreads()}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--rounds", type=int, default=5,
                    help="speed rounds over all frames (the ratio is their median)")
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks/results/aruco_tracking.json")
    ap.add_argument("--against", metavar="REV",
                    help="also time (and compare) the tracker of this git revision")
    args = ap.parse_args()

    amap, camera, T_cam_map, sc, base = nxt_scene()
    h = amap.robot.marker_height_mm

    ours = MapTracker(amap, camera)
    homog = MapTracker(amap, None)
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    cv_det = cv2.aruco.ArucoDetector(aruco_dictionary(amap.dictionary), params)
    plain_det = cv2.aruco.ArucoDetector(aruco_dictionary(amap.dictionary),
                                        cv2.aruco.DetectorParameters())

    results = {"scene": {"map": str(MAP.relative_to(REPO)), "image_size": [1920, 1080],
                         "focal_px": 1500.0, "distance_mm": 1100.0,
                         "dist_coeffs": camera.dist_coeffs.tolist(), "tilt_deg": [1.5, -1.0],
                         "marker_height_mm": h, "blur_sigma_px": 0.5, "shadow_strength": 0.2,
                         "frames_per_noise_level": args.frames},
               "accuracy": {}, "speed": {}}
    rng = np.random.default_rng(2019)
    with tempfile.TemporaryDirectory() as tmp:
        paths = []
        for sigma in (2.0, 4.0):
            eff = RenderEffects(noise_sigma=sigma, blur_sigma_px=0.5, shadow_strength=0.2)
            e_ours, e_cv, e_cv0, e_h, u_pos, u_ang = [], [], [], [], [], []
            # per-axis errors and reported random u, for u's calibration: the renders use
            # the map's exact print scale, marker height and intrinsics, so the error is
            # the random part's (the systematic part, mostly the 0.1 % print scale, is not
            # exercised here)
            signed, u_axes, u_rand_pos, u_rand_ang = [], [], [], []
            for k in range(args.frames):
                pose = (rng.uniform(180, 770), rng.uniform(170, 515), rng.uniform(-180, 180))
                img = sc.render(robot_layers(amap, T_cam_map, pose), eff, rng, base=base)
                path = Path(tmp) / f"s{sigma:g}_{k:03d}.png"
                cv2.imwrite(str(path), img)
                paths.append(path)
                r = ours.track(img)
                e_ours.append(errors((r.x_mm, r.y_mm, r.theta_deg) if r.ok else None, pose))
                if r.ok and r.u_x_mm is not None:
                    u_pos.append(math.hypot(r.u_x_mm, r.u_y_mm))
                    u_ang.append(r.u_theta_deg)
                    signed.append([r.x_mm - pose[0], r.y_mm - pose[1],
                                   (r.theta_deg - pose[2] + 180) % 360 - 180])
                    u_axes.append(list(r.u_random))
                    u_rand_pos.append(math.hypot(r.u_random[0], r.u_random[1]))
                    u_rand_ang.append(r.u_random[2])
                e_cv.append(errors(opencv_pipeline(img, amap, camera, cv_det, h), pose))
                e_cv0.append(errors(opencv_pipeline(img, amap, camera, cv_det, 0.0), pose))
                rh = homog.track(img)
                e_h.append(errors((rh.x_mm, rh.y_mm, rh.theta_deg) if rh.ok else None, pose))
            results["accuracy"][f"noise_sigma_{sigma:g}"] = {
                "seeprobe": summarise(e_ours) | {
                    "median_reported_u_position_mm": float(np.median(u_pos)) if u_pos else None,
                    "median_reported_u_theta_deg": float(np.median(u_ang)) if u_ang else None,
                    "median_reported_u_random_position_mm":
                        float(np.median(u_rand_pos)) if u_rand_pos else None,
                    "median_reported_u_random_theta_deg":
                        float(np.median(u_rand_ang)) if u_rand_ang else None,
                    # RMS actual error / RMS reported random u per axis (1 = u calibrated)
                    "rms_error_over_rms_u_random": dict(zip(
                        ["x_mm", "y_mm", "theta_deg"],
                        (np.sqrt(np.mean(np.square(signed), axis=0))
                         / np.sqrt(np.mean(np.square(u_axes), axis=0))).tolist(),
                        strict=True)) if signed else None},
                "opencv": summarise(e_cv),
                "opencv-no-height": summarise(e_cv0),
                "homography-uncalibrated": summarise(e_h),
            }
            print(sigma, json.dumps(results["accuracy"][f"noise_sigma_{sigma:g}"], indent=1))

        other = None
        if args.against:
            other = previous_tracker(args.against, tempfile.mkdtemp(dir=tmp), MAP,
                                     tuple(camera.dist_coeffs))
            results["against"] = {"revision": args.against} | same_tracks(paths, ours, other)
            print(json.dumps(results["against"], indent=1))
        results["speed"] = speed(paths, ours, plain_det, camera, amap, args.rounds, other)
        print(json.dumps(results["speed"], indent=1))
    args.out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
