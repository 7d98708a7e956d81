"""The analyses of the five-axis kinds, one per kind: the identified geometry and the
validation circle, the single-axis distance checks, ISO 9283 / ISO 230-2 repeatability.

Outlier policies are not applied to these geometric analyses (stated in the document).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml

from seeprobe.conventions import Devices, InputError, pose_from_values
from seeprobe.conventions.pose import ROTATION_COLUMNS, TRANSLATION_COLUMNS
from seeprobe.conventions.studies import published_values
from seeprobe.kinds.analysis import AnalysisSettings, protocol_section, run_header
from seeprobe.kinds.five_axis.inputs import board_of, camera_of, encoder_sigma, fixed_names
from seeprobe.kinematics import MOTOR_COLUMNS, IdentificationError, free_mask, phi_from_report
from seeprobe.kinematics.calibration import (
    calibrate,
    coverage,
    pose_set_warnings,
    refined_calibration,
    true_validation,
)
from seeprobe.kinematics.planning import validation_errors
from seeprobe.kinematics.platform_file import Platform, load_platform, parse_platform


def paper_validation() -> dict[str, Any]:
    """The paper's before/after validation errors and reductions, as published
    (``analysis/five-axis.yaml``); {} when that file is not found."""
    values = published_values("five-axis")
    if not values:
        return {}
    # section 5, Figs. 12-13: ids "position.before.mean" ... of analysis/five-axis.yaml
    out: dict[str, Any] = {
        quantity: {when: {stat: values.get(f"{quantity.split('_')[0]}.{when}.{stat}")
                          for stat in ("mean", "max")} for when in ("before", "after")}
        for quantity in ("position_error_um", "orientation_error_deg")}
    out["reduction_pct"] = {k: values.get(f"reduction.{k}") for k in ("position", "orientation")}
    return out


def _paper_bound_um(axis: str) -> float | None:
    """The paper's bound on max |d_e| of an axis' distance checks (um), if it states one."""
    value = published_values("five-axis").get(f"single_axis.{axis}.max_abs_um")
    return float(value) if isinstance(value, (int, float)) else None


def _header(store, run) -> tuple[dict[str, Any], list]:
    """The common part of a five-axis analysis document, and the run's ok samples."""
    return run_header(store, run, "not applied: geometric fits and distance checks use every "
                                  "ok sample")


def analyze_calibration_run(store, run, settings: AnalysisSettings) -> dict:
    """``five-axis-calibration``: ``{"calibration": {"parameters": [...], "rank",
    "condition_number", "validation": {...}}}``."""
    doc, ok = _header(store, run)
    doc["calibration"] = _analyze_calibration(run, ok)
    doc["warnings"].extend(doc["calibration"].get("warnings") or [])
    return doc


def analyze_distance_run(store, run, settings: AnalysisSettings) -> dict:
    """``single-axis-distance``: ``{"distance_check": {"X": {"d_e_um": [...],
    "mean_abs_um", "max_abs_um"}, ...}}``."""
    doc, ok = _header(store, run)
    device = protocol_section(run.protocol_yaml, "device")
    doc["distance_check"] = _analyze_distance(ok, float(device.get("encoder_noise_um", 0.5)))
    return doc


def analyze_repeats_run(store, run, settings: AnalysisSettings) -> dict:
    """``five-axis-repeats``: ``{"iso9283": {pose: ...}, "iso230_2": {axis: ...}}``."""
    doc, ok = _header(store, run)
    doc.update(_analyze_repeats(ok, settings.metrics, doc["warnings"]))
    return doc


def _run_platform(run) -> Platform:
    devices = run.provenance.devices or Devices()
    raw = devices.platform_doc
    if raw is not None:
        return parse_platform(yaml.safe_dump(raw), source=f"run {run.run_id} platform")
    path = devices.platform
    if not path:
        raise InputError(f"run {run.run_id}: no platform recorded (the run never opened its "
                        "devices)")
    return load_platform(Path(path))


