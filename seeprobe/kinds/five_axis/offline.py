"""``calibrate-platform`` and ``predict-pose``: the offline path for data recorded on a rig
(DATA_DIR with motors.csv, the images and camera.yaml)."""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from seeprobe.conventions import POSE_COLUMNS, InputError, pose_from_values
from seeprobe.kinds.five_axis.analysis import refined_document, two_step_document, with_refined
from seeprobe.kinds.five_axis.inputs import board_of, camera_of, encoder_sigma, fixed_names, read_motors_csv
from seeprobe.kinematics import IdentificationError, check_pose_set, forward, free_mask, validation_errors
from seeprobe.kinematics.calibration import calibrate, predicted_pose_std
from seeprobe.kinematics.platform_file import calibration_section, load_platform, model_document


def _measure_file(camera_board: tuple, path: str, T_prior: np.ndarray) -> dict:
    """One image's measurement (an executor job; ``camera_board`` is the job context)."""
    import cv2

    from seeprobe.devices.five_axis_sensor import measure_image

    image = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    if image is None:
        return {"status": "failed", "reason": f"{path}: cannot be read as an image"}
    return measure_image(image, *camera_board, T_prior)


def measure_images(paths: list[Path], priors: np.ndarray, camera, board, executor=None,
                   on_image: Callable[[int, int], None] | None = None) -> list[dict]:
    """Measure each image (``T_cam_target`` near ``priors[i]``) on ``executor``
    (:mod:`seeprobe.execute`; default: in this process); in input order, a job that raised
    is that image's failure. ``on_image(done, total)`` as each result arrives."""
    from seeprobe.execute import Context, InlineExecutor

    done = itertools.count(1)

    def progress(result) -> None:
        if on_image is not None:
            on_image(next(done), len(paths))

    results = (executor or InlineExecutor()).map(
        _measure_file, [(str(p), T) for p, T in zip(paths, priors, strict=True)],
        context=Context.of((camera, board)), progress=progress)
    return [r.value if r.ok else {"status": "failed", "reason": f"{paths[r.index]}: {r.error}"}
            for r in results]


@dataclass(frozen=True)
class _DataDir:
    """A checked DATA_DIR: the platform, the images with their motor values and roles."""

    platform: Any
    images: list[str]
    paths: list[Path]
    Q: np.ndarray
    ident: np.ndarray  # True for identification poses, False for validation poses
    camera: Any
    board: Any
    fixed: tuple[str, ...]


def _read_data_dir(data_dir: Path, platform_path: Path, fix: tuple[str, ...]) -> _DataDir:
    """Everything that can be checked before an image is read (each problem exit 2)."""
    if not data_dir.is_dir():
        raise InputError(f"{data_dir}: no such folder (DATA_DIR with motors.csv, images, "
                         "camera.yaml)")
    platform = load_platform(platform_path)
    images, Q, roles = read_motors_csv(data_dir / "motors.csv", need_image=True)
    paths = [data_dir / name for name in images]  # type: ignore[operator]
    absent = [str(p) for p in paths if not p.is_file()]
    if absent:
        raise InputError(f"{absent[0]}: no such image (listed in motors.csv)"
                         + (f", and {len(absent) - 1} more" if len(absent) > 1 else ""))
    camera = camera_of(platform, data_dir)
    board = board_of(platform)
    ident = np.array([r == "identification" for r in roles])
    names = fixed_names(fix)
    try:
        check_pose_set(Q[ident], platform.geometry, free_mask(fixed=names))
    except KeyError as exc:
        raise InputError(f"--fix: {exc.args[0]}") from None
    except IdentificationError as exc:
        raise InputError(f"{data_dir / 'motors.csv'}: {exc}") from None
    return _DataDir(platform, list(images), paths, Q, ident, camera, board, names)


def _per_image(images: list[str], frames: list[dict]) -> list[dict[str, Any]]:
    ok = [f.get("status") == "ok" for f in frames]
    return [{"image": name, "ok": good, "reason": f.get("reason"),
             **({"reprojection_rms_px": f["reprojection_rms_px"]} if good else {})}
            for name, f, good in zip(images, frames, ok, strict=True)]


