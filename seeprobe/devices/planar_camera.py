"""Camera-based planar sensors for the simulated robots: ``measurement: camera | corners``.

``camera``: every frame is rendered by the synthetic camera (the map's sheet with its
corner markers, the robot's markers ``marker_height_mm`` above it at the true pose, noise,
blur) and measured by :class:`seeprobe.vision.aruco_map.MapTracker` exactly as a real image
would be. ``corners``: the marker corners are projected (``cv2.projectPoints``) and given
the noise the edge-line fits give them in rendered frames (each side's line shifted and
tilted, :data:`EDGE_NOISE_PX_PER_GREY`), then go
through the same tracking geometry (PnP, rays at marker height) — fast, for long runs;
it does not model occlusion (a robot plate over a corner marker), ``camera`` does.

The camera hangs ``distance_mm`` above the sheet centre, tilted by a fixed 1.0°/0.7°
(no real camera is square to the sheet), long image side along the long sheet side.

The simulated rig has the errors a real one has, as far as its files declare them
(:class:`RigErrors`, drawn once per run from the run seed, so every executor worker renders
the same rig): a true camera off the declared one by a draw from its intrinsics covariance
(CAMERA.yaml ``std`` / ``covariance``), a sheet printed at a true scale off by a draw from
MAP.yaml ``print_scale_std``, robot markers at a true height off by a draw from
``robot.marker_height_std_mm``, and in ``corners`` mode a localisation bias of every marker
corner from the tracker's ``corner_bias_px`` (``camera`` mode has the renderer's own). Frames
are made with the true rig and measured with the declared camera and map, so the stored
``us_*`` (systematic) columns state an error the run really contains.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from seeprobe.vision.aruco_map import ArucoMap, MapTracker, load_map, marker_corners_local
from seeprobe.vision.camera_model import CameraModel, load_camera
from seeprobe.vision.synthetic import (
    RenderEffects,
    overhead_camera_pose,
    robot_layers,
    sheet_layers,
    synthetic_camera,
)

__all__ = ["CameraPlanarSensor", "RigErrors", "draw_rig_errors", "make_planar_sensor",
           "prepared_planar_sensor", "measure_frame", "EDGE_NOISE_PX_PER_GREY"]

#: Scatter of one sub-pixel edge point (one profile across a marker border) per grey level
#: of image noise, as MapTracker's edge fits measure it on renders of the NXT scene
#: (0.011 px per grey level with and without 0.5 px blur); the corners then inherit it
#: through the line fits, correlated, as in real images.
EDGE_NOISE_PX_PER_GREY = 0.011
CAMERA_TILT_DEG = (1.0, -0.7)


def _camera_model(camera: dict[str, Any], base_dir: Path) -> CameraModel:
    size = tuple(int(v) for v in camera.get("image_size") or (1920, 1080))
    if camera.get("calibration"):
        path = Path(base_dir) / camera["calibration"]
        model = load_camera(path)  # ValueError names file and field
        # a file without a size: the protocol's (its stated uncertainty, covariance too, kept)
        return model if model.image_size is not None else replace(model, image_size=size)
    return CameraModel.from_focal(float(camera.get("focal_px", 1500.0)), size,
                                  dist_coeffs=camera.get("dist_coeffs") or (0, 0, 0, 0, 0))


@dataclass(frozen=True, eq=False)
class RigErrors:
    """How the simulated rig truly differs from what its files declare (one draw per run).

    Attributes
    ----------
    intrinsics : dict
        True minus declared intrinsics (px; 1 for distortion), the declared covariance's
        parameters only.
    print_scale : float
        Relative scale error of the printed sheet (about the map origin).
    marker_height_mm : float
        True minus declared height of the robot markers.
    corner_bias_px : dict
        ``{marker id: (4, 2) px}``: every corner's localisation bias (``corners`` mode).
    """

    intrinsics: dict[str, float]
    print_scale: float
    marker_height_mm: float
    corner_bias_px: dict[int, np.ndarray]

    def true_camera(self, declared: CameraModel) -> CameraModel:
        return declared.shifted(self.intrinsics)

    def true_map(self, declared: ArucoMap) -> ArucoMap:
        """The sheet as printed (scaled about the map origin), the markers' true height."""
        k = 1.0 + self.print_scale
        size = declared.sheet_size_mm
        robot = declared.robot
        return replace(
            declared, corner_markers={i: (k * x, k * y) for i, (x, y) in
                                      declared.corner_markers.items()},
            corner_marker_length_mm=k * declared.corner_marker_length_mm,
            sheet_size_mm=None if size is None else tuple(k * v for v in size),
            sheet_origin_mm=tuple(k * v for v in declared.sheet_origin_mm),
            robot=replace(robot, marker_height_mm=max(
                robot.marker_height_mm + self.marker_height_mm, 0.0)))

    def to_dict(self) -> dict[str, Any]:
        return {"intrinsics_true_minus_declared": self.intrinsics,
                "print_scale_error": self.print_scale,
                "marker_height_error_mm": self.marker_height_mm,
                "corner_bias_px": {str(i): b.tolist() for i, b in self.corner_bias_px.items()}}


