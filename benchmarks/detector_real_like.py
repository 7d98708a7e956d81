"""Corner bias on real and real-like views: rendered 9x6 webcam sets + three real sets.

Issue #14 reports that on a real 640x480 set of a 9x6 board (~30 px squares, strong barrel
distortion k1 -0.28 k2 0.03 k3 0.14 at f 533 px, grey JPEG, tilts to 45°, boards in the
image corners) the robust detector's corners sit 0.08-0.30 px radially outward from the
board centre. That set is OpenCV's sample calibration photographs (Debian package
``opencv-doc``: left01..14.jpg, right01..14.jpg, no 10): their board's outer columns of
squares are cut to about half a square, which is what pulled the border corners outward.
Two parts, each side by side in one run:

1. **rendered** -- that set rendered with known truth (:func:`spread_board_poses`,
   :func:`webcam_response`: blooming, gamma 0.6, noise, JPEG q 75) at three square sizes
   (~30, ~21, ~17 px) and optics blurs, plus the ~30 px set with the outer columns cut to half
   a square; per detector the corner RMS error against the projected truth, the mean radial
   error (outward from the board centre, border and inner corners apart, and the worst view)
   and a calibration (``calibrate_views``) from its corners with its fx error.
2. **real** -- ``../shared/data/webcam-checkerboard-7x7`` (19 views) and OpenCV's left*/right*
   (13 views each): calibration RMS (plain ``cv2.calibrateCamera``) from the corners
   ``pose --detector robust`` reports against the OpenCV recipes (cornerSubPix 5/7/11, SB with
   CALIB_CB_ACCURACY, the ``calibrate-camera`` default), ``calibrate-camera`` itself with both
   detectors, and the pose distances of the two pose detectors against their combined random
   uncertainty: the ISO 13528 zeta score ``diff / sqrt(u1^2 + u2^2)`` (``diff_over_u``; the
   issue's "within their combined random uncertainty" is |zeta| <= 1) and the E_n number with
   expanded U = 2u (|E_n| <= 1 is |zeta| <= 2), and where the corner sets differ (SB minus
   robust, outward, border and inner corners apart). The sample board's square is 25 mm (``square_size`` of OpenCV's own
   left_intrinsics.yml, whose calibration of left* states RMS 0.393 px).

Run: ``python benchmarks/detector_real_like.py [--skip-rendered]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

from seeprobe.api import calibrate_camera
from seeprobe.vision.boards import parse_board
from seeprobe.vision.calibration import (
    BoardView,
    calibrate_views,
    detect_board,
)
from seeprobe.vision.camera_model import CameraModel, save_camera
from seeprobe.vision.cbdetect import detect_checkerboard
from seeprobe.vision.synthetic import (
    PlanarLayer,
    RenderEffects,
    checkerboard_texture,
    render,
    spread_board_poses,
    webcam_response,
)
from seeprobe.vision.target_pose import _board_order, pose_from_corners

REPO = Path(__file__).resolve().parents[1]
CAM = CameraModel.from_focal(533.0, (640, 480), dist_coeffs=(-0.28, 0.03, 0.0, 0.0, 0.14))
BOARD9 = parse_board("checkerboard:9x6:25")
SUBPIX_CRIT = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-3)


def _subpix(gray, board, win):
    ok, c = cv2.findChessboardCorners(gray, board.pattern_size,
                                      cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    if not ok:
        return None
    return cv2.cornerSubPix(gray, c, (win, win), (-1, -1), SUBPIX_CRIT).reshape(-1, 2)


def _sb(gray, board):
    ok, c = cv2.findChessboardCornersSB(gray, board.pattern_size, cv2.CALIB_CB_ACCURACY)
    return c.reshape(-1, 2) if ok else None


def _robust(gray, board):
    det = detect_checkerboard(gray, board.pattern_size)
    return _board_order(det.corners_px, board) if det.ok else None


def _row_window(gray, board):
    """calibrate-camera before #14: one window, 40 % of the smallest spacing along the rows."""
    ok, c = cv2.findChessboardCorners(gray, board.pattern_size,
                                      cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    if not ok:
        return None
    d = np.linalg.norm(np.diff(c.reshape(-1, board.cols, 2), axis=1), axis=2).min()
    win = int(np.clip(0.4 * d, 2, 11))
    return cv2.cornerSubPix(gray, c, (win, win), (-1, -1), SUBPIX_CRIT).reshape(-1, 2)


def _default(gray, board):
    v = detect_board(gray, board)
    return v.image_points if isinstance(v, BoardView) else None


DETECTORS = {"robust": _robust, "calibrate-camera_default": _default,
             "calibrate-camera_before(row_window)": _row_window,
             "cornerSubPix5": lambda g, b: _subpix(g, b, 5),
             "cornerSubPix11": lambda g, b: _subpix(g, b, 11), "SB_accuracy": _sb}


def rendered(args, detectors: dict | None = None) -> dict:
    detectors = DETECTORS if detectors is None else detectors
    border = _border_mask(BOARD9)
    out = {}
    for label, z_scale, blur, cut in (("squares~30px_blur1.0", 1.0, 1.0, 1.0),
                                      ("squares~21px_blur1.5", 1.4, 1.5, 1.0),
                                      ("squares~17px_blur2.0", 1.7, 2.0, 1.0),
                                      ("squares~30px_blur1.0_outer_columns_cut_to_0.5", 1.0, 1.0,
                                       0.5)):
        tex = checkerboard_texture(BOARD9, outer_squares=(cut, 1.0))
        rng = np.random.default_rng(14)
        Ts = spread_board_poses(BOARD9, args.views, rng,
                                z_mm=(380.0 * z_scale, 520.0 * z_scale))
        stats = {k: {"err": [], "rad_b": [], "rad_i": [], "views": []} for k in detectors}
        for n, T in enumerate(Ts):
            img = render(CAM, [PlanarLayer(tex, T)],
                         RenderEffects(supersample=3, blur_sigma_px=blur), rng=rng)
            gray = webcam_response(img, rng)
            truth = CAM.project(BOARD9.object_points(), T)
            for k, find in detectors.items():
                c = find(gray, BOARD9)
                if c is None:
                    continue
                # any labelling: match to the truth (a corner within half a square)
                D = np.linalg.norm(c[:, None] - truth[None], axis=2)
                c = c[D.argmin(0)]
                e = c - truth
                rad = _outward(e, truth)
                s = stats[k]
                s["err"].append(e)
                s["rad_b"].append(rad[border].mean())
                s["rad_i"].append(rad[~border].mean())
                s["views"].append(BoardView(f"v{n}", (640, 480), c, BOARD9.object_points(), k))
        res = {}
        for k, s in stats.items():
            if len(s["views"]) < 3:
                res[k] = {"found": len(s["views"])}
                continue
            e = np.concatenate(s["err"])
            cal = calibrate_views(s["views"])
            res[k] = {"found": f"{len(s['views'])}/{len(Ts)}",
                      "corner_rms_error_px": float(np.sqrt(np.mean(np.sum(e**2, 1)))),
                      "mean_radial_px_border": float(np.mean(s["rad_b"])),
                      "mean_radial_px_inner": float(np.mean(s["rad_i"])),
                      "worst_view_radial_px": float(np.max(np.abs(np.r_[s["rad_b"], s["rad_i"]]))),
                      "calibration_rms_px": cal.rms_px,
                      "calibration_fx_error_px": cal.camera.fx - CAM.fx,
                      "calibration_std_fx_px": cal.std["fx"]}
        out[label] = res
        print(label, {k: (v.get("corner_rms_error_px"), v.get("mean_radial_px_border"),
                          v.get("calibration_rms_px")) for k, v in res.items()}, flush=True)
    return out


def _border_mask(board) -> np.ndarray:
    """True for the corners of the outer rows and columns (board order)."""
    border = np.zeros((board.rows, board.cols), bool)
    border[[0, -1]] = True
    border[:, [0, -1]] = True
    return border.ravel()


def _outward(offset_px: np.ndarray, corners_px: np.ndarray) -> np.ndarray:
    """Component of each offset along the direction from the board's centre to the corner."""
    d = corners_px - corners_px.mean(0)
    return np.sum(offset_px * d, 1) / np.linalg.norm(d, axis=1)


def _calib_rms(corners, board, size):
    obj = [board.object_points().astype(np.float32)] * len(corners)
    img = [c.astype(np.float32).reshape(-1, 1, 2) for c in corners]
    return float(cv2.calibrateCamera(obj, img, size, None, None)[0])


def real(images: list[Path], board) -> dict:
    grays = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in images]
    size = (grays[0].shape[1], grays[0].shape[0])
    rms = {}
    for k, find in DETECTORS.items():
        cs = [find(g, board) for g in grays]
        if all(c is not None for c in cs):
            rms[k] = _calib_rms(cs, board, size)
    rms["cornerSubPix7"] = _calib_rms([_subpix(g, board, 7) for g in grays], board, size)
    default = calibrate_camera(images, board.spec(), workers=1)
    rms["calibrate-camera --detector opencv"] = default.rms_px
    robust_cal = calibrate_camera(images, board.spec(), detector="robust", workers=1)
    rms["calibrate-camera --detector robust"] = robust_cal.rms_px
    ours = ("robust", "calibrate-camera_default", "calibrate-camera --detector opencv",
            "calibrate-camera --detector robust", "pose --detector robust --json corners_px")
    best_cv = min(v for k, v in rms.items() if k not in ours)
    best_subpix = min(v for k, v in rms.items() if k not in ours and k != "SB_accuracy")
    # the command line itself: corners_px and pose distances of `pose --json` with both
    # detectors, through the default calibration
    cli = {}
    with tempfile.TemporaryDirectory() as tmp:
        # without its std/covariance: `pose` then states the random part alone (the
        # intrinsics' systematic part is common to both detectors and cancels in the diff)
        cam = dataclasses.replace(default.camera, std=None, covariance=None,
                                  covariance_parameters=None)
        cam_path = save_camera(cam, Path(tmp) / "CAMERA.yaml")
        for det in ("robust", "opencv"):
            out = subprocess.run(
                [sys.executable, "-m", "seeprobe", "pose", "--camera", str(cam_path),
                 "--target", board.spec(), "--detector", det, "--json", "--workers", "1",
                 *map(str, images)], capture_output=True, text=True, check=True)
            cli[det] = {Path(d["image"]).name: d for d in json.loads(out.stdout)}
    found = [p.name for p in images if cli["robust"][p.name]["ok"]]
    rms["pose --detector robust --json corners_px"] = _calib_rms(
        [np.array(cli["robust"][n]["corners_px"]) for n in found], board, size)
    rows = []
    for name, gray in zip((p.name for p in images), grays, strict=True):
        a, b = cli["robust"][name], cli["opencv"][name]
        if not (a["ok"] and b["ok"]):
            continue
        # a third opinion through the same pose solver: calibrate-camera's default corners
        c = pose_from_corners(_default(gray, board), cam, board)
        ta, tb = np.array(a["t_mm"]), np.array(b["t_mm"])
        assert not any(a["u_systematic_t_mm"]) and not any(b["u_systematic_t_mm"])
        Ca = np.array(a["covariance_rotvec_rad_t_mm"])[3:, 3:]  # random only (see above)
        Cb = np.array(b["covariance_rotvec_rad_t_mm"])[3:, 3:]
        da, db = float(np.linalg.norm(ta)), float(np.linalg.norm(tb))
        ua, ub = float(np.sqrt(ta @ Ca @ ta) / da), float(np.sqrt(tb @ Cb @ tb) / db)
        dc = float(np.linalg.norm(c.t_mm))
        uc = float(np.sqrt(c.t_mm @ c.covariance[3:, 3:] @ c.t_mm) / dc)
        # where the two corner sets differ: SB minus robust, outward from the board centre,
        # the border corners (the cut outer columns of OpenCV's samples) apart from the inner
        ca, cb = np.array(a["corners_px"]), np.array(b["corners_px"])
        radial = _outward(cb - ca, ca)
        border = _border_mask(board)
        zeta = (da - db) / float(np.hypot(ua, ub))
        rows.append({"image": name, "robust_mm": da, "opencv_mm": db, "diff_mm": da - db,
                     "u_combined_random_mm": float(np.hypot(ua, ub)),
                     "diff_over_u": zeta, "En_k2": abs(zeta) / 2,
                     "u_random_robust_mm": ua, "u_random_opencv_mm": ub,
                     "reprojection_rms_px": {"robust": a["reprojection_rms_px"],
                                             "opencv": b["reprojection_rms_px"]},
                     "opencv_minus_robust_outward_px": {
                         "border": float(radial[border].mean()),
                         "inner": float(radial[~border].mean())},
                     "cornerSubPix_default_mm": dc,
                     "diff_robust_minus_default_mm": da - dc,
                     "diff_robust_minus_default_over_u": (da - dc) / float(np.hypot(ua, uc))})
    z = np.array([r["diff_over_u"] for r in rows])
    zd = np.array([r["diff_robust_minus_default_over_u"] for r in rows])
    zd_mm = np.array([r["diff_robust_minus_default_mm"] for r in rows])
    return {"views": len(images), "calibration_rms_px": rms, "best_opencv_rms_px": best_cv,
            "images_robust_pose_found": len(found),
            "ratio_robust_to_best_opencv": rms["pose --detector robust --json corners_px"] / best_cv,
            "ratio_default_to_best_opencv": rms["calibrate-camera_default"] / best_cv,
            "best_cornerSubPix_rms_px": best_subpix,
            "ratio_default_to_best_cornerSubPix": rms["calibrate-camera_default"] / best_subpix,
            "ratio_calibrate_camera_default_to_best_opencv":
                rms["calibrate-camera --detector opencv"] / best_cv,
            "calibrate-camera_robust_converged": robust_cal.converged,
            "pose_distance": {"per_view": rows,
                              "mean_diff_mm": float(np.mean([r["diff_mm"] for r in rows])),
                              "max_abs_diff_over_u": float(np.max(np.abs(z))),
                              "views_within_1u": int(np.sum(np.abs(z) <= 1)),
                              "views_within_2u": int(np.sum(np.abs(z) <= 2)),
                              "views_En_within_1": int(np.sum(np.abs(z) / 2 <= 1)),
                              "max_En": float(np.max(np.abs(z)) / 2),
                              "rms_diff_over_u": float(np.sqrt(np.mean(z**2))),
                              "opencv_minus_robust_outward_px_mean": {
                                  k: float(np.mean([r["opencv_minus_robust_outward_px"][k]
                                                    for r in rows])) for k in ("border", "inner")},
                              "robust_vs_default_corners": {
                                  "mean_diff_mm": float(np.mean(zd_mm)),
                                  "max_abs_diff_over_u": float(np.max(np.abs(zd))),
                                  "views_within_1u": int(np.sum(np.abs(zd) <= 1)),
                                  "views_within_2u": int(np.sum(np.abs(zd) <= 2)),
                                  "views_En_within_1": int(np.sum(np.abs(zd) / 2 <= 1))}}}