def _refine_offline(d: _DataDir, cal, frames: list[dict], T: np.ndarray, cov: np.ndarray,
                    use: np.ndarray, val: np.ndarray, q_sigma, wanted: bool):
    """The camera refined with the geometry from the images' corners, or ``(None, why)``."""
    if not wanted:
        return None, "--no-refine-camera"
    corners = [f.get("corners_px") for f in frames]
    ident, valid = np.flatnonzero(use), np.flatnonzero(val)
    if not all(corners[i] is not None for i in ident):
        return None, "the detector gave no corners for every identification image"
    from seeprobe.devices.five_axis_sensor import per_coordinate_sigma

    n = len(corners[ident[0]])
    cv = np.array([corners[i] for i in valid], float) if valid.size and all(
        corners[i] is not None for i in valid) else None
    return refined_document(
        d.platform, d.camera, cal, d.Q[use], np.array([corners[i] for i in ident]),
        np.array([per_coordinate_sigma(frames[i]["reprojection_rms_px"], n) for i in ident]),
        cov[use], q_sigma, Qv=d.Q[val], Tv=T[val], corners_v=cv)


def calibrate_data_dir(data_dir: Path, platform_path: Path, *, method: str = "gauss-newton",
                       fix: tuple[str, ...] = (), executor=None,
                       encoder_noise_um: float = 0.0, encoder_noise_deg: float = 0.0,
                       refine_camera: bool = True,
                       on_image: Callable[[int, int], None] | None = None,
                       say: Callable[[str], None] | None = None) -> tuple[dict, dict]:
    """Calibrate from DATA_DIR (motors.csv, images, camera.yaml); returns (JSON, MODEL doc).

    The images are measured on ``executor`` (:mod:`seeprobe.execute`; default: in this
    process). ``on_image(done, total)`` is called after each image is measured,
    ``say(message)`` at each stage (the command line's progress)."""
    d = _read_data_dir(data_dir, platform_path, fix)
    frames = measure_images(d.paths, forward(d.Q, d.platform.geometry, d.platform.phi),
                            d.camera, d.board, executor, on_image)
    ok = np.array([f.get("status") == "ok" for f in frames])
    use, val = ok & d.ident, ok & ~d.ident
    (say or (lambda message: None))(
        f"identifying the geometry from {int(use.sum())} poses ({method})")
    T = np.array([pose_from_values(f) if f.get("status") == "ok" else np.eye(4) for f in frames])
    cov = np.array([f["cov"] if f.get("status") == "ok" else np.eye(6) for f in frames])
    q_sigma = (encoder_sigma(encoder_noise_um, encoder_noise_deg)
               if encoder_noise_um > 0 or encoder_noise_deg > 0 else None)
    try:
        cal = calibrate(d.platform.geometry, d.Q[use], T[use], covariance=cov[use],
                        method=method, fix=d.fixed, q_sigma=q_sigma)
    except IdentificationError as exc:
        raise InputError(f"{data_dir}: after {int((~ok).sum())} failed images: {exc}") from None
    doc: dict[str, Any] = {"calibration": two_step_document(cal),
                           "images": _per_image(d.images, frames)}
    if val.any():
        doc["calibration"]["validation"] = validation_errors(
            T[val], d.Q[val], d.platform.geometry, d.platform.phi, cal.result.phi)
    refined, ref = _refine_offline(d, cal, frames, T, cov, use, val, q_sigma, refine_camera)
    counts = {"source": str(data_dir), "n_images": len(d.paths), "n_failed": int((~ok).sum())}
    doc["calibration"] = with_refined(doc["calibration"], refined, ref)
    if refined is None:
        section = calibration_section(cal.result, cal.parameters, **counts)
        camera_doc = d.camera.to_dict()
    else:
        section = calibration_section(ref.result, refined["parameters"], **counts,
                                      method="refined-camera")
        # the joint covariance: geometry and the refined intrinsics (reported units)
        section["covariance"] = {"parameters": list(ref.names),
                                 "matrix": ref.covariance_report().tolist()}
        camera_doc = refined["camera"]
    if "validation" in doc["calibration"]:
        section["validation"] = doc["calibration"]["validation"]
    return doc, model_document(d.platform, section, camera_doc)


def predict_pose(model: Path, motors: Path) -> list[dict[str, Any]]:
    """``T_cam_target`` (``R``, ``t_mm``, and ``u_*`` from the model's covariance when it
    has one) the model predicts for each row of motors.csv."""
    platform = load_platform(model)
    images, Q, _ = read_motors_csv(motors, need_image=False)
    T = forward(Q, platform.geometry, platform.phi)
    std = predicted_pose_std(Q, platform.geometry, platform.phi,
                             (platform.calibration or {}).get("covariance"))
    out = []
    for i, (name, Ti) in enumerate(zip(images, T, strict=True)):
        row: dict[str, Any] = {"R": Ti[:3, :3].tolist(), "t_mm": Ti[:3, 3].tolist()}
        if std is not None:  # from the model's (joint) covariance: the prediction's own
            row.update({f"u_{c}": float(v) for c, v in zip(POSE_COLUMNS, std[i], strict=True)})
        if name is not None:
            row = {"image": name, **row}
        out.append(row)
    return out