def draw_rig_errors(aruco_map: ArucoMap, camera: CameraModel, corner_bias_px: float,
                    seed: int) -> RigErrors:
    """One run's :class:`RigErrors` from the declared uncertainties, drawn from the run's
    own stream (``SeedSequence([seed, 0x51A7])``), never the per-step seeds.

    Examples
    --------
    >>> from seeprobe.vision.aruco_map import RobotMarkers
    >>> amap = ArucoMap("DICT_4X4_50", {0: (0, 0), 1: (500, 0)}, 40.0, RobotMarkers(10, 30.0))
    >>> cam = CameraModel.from_focal(1500.0, (1920, 1080))  # no std: an exact camera
    >>> a = draw_rig_errors(amap, cam, 0.01, 7)
    >>> a.intrinsics, sorted(a.corner_bias_px)
    ({}, [0, 1, 10])
    >>> a.to_dict() == draw_rig_errors(amap, cam, 0.01, 7).to_dict()  # the run's rig
    True
    """
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x51A7]))
    intrinsics = camera.draw_intrinsics_error(rng)
    robot = aruco_map.robot
    ids = [*aruco_map.corner_markers, *robot.ids]
    return RigErrors(
        intrinsics,
        float(rng.normal(0.0, aruco_map.print_scale_std)),
        float(rng.normal(0.0, robot.marker_height_std_mm)),
        {int(i): rng.normal(0.0, corner_bias_px, (4, 2)) for i in ids})


def _planar(x: float, y: float, theta_deg: float) -> np.ndarray:
    t = np.deg2rad(theta_deg)
    return np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]]), np.array([x, y])