def _approach_lag(run) -> np.ndarray | None:
    """Half the backlash per axis (mm, deg) of a simulated device approached from below."""
    dev = (run.provenance.devices or Devices()).device or {}
    if dev.get("driver") != "simulated":
        return None
    approach = protocol_section(run.protocol_yaml, "device")
    if approach.get("approach_mm", 0.5) <= 0 or approach.get("approach_deg", 0.5) <= 0:
        return None
    lin = 0.5e-3 * float(dev.get("backlash_um", 0.0))
    rot = 0.5 * float(dev.get("backlash_deg", 0.0))
    return np.array([lin, lin, lin, rot, rot])


def _truth(run) -> np.ndarray | None:
    sim = (run.provenance.devices or Devices()).simulation
    if not sim or "true_errors" not in sim:
        return None
    return phi_from_report(sim["true_errors"])


def _analyze_calibration(run, ok: list) -> dict:
    platform = _run_platform(run)
    proto = protocol_section(run.protocol_yaml, "identification")
    method = proto.get("method", "gauss-newton")
    fix = tuple(proto.get("fix") or ())
    ident = [r for r in ok if r.condition == "identification"]
    valid = [r for r in ok if r.condition == "validation"]
    Q, T, cov = _arrays(ident)
    truth = _truth(run)
    notes = []
    if truth is not None:
        lag = _approach_lag(run)
        if lag is not None and np.any(lag != 0):
            from seeprobe.kinematics.calibration import equivalent_truth

            truth = equivalent_truth(platform.geometry, truth, free_mask(fixed=fixed_names(fix)),
                                     -lag, Q)
            notes.append("true values are in the identified basis: the hidden Φ with the "
                         "constant lag of the one-sided approach (half the backlash per axis) "
                         "carried by the mounts")
    device = protocol_section(run.protocol_yaml, "device")
    q_sigma = encoder_sigma(device.get("encoder_noise_um", 0.5),
                             device.get("encoder_noise_deg", 0.0003))
    try:
        cal = calibrate(platform.geometry, Q, T, covariance=cov, method=method, fix=fix,
                        truth=truth, q_sigma=q_sigma,
                        max_iterations=proto.get("max_iterations", 50))
    except IdentificationError as exc:
        raise InputError(f"run {run.run_id}: {len(ident)} identification poses measured: "
                        f"{exc}") from None
    out = two_step_document(cal)
    sim = (run.provenance.devices or Devices()).simulation or {}
    if truth is not None:
        out["coverage"] = coverage(cal.parameters)
        out["truth_note"] = notes[0] if notes else "the hidden Φ of the simulated platform"
        out["simulated_conditions"] = _simulated_conditions(run, sim)
    Qv, Tv, _ = _arrays(valid)
    if valid:
        out.update(_validation_parts(platform, Qv, Tv, cal.result.phi,
                                     _true_poses(valid) if truth is not None else None))
    refined, why = _refine_run(run, platform, cal, ident, valid, (Q, cov, Qv, Tv), q_sigma,
                               truth, sim, proto.get("refine_camera", True))
    if refined is not None and truth is not None:
        refined.update(coverage=coverage(refined["parameters"]), truth_note=out["truth_note"],
                       simulated_conditions=out["simulated_conditions"])
    return with_refined(out, refined, why)


def two_step_document(cal) -> dict[str, Any]:
    """The calibration document of the two-step method (PnP poses with the camera file,
    then Φ), runs and DATA_DIR alike."""
    return {**cal.to_dict(), "method": "two-step", "warnings": pose_set_warnings(cal.result)}


def with_refined(two_step: dict[str, Any], refined: dict[str, Any] | None, why: Any
                 ) -> dict[str, Any]:
    """The refined camera's calibration document keeping the two-step one's figures under
    ``two_step``; without one, the two-step document saying ``why`` not."""
    if refined is None:
        return {**two_step, "camera_refinement": {"applied": False, "reason": why}}
    keep = ("parameters", "coverage", "validation", "validation_true", "camera_placement",
            "identification")
    return {**refined, "two_step": {k: two_step[k] for k in keep if k in two_step}}