OPENCV_SAMPLES = Path("/usr/share/doc/opencv-doc/examples/data")
WEBCAM = REPO.parent / "shared/data/webcam-checkerboard-7x7"


def real_sets(webcam: Path = WEBCAM) -> dict:
    """The three real sets: name -> (sorted image paths, board); an absent set has no paths."""
    return {"webcam-checkerboard-7x7": (sorted(webcam.glob("*.jpg")),
                                        parse_board("checkerboard:7x7:25")),
            "opencv-doc left*.jpg": (sorted(OPENCV_SAMPLES.glob("left[0-9][0-9].jpg")), BOARD9),
            "opencv-doc right*.jpg": (sorted(OPENCV_SAMPLES.glob("right[0-9][0-9].jpg")), BOARD9)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--views", type=int, default=12)
    ap.add_argument("--skip-rendered", action="store_true")
    ap.add_argument("--data", type=Path, default=WEBCAM)
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks/results/detector_real_like.json")
    args = ap.parse_args()
    doc = {"benchmark": "detector_real_like",
           "rendered_camera": {"f_px": 533.0, "image_px": [640, 480],
                               "dist_coeffs": CAM.dist_coeffs.tolist()},
           "rendered_board": BOARD9.spec(),
           "rendered_effects": "supersample 3, optics blur, blooming 0.3, gamma 0.6, noise 1.5, "
                               "JPEG q75; tilts 10-45 deg, boards spread to the image corners"}
    if not args.skip_rendered:
        doc["rendered"] = rendered(args)
    elif args.out.exists():  # keep the last rendered part
        doc["rendered"] = json.loads(args.out.read_text()).get("rendered")
    doc["real"] = {}
    for name, (images, board) in real_sets(args.data).items():
        if not images:
            print(f"{name}: absent, skipped", flush=True)
            continue
        res = real(images, board)
        doc["real"][name] = res
        print(name, json.dumps({k: v for k, v in res.items() if k != "pose_distance"}, indent=1))
        print({k: v for k, v in res["pose_distance"].items() if k != "per_view"}, flush=True)
    doc["targets"] = ("robust corners: calibration RMS <= 1.1x the best OpenCV corners; pose "
                      "distances within the combined random uncertainty; calibrate-camera default "
                      "<= 1.02x the best OpenCV recipe")
    args.out.write_text(json.dumps(doc, indent=2) + "\n")


if __name__ == "__main__":
    main()