class CameraPlanarSensor:
    """A :class:`seeprobe.devices.planar.PlanarSensor` that measures through a camera model.

    Parameters
    ----------
    mode : {"camera", "corners"}
    aruco_map : ArucoMap
    camera : CameraModel
        The declared camera (what the tracker measures with).
    distance_mm, noise_sigma, blur_sigma_px : float
        Camera height above the sheet, image noise (grey levels), optical blur (px).
    rig_seed : int or None
        The run seed the rig's true errors are drawn from (:func:`draw_rig_errors`);
        ``None``: a rig exactly as declared (for tests of the tracking geometry alone).
    """

    def __init__(self, mode: str, aruco_map: ArucoMap, camera: CameraModel,
                 distance_mm: float = 1100.0, noise_sigma: float = 2.0,
                 blur_sigma_px: float = 0.0, rig_seed: int | None = None) -> None:
        if mode not in ("camera", "corners"):
            raise ValueError(f"measurement: expected camera or corners, got {mode!r}")
        if aruco_map.robot is None:
            raise ValueError(f"{aruco_map.path}: robot: missing (nothing to track)")
        self.mode = mode
        self.map = aruco_map
        self.camera = camera
        self.distance_mm = float(distance_mm)
        self.noise_sigma = float(noise_sigma)
        self.blur_sigma_px = float(blur_sigma_px)
        self.T_cam_map = overhead_camera_pose(aruco_map, camera, distance_mm, CAMERA_TILT_DEG)
        self.tracker = MapTracker(aruco_map, camera, refine="edges")
        # camera mode: the renderer's own corner bias, none added
        bias_px = self.tracker.corner_bias_px if mode == "corners" else 0.0
        self.rig = None if rig_seed is None else draw_rig_errors(aruco_map, camera, bias_px,
                                                                 rig_seed)
        # frames are made with the true rig, measured with the declared one
        self.true_camera = camera if self.rig is None else self.rig.true_camera(camera)
        self.true_map = aruco_map if self.rig is None else self.rig.true_map(aruco_map)
        w, h = camera.image_size
        for mid in aruco_map.corner_markers:
            px = self._project(self.true_map.corner_object_points(mid))
            if not self._inside(px):
                raise ValueError(
                    f"camera: corner marker {mid} of {aruco_map.path} is outside the "
                    f"{w}x{h} image at distance_mm={distance_mm:g} (focal "
                    f"{camera.fx:.0f} px): increase distance_mm or lower focal_px")
        self.effects = RenderEffects(supersample=2, noise_sigma=self.noise_sigma,
                                     blur_sigma_px=self.blur_sigma_px)
        self._synthetic = None
        self._base = None

    # -- PlanarSensor --------------------------------------------------------------------
    def measure(self, pose_true: tuple[float, float, float], n_frames: int,
                rng: np.random.Generator) -> list[dict[str, Any]]:
        """One dict per frame: status, reason, x_mm, y_mm, theta_deg, u_* (map frame)."""
        corners_true = self._robot_corner_pixels(pose_true)
        outside = [mid for mid, px in corners_true.items() if not self._inside(px)]
        if outside:
            reason = (f"robot marker {outside[0]} outside the image at pose "
                      f"({pose_true[0]:.1f}, {pose_true[1]:.1f}, {pose_true[2]:.1f})")
            return [{"status": "failed", "reason": reason} for _ in range(n_frames)]
        frames = []
        for _ in range(n_frames):
            result = (self._measure_image(pose_true, rng) if self.mode == "camera"
                      else self._measure_corners(corners_true, rng))
            if not result.ok:
                frames.append({"status": "failed", "reason": result.error})
                continue
            frame = {"status": "ok", "reason": None, "x_mm": result.x_mm, "y_mm": result.y_mm,
                     "theta_deg": result.theta_deg}
            # DESIGN.md: u_ is the random part of the frame, us_ the systematic part common
            # to the run (camera calibration, print scale, marker height)
            for part, prefix in ((result.u_random, "u_"), (result.u_systematic, "us_")):
                if part is not None:
                    frame.update({prefix + col: float(v) for col, v in
                                  zip(("x_mm", "y_mm", "theta_deg"), part, strict=True)})
            frames.append(frame)
        return frames

    def describe(self) -> dict[str, Any]:
        cam = self.camera
        doc = {
            "sensor": self.mode,
            "camera": cam.to_dict() | {"rms_px": cam.rms_px},
            "rig_errors": None if self.rig is None else self.rig.to_dict(),
            "distance_mm": self.distance_mm,
            "camera_tilt_deg": list(CAMERA_TILT_DEG),
            "T_cam_map": self.T_cam_map.tolist(),
            "map": self.map.to_dict(),
            "noise_sigma": self.noise_sigma,
            "blur_sigma_px": self.blur_sigma_px,
            "tracker": "MapTracker(refine=edges): edge-line corners, IPPE + least-squares sheet "
                       "pose, rays at marker height; u_* (random) from the PnP Jacobian, us_* "
                       "(systematic) from the camera's std/covariance, print scale, marker "
                       "height, corner bias; frames made with the true rig (rig_errors)",
        }
        if self.mode == "corners":
            doc["edge_noise_px_per_grey"] = EDGE_NOISE_PX_PER_GREY
        else:
            doc["render"] = self.effects.to_dict()
        return doc

    # -- internals -----------------------------------------------------------------------
    def _inside(self, px: np.ndarray, margin: float = 2.0) -> bool:
        return bool(np.all(np.isfinite(px)) and np.all(px >= margin)
                    and np.all(px <= np.subtract(self.camera.image_size, 1 + margin)))

    def _project(self, points_mm: np.ndarray) -> np.ndarray:
        """Where the true camera images map points (N, 3) mm: pixels (N, 2)."""
        return self.true_camera.project(points_mm, self.T_cam_map)

    def _robot_corner_pixels(self, pose: tuple[float, float, float]) -> dict[int, np.ndarray]:
        robot = self.true_map.robot
        R, t = _planar(*pose)
        ox, oy = robot.origin_offset_mm
        origin_marker = t - R @ [ox, oy]
        centres = {robot.origin_marker: origin_marker}
        if robot.front_marker is not None:
            centres[robot.front_marker] = origin_marker + R @ np.asarray(robot.front_offset)
        local = marker_corners_local(robot.marker_length_mm)
        return {mid: self._project(np.column_stack([local @ R.T + c,
                                                    np.full(4, robot.marker_height_mm)]))
                for mid, c in centres.items()}

    def prepare(self) -> None:
        """Draw the static scene (the sheet) once; the frames draw only the robot on it."""
        if self._synthetic is None:
            self._synthetic = synthetic_camera(self.true_camera, self.effects.supersample)
            self._base = self._synthetic.paint(sheet_layers(self.true_map, self.T_cam_map),
                                               self._synthetic.blank_canvas())

    def render_frame(self, pose: tuple[float, float, float], rng: np.random.Generator
                     ) -> np.ndarray:
        """The camera's image (uint8 grey) of the sheet with the robot at ``pose`` (map
        frame: x_mm, y_mm, theta_deg); the frames ``camera`` mode measures."""
        self.prepare()
        return self._synthetic.render(robot_layers(self.true_map, self.T_cam_map, pose),
                                      self.effects, rng, base=self._base)

    def _measure_image(self, pose, rng):
        return self.tracker.track(self.render_frame(pose, rng), name=None)

    def _noisy_corners(self, px: np.ndarray, rng: np.random.Generator
                       ) -> tuple[np.ndarray, np.ndarray]:
        """Corners (4, 2) moved as the edge-line fit moves them, and the points per side.

        Each side's line gets a random offset and tilt from ``n`` edge points of scatter
        ``sigma_e``, and a corner moves with both of its lines (correlated corners, as the
        tracker measures them)."""
        sigma_e = EDGE_NOISE_PX_PER_GREY * self.noise_sigma
        out = px.copy()
        centre = px.mean(axis=0)
        disp_start, disp_end, normals, counts = [], [], [], []
        for s in range(4):
            p0, p1 = px[s], px[(s + 1) % 4]
            length = float(np.linalg.norm(p1 - p0))
            u = (p1 - p0) / length
            nrm = np.array([u[1], -u[0]])
            if nrm @ ((p0 + p1) / 2 - centre) < 0:
                nrm = -nrm
            n = max(int(length - 9.0), 4)  # profiles along the side (corners excluded)
            span = max(length - 9.0, 4.0)
            offset = rng.normal(0.0, sigma_e / np.sqrt(n)) if sigma_e > 0 else 0.0
            tilt = rng.normal(0.0, sigma_e * np.sqrt(12.0 / n) / span) if sigma_e > 0 else 0.0
            disp_start.append(offset - tilt * length / 2)
            disp_end.append(offset + tilt * length / 2)
            normals.append(nrm)
            counts.append(n)
        for s in range(4):
            out[s] += disp_start[s] * normals[s] + disp_end[s - 1] * normals[s - 1]
        return out, np.asarray(counts, dtype=float)

    def _measure_corners(self, robot_px: dict[int, np.ndarray], rng):
        corners, noise = {}, {}
        sigma_e = EDGE_NOISE_PX_PER_GREY * self.noise_sigma
        items = [(mid, self._project(self.true_map.corner_object_points(mid)))
                 for mid in self.map.corner_markers] + list(robot_px.items())
        for mid, px in items:
            if self.rig is not None:
                px = px + self.rig.corner_bias_px[mid]
            corners[mid], counts = self._noisy_corners(px, rng)
            noise[mid] = (sigma_e, counts)
        return self.tracker.pose_from_corners(corners, edge_noise=noise if sigma_e > 0 else None)


