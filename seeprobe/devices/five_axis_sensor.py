"""Measuring ``T_cam_target`` of the five-axis platform's checkerboard, one frame at a time.

Three sensors behind one call, ``measure(T_true, T_prior, rng) -> frame dict``:

- ``ideal``: the true pose plus Gaussian noise of the given standard deviations;
- ``corners``: the board's corners projected through the camera model with the true pose,
  plus Gaussian pixel noise (matched to what the image pipeline achieves), then PnP;
- ``camera``: a synthetic image (anti-aliasing, sensor noise, thin-lens depth of field about
  the best-focus distance) rendered with the true pose, the checkerboard found in it and its
  pose estimated, the model's pose as the prior that fixes the labelling.

Only the region of interest around the prior's board is rendered and searched (a crop is the
same camera with its principal point shifted), which keeps image mode fast; the margin covers
far more than any model error.

Every frame carries the pose (``t_*_mm``, rotation vector ``r*_deg``), its random standard
uncertainties ``u_*`` from the PnP Jacobian (corner noise sqrt(SSR / (2N - 6)) over the 2N
coordinates, :func:`per_coordinate_sigma`), the systematic ones ``us_*`` from the camera's
intrinsics covariance when the camera states one
(:func:`seeprobe.vision.target_pose.systematic_pose_covariance`), the reprojection RMS,
and the 6×6 covariance of ``[t (mm), δ (rad)]`` with ``R = exp([δ]×)·R_est`` (the
residual convention of the identification) under ``cov``.
The PnP and the labelling are seeprobe's one solver,
:func:`seeprobe.vision.target_pose.pose_from_corners`, in every mode.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from seeprobe.conventions.pose import pose_values
from seeprobe.vision.boards import CheckerboardSpec
from seeprobe.vision.camera_model import CameraModel
from seeprobe.vision.target_pose import estimate_target_pose, pose_from_corners


def pose_covariance(
    camera: CameraModel, obj: np.ndarray, T: np.ndarray, sigma_px: float
) -> np.ndarray:
    """Covariance of ``[t (mm), δ (rad)]`` of a PnP pose: ``σ²·(AᵀA)⁻¹``, A = ∂px/∂[t, δ].

    A is ``cv2.projectPoints``' own Jacobian for the points turned by R and projected with
    rvec 0, where its Rodrigues derivative is that of ``R = exp([δ]×)·R``."""
    _, J = cv2.projectPoints(obj @ T[:3, :3].T, np.zeros(3), T[:3, 3], camera.camera_matrix,
                             camera.dist_coeffs)
    A = np.hstack([J[:, 3:6], J[:, :3]])
    return sigma_px**2 * np.linalg.inv(A.T @ A)


def _pose_frame(res, camera: CameraModel, board: CheckerboardSpec, extra: dict | None = None,
                sigma_floor_px: float = 1e-6) -> dict:
    """The frame of a :class:`seeprobe.vision.target_pose.TargetPose` (seeprobe's one PnP and
    labelling chooser): the pose with its identification covariance (see the module)."""
    if not res.ok:
        return failed_frame(res.error or "no board found")
    T = res.T_cam_target
    rms = float(res.reprojection_rms_px)
    obj = board.object_points()
    sigma = max(per_coordinate_sigma(rms, len(obj)), sigma_floor_px)
    stated = bool(camera.intrinsics_covariance()[0])  # us_ only where the camera states one
    return _frame(T, pose_covariance(camera, obj, T, sigma), rms, extra,
                  cov_systematic=res.covariance_systematic if stated else None)


def per_coordinate_sigma(rms_px: float, n_points: int) -> float:
    """Per-coordinate pixel σ of a PnP fit from its per-corner (Euclidean) RMS.

    ``rms_px² = SSR/N`` over N corners, each with two coordinates; six pose parameters are
    fitted, so ``σ² = SSR/(2N − 6) = rms²·N/(2N − 6)``.

    Examples
    --------
    >>> round(per_coordinate_sigma(1.0, 196), 4)
    0.7126
    """
    return float(rms_px * np.sqrt(n_points / max(2 * n_points - 6, 1)))


def _frame(T: np.ndarray, cov: np.ndarray, rms_px: float, extra: dict | None = None,
           cov_systematic: np.ndarray | None = None) -> dict:
    values = pose_values(T)
    u = np.sqrt(np.diag(cov))
    values.update(_std_columns("u_", u[:3], u[3:]))
    if cov_systematic is not None:  # on [rotvec, t] (target_pose's order)
        us = np.sqrt(np.maximum(np.diag(cov_systematic), 0.0))
        values.update(_std_columns("us_", us[3:], us[:3]))
    values["reprojection_rms_px"] = rms_px
    return {"status": "ok", "reason": None, **values, "cov": cov.tolist(), **(extra or {})}


def _std_columns(prefix: str, t_mm: np.ndarray, r_rad: np.ndarray) -> dict[str, float]:
    """``{prefix}t_x_mm`` .. and ``{prefix}rx_deg`` .. of standard uncertainties."""
    return {**{f"{prefix}t_{a}_mm": float(v) for a, v in zip("xyz", t_mm, strict=True)},
            **{f"{prefix}r{a}_deg": float(np.degrees(v)) for a, v in zip("xyz", r_rad, strict=True)}}


def failed_frame(reason: str) -> dict[str, Any]:
    return {"status": "failed", "reason": reason}


@dataclass(frozen=True)
class IdealPoseSensor:
    """True pose plus Gaussian noise: σ of t (mm, per camera axis) and of δ (rad)."""

    sigma_t_mm: tuple[float, float, float] = (0.0003, 0.0003, 0.0015)
    sigma_r_rad: float = 5e-6

    def measure(self, T_true: np.ndarray, T_prior: np.ndarray, rng: np.random.Generator) -> dict:
        T = T_true.copy()
        T[:3, 3] += rng.normal(size=3) * np.asarray(self.sigma_t_mm)
        T[:3, :3] = Rotation.from_rotvec(rng.normal(size=3) * self.sigma_r_rad).as_matrix() @ T[:3, :3]
        cov = np.diag([*(np.asarray(self.sigma_t_mm) ** 2), *([self.sigma_r_rad**2] * 3)])
        return _frame(T, cov, 0.0)

    def describe(self) -> dict[str, Any]:
        return {"sensor": "ideal", "sigma_t_mm": list(self.sigma_t_mm),
                "sigma_r_rad": self.sigma_r_rad}


@dataclass(frozen=True)
class CornerPoseSensor:
    """Projected corners with Gaussian pixel noise, then PnP from the prior."""

    camera: CameraModel
    board: CheckerboardSpec
    sigma_px: float = 0.02
    true_camera: CameraModel | None = None  # renders; ``camera`` (the file's) solves
    true_object_points: np.ndarray | None = None  # the printed corners (scale, bow)

    def measure(self, T_true: np.ndarray, T_prior: np.ndarray, rng: np.random.Generator) -> dict:
        obj = self.board.object_points()
        true_obj = obj if self.true_object_points is None else self.true_object_points
        px = (self.true_camera or self.camera).project(true_obj, T_true)
        if np.any(px < 0) or np.any(px > np.subtract(self.camera.image_size or np.inf, 1)):
            return failed_frame("board partly outside the image")
        px = px + rng.normal(size=px.shape) * self.sigma_px
        res = pose_from_corners(px, self.camera, self.board, prior=(T_prior[:3, :3],
                                                                   T_prior[:3, 3]),
                                detector="corners")
        return _pose_frame(res, self.camera, self.board, {"corners_px": px.tolist()})

    def describe(self) -> dict[str, Any]:
        return {"sensor": "corners", "sigma_px": self.sigma_px, "board": self.board.spec(),
                "camera": self.camera.to_dict()}


@dataclass(frozen=True)
class ImagePoseSensor:
    """Render the board with the true pose, detect it, estimate its pose.

    Parameters
    ----------
    noise_sigma : sensor noise, grey levels.
    blur_sigma_px : optics blur.
    focus_distance_mm : best-focus distance along the optical axis (thin lens).
    aperture_mm : entrance pupil (depth of field strength).
    roi_margin_px : margin around the prior's board in the rendered/searched crop.
    """

    camera: CameraModel
    board: CheckerboardSpec
    noise_sigma: float = 2.0
    blur_sigma_px: float = 0.0
    focus_distance_mm: float | None = 200.0
    aperture_mm: float = 4.0
    roi_margin_px: int = 24
    supersample: int = 1  # the renderer biases corners by ~0.03 px at 2 (see report)
    true_camera: CameraModel | None = None  # renders; ``camera`` (the file's) solves
    true_board: CheckerboardSpec | None = None  # the printed board (its scale); flat

    def crop(self, T_prior: np.ndarray) -> tuple[int, int, int, int] | None:
        """``(u0, v0, w, h)`` of the region of interest around the prior's board."""
        from seeprobe.vision.synthetic import checkerboard_texture

        outline = checkerboard_texture(self.board, margin_mm=self.board.pitch_mm,
                                       texels_per_square=4).corners_mm()
        px = self.camera.project(outline, T_prior)
        lo = np.maximum(np.floor(px.min(axis=0)) - self.roi_margin_px, 0)
        hi = np.minimum(np.ceil(px.max(axis=0)) + self.roi_margin_px, self.camera.image_size)
        u0, v0, u1, v1 = (int(v) for v in (*lo, *hi))
        if u1 - u0 < 32 or v1 - v0 < 32:
            return None
        return u0, v0, u1 - u0, v1 - v0

    def effects(self):
        """The renderer's image effects (``RenderEffects``) of this sensor."""
        from seeprobe.vision.synthetic import RenderEffects

        return RenderEffects(supersample=self.supersample, noise_sigma=self.noise_sigma,
                             blur_sigma_px=self.blur_sigma_px,
                             focus_distance_mm=self.focus_distance_mm,
                             aperture_mm=self.aperture_mm if self.focus_distance_mm else 0.0)

    def render(self, T_true: np.ndarray, T_prior: np.ndarray, rng: np.random.Generator,
               ) -> tuple[np.ndarray, CameraModel, tuple[int, int]]:
        """The crop image, the crop's camera and its offset in the full image."""
        from seeprobe.vision.synthetic import render

        roi = self.crop(T_prior)
        if roi is None:
            raise ValueError("board outside the image")
        u0, v0, w, h = roi
        cam = _crop_camera(self.camera, u0, v0, w, h)
        render_cam = _crop_camera(self.true_camera or self.camera, u0, v0, w, h)
        img = render(render_cam, [self._printed_layer(T_true)], self.effects(), rng=rng)
        return img, cam, (u0, v0)

    def _printed_layer(self, T_true: np.ndarray):
        """The printed board (the true rig's, its print scale) at its true pose."""
        from seeprobe.vision.synthetic import PlanarLayer, checkerboard_texture

        printed = self.true_board or self.board
        return PlanarLayer(checkerboard_texture(printed, margin_mm=printed.pitch_mm), T_true)

    def full_frame(self, T_true: np.ndarray, T_prior: np.ndarray, rng: np.random.Generator,
                   rng_outside: np.random.Generator) -> np.ndarray:
        """The whole camera image of a frame :meth:`measure` measures with ``rng``: the crop
        it rendered, byte for byte, at its place in a full frame of the same true rig (true
        camera, printed board) whose pixels outside the crop have their own noise
        (``rng_outside``). A frame whose board left the image is the full frame alone."""
        from seeprobe.vision.synthetic import render

        image = render(self.true_camera or self.camera, [self._printed_layer(T_true)],
                       self.effects(), rng=rng_outside)
        try:
            crop, _, (u0, v0) = self.render(T_true, T_prior, rng)
        except ValueError:
            return image
        h, w = crop.shape[:2]
        image[v0:v0 + h, u0:u0 + w] = crop
        return image

    def measure(self, T_true: np.ndarray, T_prior: np.ndarray, rng: np.random.Generator) -> dict:
        try:
            img, cam, (u0, v0) = self.render(T_true, T_prior, rng)
        except ValueError as exc:
            return failed_frame(str(exc))
        return measure_image(img, cam, self.board, T_prior, offset=(u0, v0))

    def describe(self) -> dict[str, Any]:
        return {"sensor": "camera", "noise_sigma": self.noise_sigma,
                "blur_sigma_px": self.blur_sigma_px, "focus_distance_mm": self.focus_distance_mm,
                "aperture_mm": self.aperture_mm, "roi_margin_px": self.roi_margin_px,
                "board": self.board.spec(), "camera": self.camera.to_dict()}


