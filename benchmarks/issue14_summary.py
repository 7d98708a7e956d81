"""Issue #14's done-when numbers, gathered from the benchmark results they come from.

Reads ``benchmarks/results/{detector_real_like, pose_random_u, charuco_refinement,
target_pose_accuracy_heldout, detector_robustness, detector_speed}.json`` (run those first) and writes
``benchmarks/results/issue14_done_when.json``: each target with its measured value, the file it
comes from and a verdict that can fail.

Run: ``python benchmarks/issue14_summary.py``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).parent / "results"


def _load(name: str) -> dict:
    return json.loads((RESULTS / f"{name}.json").read_text())


def real_sets() -> dict:
    out = {}
    for name, r in _load("detector_real_like")["real"].items():
        pd = r["pose_distance"]
        out[name] = {
            "a_robust_rms_over_best_opencv": r["ratio_robust_to_best_opencv"],
            "a_robust_rms_within_1.1x": r["ratio_robust_to_best_opencv"] <= 1.1,
            "a_pose_distance_robust_vs_opencv_views_within_1u_random":
                f"{pd['views_within_1u']}/{len(pd['per_view'])}",
            "a_pose_distance_robust_vs_opencv_max_over_u": pd["max_abs_diff_over_u"],
            "a_pose_distances_agree": pd["max_abs_diff_over_u"] <= 1.0,
            "a_pose_distance_robust_vs_opencv_views_En_within_1":
                f"{pd['views_En_within_1']}/{len(pd['per_view'])}",
            "a_pose_distance_robust_vs_opencv_max_En": pd["max_En"],
            "a_opencv_minus_robust_outward_px": pd["opencv_minus_robust_outward_px_mean"],
            "a_pose_distance_robust_vs_cornerSubPix_views_within_1u_random":
                f"{pd['robust_vs_default_corners']['views_within_1u']}/{len(pd['per_view'])}",
            "a_pose_distance_robust_vs_cornerSubPix_views_En_within_1":
                f"{pd['robust_vs_default_corners']['views_En_within_1']}/{len(pd['per_view'])}",
            # two detectors unbiased on renders: with honest random u, zeta ~ N(0, 1)
            "a_pose_distance_robust_vs_cornerSubPix_rms_zeta": float(np.sqrt(np.mean(
                [v["diff_robust_minus_default_over_u"] ** 2 for v in pd["per_view"]]))),
            "a_pose_distance_robust_vs_cornerSubPix_mean_zeta": float(np.mean(
                [v["diff_robust_minus_default_over_u"] for v in pd["per_view"]])),
            "a_pose_distance_robust_vs_cornerSubPix_mean_mm":
                pd["robust_vs_default_corners"]["mean_diff_mm"],
            "b_calibrate_camera_default_over_best_opencv":
                r["ratio_calibrate_camera_default_to_best_opencv"],
            "b_within_1.02x": r["ratio_calibrate_camera_default_to_best_opencv"] <= 1.02,
            "best_opencv_rms_px": r["best_opencv_rms_px"],
        }
    return out


def main() -> None:
    doc = {"source": "benchmarks/results/detector_real_like.json (real sets, through `seeprobe pose "
                     "--json` and `calibrate_camera`)", "real": real_sets()}
    ch = _load("charuco_refinement")
    real_view = ch.get("real_single_view") or {}
    multi = ch.get("real_multi_view")
    doc["c_charuco"] = {
        "real_multi_view_set": None if multi is None else multi["source"],
        "one_real_view_pose_fit_rms_px": {k: v for k, v in real_view.items() if k.endswith("_px")},
        "rendered_ratio_default_over_own": ch["rms_ratio_default_over_own"],
    }
    if multi is None:
        doc["c_charuco"]["verdict"] = "not measurable: the real multi-view ChArUco set is absent"
    else:
        own = multi["calibrate-camera (CharucoDetector corners)"]
        doc["c_charuco"].update({
            "published_rms_px": multi["published"]["rms_px"],
            "calibrate_camera_rms_px": own["rms_px"],
            "ratio_over_published": multi["rms_ratio_default_over_published"],
            "resubpix5_rms_px": multi["CharucoDetector+cornerSubPix5"]["rms_px"],
            "within_0.195px": own["rms_px"] <= 0.195,
            "within_7_percent_of_published": multi["rms_ratio_default_over_published"] <= 1.07})
    pu = _load("pose_random_u")
    doc["a_random_u_on_renders"] = {
        "source": "benchmarks/results/pose_random_u.json", "random_u": pu["random_u"],
        **{d: {"scatter_over_u": r["random_part"]["rms_scatter_over_u"],
               "truth_within_2u": r["truth"]["within_2u"],
               "distance_bias_over_u_mean": r["distance"]["mean_bias_over_u"]}
           for d, r in pu["detectors"].items()},
        "robust_minus_opencv": pu["robust_minus_opencv_distance"],
        "robust_minus_cornerSubPix": pu.get("robust_minus_cornerSubPix_distance"),
        "random_u_not_understated": all(r["random_part"]["rms_scatter_over_u"] <= 1.1
                                        for r in pu["detectors"].values())}
    held = _load("target_pose_accuracy_heldout")["results"]["robust"]
    doc["d_renders_heldout"] = {
        "mean_translation_error_um": held["mean_translation_error_um"],
        "mean_rotation_error_arcsec": held["mean_rotation_error_arcsec"],
        "within_1.2um_5arcsec": (held["mean_translation_error_um"] <= 1.2
                                 and held["mean_rotation_error_arcsec"] <= 5.0),
        "not_found": held["not_found"]}
    rob = _load("detector_robustness")
    rows = rob["webcam"]["results"] + rob["renders"]["results"]
    worst = [r for r in rob["webcam"]["results"] if r["level"] == "shadow+blur+noise 120"]
    doc["d_robustness"] = {
        "webcam_sigma120_shadow_blur_found": f"{worst[0]['robust']['found']}/19" if worst else None,
        "at_least_9_of_19": bool(worst) and worst[0]["robust"]["found"] >= 9,
        "issue_wants_12_of_19": bool(worst) and worst[0]["robust"]["found"] >= 12,
        "robust_false_poses_all_levels": sum(r["robust"]["false_pose"] for r in rows),
        "renders_sigma90_shadow_blur_found": next(
            f"{r['robust']['found']}/{r['views']}" for r in rob["renders"]["results"]
            if r["level"] == "shadow+blur+noise 90")}
    sp = _load("detector_speed")
    doc["stretch_speed"] = {"ratio_robust_to_SB": sp["ratio_robust_to_SB"],
                            "within_1.0x": sp["ratio_robust_to_SB"] <= 1.0}
    (RESULTS / "issue14_done_when.json").write_text(json.dumps(doc, indent=2) + "\n")
    print(json.dumps(doc, indent=2))


if __name__ == "__main__":
    main()