def make_planar_sensor(measurement: str, camera: dict[str, Any], base_dir: Path,
                       rig_seed: int | None = None) -> CameraPlanarSensor:
    """The ``camera`` or ``corners`` sensor for a protocol's ``camera`` section; a run
    passes its seed as ``rig_seed`` (the rig's true errors, :func:`draw_rig_errors`).

    Raises
    ------
    ValueError
        ``"camera.<field>: ..."`` for a missing map, an unsupported driver, a camera or map
        file that cannot be read, or a sheet that does not fit in the image.
    """
    camera = camera or {}
    driver = camera.get("driver", "synthetic")
    if driver != "synthetic":
        raise ValueError(f"camera.driver: measurement {measurement!r} with simulated devices "
                         f"renders its frames; use driver: synthetic (got {driver!r})")
    if not camera.get("map"):
        raise ValueError(f"camera.map: measurement {measurement!r} needs a MAP.yaml")
    try:
        aruco_map = load_map(Path(base_dir) / camera["map"])
    except ValueError as exc:
        raise ValueError(f"camera.map: {exc}") from None
    try:
        model = _camera_model(camera, Path(base_dir))
    except ValueError as exc:
        raise ValueError(f"camera.calibration: {exc}") from None
    return CameraPlanarSensor(measurement, aruco_map, model,
                              distance_mm=float(camera.get("distance_mm", 1100.0)),
                              noise_sigma=float(camera.get("noise_sigma", 2.0)),
                              blur_sigma_px=float(camera.get("blur_sigma_px", 0.0)),
                              rig_seed=rig_seed)


# -- rendered frames as executor jobs (seeprobe.execute): a worker imports only this module --
def prepared_planar_sensor(measurement: str, camera: dict[str, Any], base_dir: Path,
                           rig_seed: int | None = None) -> CameraPlanarSensor:
    """A worker's sensor (a job context): built (the same rig as every worker's: drawn
    from ``rig_seed``), its static scene drawn once."""
    sensor = make_planar_sensor(measurement, camera, base_dir, rig_seed)
    sensor.prepare()
    return sensor


def measure_frame(sensor: CameraPlanarSensor, pose: tuple[float, float, float],
                  seed: np.random.SeedSequence) -> dict[str, Any]:
    """One rendered frame's measurement (an executor job; ``sensor`` is the context)."""
    return sensor.measure(pose, 1, np.random.default_rng(seed))[0]