def _arrays(recs: list) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Motor values (N, 5), measured poses (N, 4, 4) and pose covariances (N, 6, 6)."""
    Q = np.array([[r.values[c] for c in MOTOR_COLUMNS] for r in recs]).reshape(-1, 5)
    T = np.array([pose_from_values(r.values) for r in recs]).reshape(-1, 4, 4)
    cov = np.array([(r.extra or {}).get("cov", np.eye(6)) for r in recs]).reshape(-1, 6, 6)
    return Q, T, cov


def _simulated_conditions(run, sim: dict) -> dict[str, Any]:
    """The real-rig errors the simulated run had (sizes as declared, the camera error drawn)."""
    from seeprobe.kinds.five_axis.schema import RigErrors

    device = protocol_section(run.protocol_yaml, "device")
    if device.get("unmodelled_errors", True) is False:
        return {"real_rig_errors": "off (device.unmodelled_errors: false): the exact model"}
    sizes = {**RigErrors().model_dump(), **(device.get("rig_errors") or {})}
    cam = (sim.get("camera_error") or {}).get("file_minus_true") or {}
    return {"rig_errors": sizes,
            "camera_file_minus_true": {k: v for k, v in cam.items() if v}}


def _validation_parts(platform: Platform, Qv: np.ndarray, Tv: np.ndarray, phi: np.ndarray,
                      T_true: np.ndarray | None) -> dict[str, Any]:
    """``validation`` (camera-relative, Eq. 21-22) and, with a simulated truth,
    ``validation_true`` and ``camera_placement``."""
    out: dict[str, Any] = {"validation": validation_errors(Tv, Qv, platform.geometry,
                                                           platform.phi, phi)}
    out["validation"]["what"] = ("camera-relative (the paper's Eq. 21-22): the model against "
                                 "the same camera's measurements")
    paper = paper_validation()
    if paper:
        out["validation"]["paper"] = paper
    if T_true is not None:
        out["validation_true"], out["camera_placement"] = true_validation(
            platform.geometry, Qv, T_true, phi)
    return out


def _true_poses(valid: list) -> np.ndarray | None:
    if valid and all(r.truth and "t_x_mm" in r.truth for r in valid):
        return np.array([pose_from_values(r.truth) for r in valid])
    return None


def _refine_run(run, platform: Platform, cal, ident: list, valid: list,
                arrays: tuple[np.ndarray, ...], q_sigma: np.ndarray, truth: np.ndarray | None,
                sim: dict, wanted: bool) -> tuple[dict | None, Any]:
    """The camera refined with the geometry from the run's stored corners, or why not;
    ``arrays``: ``(Q, cov)`` of ``ident`` and ``(Qv, Tv)`` of ``valid`` (:func:`_arrays`)."""
    from seeprobe.kinematics.camera_refine import camera_vector

    if not wanted:
        return None, "identification.refine_camera: false"
    if not ident or not all((r.extra or {}).get("corners_px") for r in ident):
        return None, "the run stored no corners (measurement: ideal, or an older run)"
    true_theta = None
    tc = (sim.get("camera_error") or {}).get("true_camera")
    if tc:
        true_theta = np.append(
            camera_vector(np.array(tc["camera_matrix"]), np.array(tc["dist_coeffs"])),
            float((sim.get("unmodelled") or {}).get("target_scale_ppm", 0.0)))
    vc = valid and all((r.extra or {}).get("corners_px") for r in valid)
    Q, cov, Qv, Tv = arrays
    return refined_document(
        platform, camera_of(platform), cal, Q,
        np.array([r.extra["corners_px"] for r in ident], float),
        np.array([float(r.extra.get("corner_sigma_px", 0.02)) for r in ident]), cov, q_sigma,
        truth=truth, true_theta=true_theta, Qv=Qv, Tv=Tv,
        corners_v=np.array([r.extra["corners_px"] for r in valid], float) if vc else None,
        T_true_v=_true_poses(valid))


def refined_document(platform: Platform, camera, cal, Q: np.ndarray, corners: np.ndarray,
                     sigma_px: np.ndarray, cov: np.ndarray, q_sigma: np.ndarray | None, *,
                     truth: np.ndarray | None = None, true_theta: np.ndarray | None = None,
                     Qv: np.ndarray | None = None, Tv: np.ndarray | None = None,
                     corners_v: np.ndarray | None = None, T_true_v: np.ndarray | None = None,
                     ) -> tuple[dict | None, Any]:
    """The calibration document of the camera refined with the geometry (runs and DATA_DIR);
    ``(None, reason)`` when the camera file gives no prior. Validation poses with corners are
    re-solved with the refined camera."""
    from seeprobe.kinematics.camera_refine import INTRINSICS, camera_vector

    std = np.array([float((camera.std or {}).get(k, 0.0) or 0.0) for k in INTRINSICS])
    if not np.any(std > 0):
        return None, "the camera file states no std for its intrinsics (no prior to refine from)"
    obj = board_of(platform).object_points()
    theta0 = camera_vector(camera.camera_matrix, camera.dist_coeffs)
    doc, ref = refined_calibration(
        platform.geometry, cal, Q, corners, sigma_px, obj, theta0, std, solve_poses=solve_poses,
        q_sigma=q_sigma, pose_covariance=cov, truth=truth, true_theta=true_theta,
        target_scale_std_ppm=float(platform.raw.get("target_scale_std_ppm", 0.0) or 0.0))
    doc["camera"] = ref.camera_doc(camera.image_size)
    if Qv is not None and len(Qv):
        if corners_v is not None:
            Tv = solve_poses(corners_v, obj, ref.theta, Tv)
        doc.update(_validation_parts(platform, Qv, Tv, ref.result.phi, T_true_v))
        if corners_v is not None:
            doc["validation"]["poses_from"] = ("the validation corners re-solved with the "
                                               "refined camera")
    return doc, ref


def solve_poses(corners_px: np.ndarray, obj_mm: np.ndarray, theta: np.ndarray,
                T_init: np.ndarray) -> np.ndarray:
    """The refinement's :data:`~seeprobe.kinematics.camera_refine.PoseSolver`: each pose's
    corners ``(N, M, 2)`` solved from ``T_init`` by vision's least-squares PnP with the camera
    ``θ`` (the target scale, ppm, as a 10th entry when given): the project's one PnP
    (``cv2.solvePnPRefineLM``'s absolute stopping rule can end early, and early-stopped poses
    would inflate the unexplained pose scatter of the refinement's second pass)."""
    from scipy.spatial.transform import Rotation

    from seeprobe.kinematics.camera_refine import camera_matrices
    from seeprobe.kinematics.se3 import make_T
    from seeprobe.vision.camera_model import CameraModel
    from seeprobe.vision.target_pose import refine_pose_lm

    theta = np.asarray(theta, float)
    camera = CameraModel(*camera_matrices(theta[:9]), image_size=None)
    obj = np.asarray(obj_mm, float) * (1.0 + 1e-6 * (theta[9] if theta.size > 9 else 0.0))
    fits = [refine_pose_lm(obj, px, camera, T0[:3, :3], T0[:3, 3])
            for px, T0 in zip(corners_px, T_init, strict=True)]
    return make_T(Rotation.from_rotvec([f[0] for f in fits]).as_matrix(),
                  np.array([f[1] for f in fits]))


def _analyze_distance(ok: list, encoder_noise_um: float = 0.5) -> dict:
    """d_e = d_m − d_a per step with its standard uncertainty ``u_d_e_um``.

    ``u(d_m)²`` = the two poses' translation covariances projected on the step direction
    (independent frames); ``u(d_a)² = 2·u_enc²`` (two encoder read-backs per step).
    """
    groups: dict[str, dict[int, list]] = {}
    for r in ok:
        groups.setdefault(r.condition, {}).setdefault(r.trial, []).append(r)
    out: dict[str, Any] = {}
    for axis, trials in groups.items():
        d_a, d_m, d_true, u_d_e = [], [], [], []
        for recs in trials.values():
            recs = sorted(recs, key=lambda r: r.sample_index)
            for prev, cur in zip(recs, recs[1:], strict=False):
                if cur.sample_index != prev.sample_index + 1:
                    continue  # a failed sample in between: that step is not measured
                qa = np.array([cur.values[c] - prev.values[c] for c in MOTOR_COLUMNS[:3]])
                tm = np.array([cur.values[c] - prev.values[c] for c in TRANSLATION_COLUMNS])
                d_a.append(float(np.linalg.norm(qa)))
                d_m.append(float(np.linalg.norm(tm)))
                g = tm / max(d_m[-1], 1e-12)
                C = sum(np.asarray((r.extra or {}).get("cov", np.zeros((6, 6))), float)[:3, :3]
                        for r in (prev, cur))
                u_d_e.append(1e3 * float(np.sqrt(g @ C @ g + 2 * (encoder_noise_um * 1e-3) ** 2)))
                if cur.truth and prev.truth and all(c in cur.truth for c in TRANSLATION_COLUMNS):
                    tt = np.array([cur.truth[c] - prev.truth[c] for c in TRANSLATION_COLUMNS])
                    d_true.append(float(np.linalg.norm(tt)))
        d_e = (np.array(d_m) - np.array(d_a)) * 1e3
        extra: dict[str, Any] = {}
        if d_true and len(d_true) == len(d_m):
            # simulated truth splits d_e into the vision's own error and the axis' error
            # (periodic/scale errors and encoder noise, which the encoders cannot see)
            vis = (np.array(d_m) - np.array(d_true)) * 1e3
            ax = (np.array(d_true) - np.array(d_a)) * 1e3
            extra = {"vision_error_um": vis.tolist(),
                     "vision_max_abs_um": float(np.max(np.abs(vis))),
                     "axis_error_um": ax.tolist(),
                     "axis_max_abs_um": float(np.max(np.abs(ax)))}
        out[axis] = {
            "d_e_um": d_e.tolist(),
            "u_d_e_um": u_d_e,
            "u_d_e_note": "standard uncertainty of each d_e: the two poses' PnP covariance along "
                          "the step and two encoder read-backs (random parts; the camera's "
                          "scale error is systematic and not included)",
            "mean_abs_um": float(np.mean(np.abs(d_e))) if d_e.size else None,
            "max_abs_um": float(np.max(np.abs(d_e))) if d_e.size else None,
            "d_a_mm": d_a,
            "d_m_mm": d_m,
            "paper_bound_um": _paper_bound_um(axis),
            **extra,
        }
    return out


def _analyze_repeats(ok: list, metrics: tuple[str, ...] | None, warnings: list[str]) -> dict:
    from scipy.spatial.transform import Rotation

    from seeprobe.stats.iso230_2 import iso230_2
    from seeprobe.stats.metrics import iso9283

    chosen = set(metrics or ["iso9283", "iso230-2"])
    for m in sorted(chosen - {"iso9283", "iso230-2"}):
        warnings.append(f"metric {m}: not computed for five-axis-repeats (iso9283, iso230-2)")
    out: dict[str, Any] = {}
    poses: dict[str, list] = {}
    axes: dict[str, list] = {}
    for r in ok:
        (axes if "position_mm" in r.values else poses).setdefault(r.condition, []).append(r)
    if "iso9283" in chosen and poses:
        res = {}
        for name, recs in poses.items():
            nom = recs[0].nominal
            R_nom = Rotation.from_rotvec([nom[c] for c in ROTATION_COLUMNS], degrees=True)
            P = np.array([[r.values[c] * 1e3 for c in TRANSLATION_COLUMNS] for r in recs])
            # orientation as small turns about the nominal (degrees), free of wrap-around
            O = np.array([(Rotation.from_rotvec([r.values[c] for c in ROTATION_COLUMNS],
                                                degrees=True) * R_nom.inv()).as_rotvec(degrees=True)
                          for r in recs])
            result = iso9283(P, ("t_x_um", "t_y_um", "t_z_um"),
                             np.array([nom[c] * 1e3 for c in TRANSLATION_COLUMNS]),
                             O, ("drx_deg", "dry_deg", "drz_deg"), np.zeros(3), unit="um")
            res[name] = result.to_dict()
        out["iso9283"] = res
    if "iso230-2" in chosen and axes:
        res = {}
        for name, recs in axes.items():
            target = [r.nominal[f"{name[0]}_mm"] for r in recs]
            direction = ["up" if r.sample.endswith("+") else "down" for r in recs]
            actual = [r.values["position_mm"] for r in recs]
            try:
                res[name] = iso230_2(target, direction, actual).to_dict()
            except ValueError as exc:
                warnings.append(f"iso230-2 {name}: {exc}")
        out["iso230_2"] = res
    return out