def _crop_camera(camera: CameraModel, u0: int, v0: int, w: int, h: int) -> CameraModel:
    """The same camera seen through a crop at ``(u0, v0)``: its principal point shifted (its
    stated uncertainty kept: the crop is the same calibration)."""
    K = camera.camera_matrix.copy()
    K[:2, 2] -= (u0, v0)
    return dataclasses.replace(camera, camera_matrix=K, image_size=(w, h))


def measure_image(image: np.ndarray, camera: CameraModel, board: CheckerboardSpec,
                  T_prior: np.ndarray, *, offset: tuple[int, int] = (0, 0)) -> dict:
    """Pose of the board in one image (``camera`` is the image's camera; ``offset`` its place
    in the full frame, reported corners are in full-frame pixels)."""
    res = estimate_target_pose(image, camera, board, detector="robust",
                               prior=(T_prior[:3, :3], T_prior[:3, 3]))
    extra: dict[str, Any] = {"roi_u0_px": offset[0], "roi_v0_px": offset[1]}
    if res.ok and res.corners_px is not None:  # full-frame pixels: what a camera refinement needs
        extra["corners_px"] = (np.asarray(res.corners_px, float).reshape(-1, 2)
                               + np.asarray(offset, float)).tolist()
    return _pose_frame(res, camera, board, extra, sigma_floor_px=1e-4)
