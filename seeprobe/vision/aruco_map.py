"""ArUco map tracking: a robot's (x, y, heading) on a sheet carrying corner markers.

Map frame (MAP.yaml): x right, y up on the sheet, z = x × y out of the sheet toward the
camera; lengths in mm. Corner markers are printed upright (top edge toward +y), so a
marker's OpenCV corner 0 (top-left) lies at ``centre + (-L/2, +L/2)``. Robot markers sit on
a plane ``marker_height_mm`` above the sheet and are printed upright in the robot frame
(x = heading, y = left).

With a camera calibration (:class:`MapTracker` with ``camera``):

1. detect markers (``cv2.aruco.ArucoDetector``), then refine every marker's four corners by
   fitting straight lines to sub-pixel edge points along its whole border — in undistorted
   (normalised) coordinates, where the printed edges are straight — and intersecting them
   (:func:`detect_map_markers`, :func:`refine_markers`);
2. pose ``T_cam_map`` of the sheet plane from all corner-marker corners (both IPPE
   solutions, each refined by seeprobe's one PnP solver to the least-squares optimum;
   :func:`sheet_pose`);
3. intersect the rays of the robot-marker corners with the plane ``z = marker_height_mm``
   (the parallax the NXT study could not correct); marker centres are the means of the
   four intersected corners (float, never truncated; :func:`robot_on_plane`);
4. heading = direction origin→front marker, counter-clockwise from map +x (one-marker
   objects: the marker's own x axis); robot origin = origin-marker centre + ``origin_offset_mm``
   rotated into the heading;
5. standard uncertainties ``u_x_mm, u_y_mm, u_theta_deg``: every marker's corner covariance
   from the scatter of its edge points about the fitted lines (corners of one marker are
   correlated: a whole side shifts; :func:`corner_covariances`), carried through the PnP
   Jacobian and the ray intersection (:func:`pose_sensitivity`); scaled up if the sheet's
   PnP residuals are larger (a type-B input for the GUM budget; matches the observed
   scatter within ~±20 % on renders) -- the random part ``u_random_*``; the systematic
   part ``u_systematic_*`` (common to every image of that camera and map) from the
   camera's intrinsics covariance (CAMERA.yaml ``covariance:`` / ``std:``), the sheet's
   print scale (MAP.yaml ``print_scale_std``, default :data:`DEFAULT_PRINT_SCALE_STD`),
   the marker-height tolerance (``robot.marker_height_std_mm``, default
   :data:`DEFAULT_MARKER_HEIGHT_STD_MM`) and a corner localisation bias, propagated to
   first order through the undistortion (implicit-function theorem), the sheet PnP and
   the rays (:func:`systematic_part`; it equals re-solving the whole pipeline with each
   input moved, which the tests check); ``u_*`` is their combination.

Each step is a pure function returning a frozen result (NaN-filled when degenerate);
:class:`MapTracker` holds only what every image shares (map, camera, settings, the OpenCV
detector) and chains them.

Without a calibration, a homography on the sheet plane maps marker centres to the map. It
corrects neither the robot markers' height (parallax, tens of mm toward the sheet's edges)
nor the lens distortion, and no uncertainty can be stated for either: the fit residuals on
the corner markers say nothing of the distortion between them (on the NXT camera the
interior error reached 7x a residual-based u). So the answer is not ok, says why, and
carries the homography's estimate only under ``uncorrected_mm`` (x_mm, y_mm, theta_deg)
for a look, never as a measurement.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from seeprobe.conventions import jsonable, load_yaml_text, wrap_deg
from seeprobe.conventions.files import read_text
from seeprobe.vision.boards import aruco_dictionary, dictionary_name
from seeprobe.vision.camera_model import CameraModel, intrinsics_jacobian_columns
from seeprobe.vision.cbdetect import read_gray
from seeprobe.vision.target_pose import refine_pose_lm

__all__ = [
    "RobotMarkers",
    "ArucoMap",
    "load_map",
    "TrackResult",
    "MapTracker",
    "MarkerDetections",
    "SheetPose",
    "PlanePose",
    "PoseSensitivity",
    "SystematicPart",
    "detect_map_markers",
    "sheet_pose",
    "robot_on_plane",
    "pose_sensitivity",
    "normalised_sensitivity",
    "corner_covariances",
    "declared_corner_covariance",
    "residual_noise_factor",
    "systematic_part",
    "homography_pose",
    "refine_markers",
    "line_corner_covariances",
    "marker_corners_local",
    "DEFAULT_PRINT_SCALE_STD",
    "DEFAULT_MARKER_HEIGHT_STD_MM",
]

#: Relative standard uncertainty of a printed sheet's scale when MAP.yaml does not declare
#: ``print_scale_std`` (large-format prints and paper humidity: ~0.1 %; measure the printed
#: marker distances with a rule and declare it).
DEFAULT_PRINT_SCALE_STD = 1e-3
#: Standard uncertainty of ``robot.marker_height_mm`` when ``marker_height_std_mm`` is not
#: declared (a height measured with a rule on a robot's top plate).
DEFAULT_MARKER_HEIGHT_STD_MM = 1.0
#: Default corner-localisation bias (px per coordinate): on renders of the NXT scene the
#: heading error at one repeated pose was 2.3x the random u (edge scatter) and ~1.5x over a
#: run; a bias of 0.01 px per corner coordinate accounts for it. Real prints and lenses are
#: worse: declare a measured value (MapTracker(corner_bias_px=...)).
DEFAULT_CORNER_BIAS_PX = 0.01
#: Next and previous corner of a quad (TL, TR, BR, BL): side s runs from corner s to s + 1.
_NEXT, _PREV = np.array([1, 2, 3, 0]), np.array([3, 0, 1, 2])
#: ``_SIDE_ENDS[corner, side]``: -1 where the side starts at the corner, +1 where it ends.
_SIDE_ENDS = np.eye(4)[:, _NEXT] - np.eye(4)
#: The normalised camera (identity intrinsics): PnP on undistorted, normalised coordinates.
_NORMALISED = CameraModel(np.eye(3), np.zeros(5), None)


def marker_corners_local(length_mm: float) -> np.ndarray:
    """OpenCV corner order (TL, TR, BR, BL) of an upright marker centred at 0 in a y-up
    plane, shape (4, 2) mm."""
    h = length_mm / 2.0
    return np.array([[-h, h], [h, h], [h, -h], [-h, -h]], dtype=np.float64)


@dataclass(frozen=True)
class RobotMarkers:
    """The markers that a tracked object carries (the ``robot`` section of MAP.yaml).

    ``front_offset_mm`` (front-marker centre minus origin-marker centre, robot frame) is
    needed only to render the robot; tracking uses only its direction (default along x).
    """

    origin_marker: int
    marker_length_mm: float
    marker_height_mm: float = 0.0
    front_marker: int | None = None
    origin_offset_mm: tuple[float, float] = (0.0, 0.0)
    front_offset_mm: tuple[float, float] | None = None
    plate_size_mm: tuple[float, float] | None = None
    marker_height_std_mm: float = DEFAULT_MARKER_HEIGHT_STD_MM

    @property
    def front_offset(self) -> tuple[float, float]:
        if self.front_offset_mm is not None:
            return self.front_offset_mm
        return (1.75 * self.marker_length_mm, 0.0)

    @property
    def ids(self) -> tuple[int, ...]:
        return (self.origin_marker,) if self.front_marker is None else (
            self.origin_marker, self.front_marker)


@dataclass(frozen=True)
class ArucoMap:
    """A MAP.yaml: dictionary, corner markers on the sheet, the robot's markers."""

    dictionary: str
    corner_markers: Mapping[int, tuple[float, float]]
    corner_marker_length_mm: float
    robot: RobotMarkers | None = None
    sheet_size_mm: tuple[float, float] | None = None
    sheet_origin_mm: tuple[float, float] = (0.0, 0.0)
    path: str | None = None
    print_scale_std: float = DEFAULT_PRINT_SCALE_STD

    @property
    def marker_bits(self) -> int:
        """Marker side in bits, black border included (6 for 4x4 dictionaries)."""
        return aruco_dictionary(self.dictionary).markerSize + 2

    def corner_object_points(self, marker_id: int) -> np.ndarray:
        """The four corners (TL, TR, BR, BL) of a corner marker, map frame, shape (4, 3)."""
        cx, cy = self.corner_markers[marker_id]
        xy = marker_corners_local(self.corner_marker_length_mm) + [cx, cy]
        return np.column_stack([xy, np.zeros(4)])

    def sheet_extent_mm(self) -> tuple[float, float, float, float]:
        """(x0, y0, x1, y1) of the sheet: declared, or the markers' hull plus a margin."""
        if self.sheet_size_mm is not None:
            x0, y0 = self.sheet_origin_mm
            return (x0, y0, x0 + self.sheet_size_mm[0], y0 + self.sheet_size_mm[1])
        c = np.array(list(self.corner_markers.values()), dtype=float)
        m = self.corner_marker_length_mm * (0.5 + 1 / 6)
        return (c[:, 0].min() - m, c[:, 1].min() - m, c[:, 0].max() + m, c[:, 1].max() + m)

    def to_dict(self) -> dict[str, Any]:
        doc: dict[str, Any] = {
            "path": self.path,
            "dictionary": self.dictionary,
            "corner_markers": {int(k): list(v) for k, v in self.corner_markers.items()},
            "corner_marker_length_mm": self.corner_marker_length_mm,
            "sheet_size_mm": list(self.sheet_size_mm) if self.sheet_size_mm else None,
            "print_scale_std": self.print_scale_std,
        }
        if self.robot is not None:
            r = self.robot
            doc["robot"] = {
                "origin_marker": r.origin_marker, "front_marker": r.front_marker,
                "marker_length_mm": r.marker_length_mm, "marker_height_mm": r.marker_height_mm,
                "origin_offset_mm": list(r.origin_offset_mm),
                "front_offset_mm": list(r.front_offset),
                "marker_height_std_mm": r.marker_height_std_mm,
            }
        return doc


def _num(value: Any, where: str, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{where}: expected a number, got {value!r}")
    if positive and value <= 0:
        raise ValueError(f"{where}: must be positive, got {value!r}")
    if nonneg and value < 0:
        raise ValueError(f"{where}: must be >= 0, got {value!r}")
    return float(value)


def _pair(value: Any, where: str) -> tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ValueError(f"{where}: expected [x, y] in mm, got {value!r}")
    return (_num(value[0], where), _num(value[1], where))


def _int(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{where}: expected a marker id (integer >= 0), got {value!r}")
    return value


_ROBOT_KEYS = {"origin_marker", "front_marker", "marker_length_mm", "origin_offset_mm",
               "marker_height_mm", "front_offset_mm", "plate_size_mm", "marker_height_std_mm"}
_MAP_KEYS = {"dictionary", "corner_markers", "corner_marker_length_mm", "robot",
             "sheet_size_mm", "sheet_origin_mm", "title", "description", "print_scale_std"}


def load_map(path: str | Path) -> ArucoMap:
    """Load and check a MAP.yaml.

    Raises
    ------
    ValueError
        ``"FILE: field: message"`` for a missing file, bad YAML or a bad field.
    """
    path = Path(path)
    doc = load_yaml_text(read_text(path, "map file", ValueError), str(path))
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: expected a mapping with dictionary, corner_markers, ...")
    p = str(path)
    unknown = sorted(set(map(str, doc)) - _MAP_KEYS)
    if unknown:
        raise ValueError(f"{p}: {unknown[0]}: unknown field (expected one of "
                         f"{', '.join(sorted(_MAP_KEYS))})")
    for key in ("dictionary", "corner_markers", "corner_marker_length_mm"):
        if key not in doc:
            raise ValueError(f"{p}: {key}: missing")
    try:
        aruco_dictionary(str(doc["dictionary"]))
    except ValueError as exc:
        raise ValueError(f"{p}: dictionary: {exc}") from None
    dictionary = dictionary_name(str(doc["dictionary"]))
    cm = doc["corner_markers"]
    if not isinstance(cm, dict) or len(cm) < 1:
        raise ValueError(f"{p}: corner_markers: expected {{id: [x_mm, y_mm], ...}}")
    corners = {}
    for k, v in cm.items():
        mid = _int(k, f"{p}: corner_markers")
        corners[mid] = _pair(v, f"{p}: corner_markers.{mid}")
    if len(corners) < 2:
        raise ValueError(f"{p}: corner_markers: need at least 2 markers (4 usual)")
    length = _num(doc["corner_marker_length_mm"], f"{p}: corner_marker_length_mm", positive=True)
    robot = None
    if doc.get("robot") is not None:
        r = doc["robot"]
        if not isinstance(r, dict):
            raise ValueError(f"{p}: robot: expected a mapping")
        unknown = sorted(set(map(str, r)) - _ROBOT_KEYS)
        if unknown:
            raise ValueError(f"{p}: robot.{unknown[0]}: unknown field")
        for key in ("origin_marker", "marker_length_mm"):
            if key not in r:
                raise ValueError(f"{p}: robot.{key}: missing")
        origin = _int(r["origin_marker"], f"{p}: robot.origin_marker")
        front = r.get("front_marker")
        front = None if front is None else _int(front, f"{p}: robot.front_marker")
        ids = {origin} | ({front} if front is not None else set())
        if front == origin:
            raise ValueError(f"{p}: robot.front_marker: must differ from origin_marker")
        clash = ids & set(corners)
        if clash:
            raise ValueError(f"{p}: robot: marker {sorted(clash)[0]} is also a corner marker")
        fo = r.get("front_offset_mm")
        plate = r.get("plate_size_mm")
        robot = RobotMarkers(
            origin_marker=origin,
            front_marker=front,
            marker_length_mm=_num(r["marker_length_mm"], f"{p}: robot.marker_length_mm",
                                  positive=True),
            marker_height_mm=_num(r.get("marker_height_mm", 0.0), f"{p}: robot.marker_height_mm",
                                  nonneg=True),
            origin_offset_mm=_pair(r.get("origin_offset_mm", [0, 0]),
                                   f"{p}: robot.origin_offset_mm"),
            front_offset_mm=None if fo is None else _pair(fo, f"{p}: robot.front_offset_mm"),
            plate_size_mm=None if plate is None else _pair(plate, f"{p}: robot.plate_size_mm"),
            marker_height_std_mm=_num(r.get("marker_height_std_mm",
                                            DEFAULT_MARKER_HEIGHT_STD_MM),
                                      f"{p}: robot.marker_height_std_mm", nonneg=True),
        )
        if robot.front_offset_mm is not None and np.hypot(*robot.front_offset_mm) == 0:
            raise ValueError(f"{p}: robot.front_offset_mm: must not be [0, 0]")
    size = doc.get("sheet_size_mm")
    size = None if size is None else _pair(size, f"{p}: sheet_size_mm")
    origin_xy = _pair(doc.get("sheet_origin_mm", [0, 0]), f"{p}: sheet_origin_mm")
    scale_std = _num(doc.get("print_scale_std", DEFAULT_PRINT_SCALE_STD),
                     f"{p}: print_scale_std", nonneg=True)
    if scale_std >= 0.1:
        raise ValueError(f"{p}: print_scale_std: a relative std (0.001 = 0.1 %), got "
                         f"{scale_std!r}")
    return ArucoMap(dictionary, corners, length, robot, size, origin_xy, p, scale_std)


# -- results ------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrackResult:
    """One image's answer; ``to_dict`` is the JSON of ``seeprobe track``."""

    image: str | None
    ok: bool
    x_mm: float | None = None
    y_mm: float | None = None
    theta_deg: float | None = None
    error: str | None = None
    u_x_mm: float | None = None
    u_y_mm: float | None = None
    u_theta_deg: float | None = None
    method: str | None = None
    sheet_rms_px: float | None = None
    markers: dict[str, list[float]] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    u_random: tuple[float, float, float] | None = None  # x_mm, y_mm, theta_deg
    u_systematic: tuple[float, float, float] | None = None
    systematic_sources: tuple[str, ...] = ()
    uncorrected: dict[str, float] | None = None  # homography estimate without calibration

    def to_dict(self) -> dict[str, Any]:
        doc = {
            "image": self.image, "ok": self.ok, "x_mm": self.x_mm, "y_mm": self.y_mm,
            "theta_deg": self.theta_deg, "error": self.error,
            "u_x_mm": self.u_x_mm, "u_y_mm": self.u_y_mm, "u_theta_deg": self.u_theta_deg,
        }
        for part, values in (("random", self.u_random), ("systematic", self.u_systematic)):
            for k, col in enumerate(("x_mm", "y_mm", "theta_deg")):
                doc[f"u_{part}_{col}"] = None if values is None else values[k]
        doc.update({"systematic_sources": list(self.systematic_sources),
                    "method": self.method, "sheet_rms_px": self.sheet_rms_px,
                    "markers_mm": self.markers, "warnings": list(self.warnings)})
        if self.uncorrected is not None:
            doc["uncorrected_mm"] = self.uncorrected
        return doc


def _fail(image: str | None, reason: str) -> TrackResult:
    return TrackResult(image, False, error=reason)


# -- corner refinement --------------------------------------------------------------------


def _lines_tls(points: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted total-least-squares lines through point sets (..., T, 2): unit normals
    (..., 2) and offsets (...,) with ``n . p = c``."""
    wsum = np.maximum(weights.sum(axis=-1), 1e-12)
    x, y = points[..., 0], points[..., 1]
    mx, my = (x * weights).sum(axis=-1) / wsum, (y * weights).sum(axis=-1) / wsum
    dx, dy = x - mx[..., None], y - my[..., None]
    wdx, wdy = weights * dx, weights * dy
    sxx, syy, sxy = (wdx * dx).sum(axis=-1), (wdy * dy).sum(axis=-1), (wdx * dy).sum(axis=-1)
    theta = 0.5 * np.arctan2(2 * sxy, sxx - syy)  # principal axis of the scatter
    nx, ny = -np.sin(theta), np.cos(theta)
    return np.stack([nx, ny], axis=-1), nx * mx + ny * my


def refine_markers(gray: np.ndarray, corners: Sequence[np.ndarray], marker_bits: int,
                   camera: CameraModel | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Refine markers' corners (M x (4, 2) px) by fitting lines to their four outer edges.

    Sub-pixel edge points come from the signed gradient centroid (the area estimate) of
    short intensity profiles across the border — half-width 2.5x the measured edge spread,
    below half a bit so the inner bits never enter — all along each side except near the
    corners. In the last pass the points are undistorted before the line fit (printed edges
    are straight in normalised coordinates); the corners are the intersections of adjacent
    lines, returned distorted again, in pixels. All markers are processed together (one
    image lookup, one undistortion). A marker whose side is shorter than 8 px, or whose fit
    wanders off, keeps its detector corners.

    Returns
    -------
    corners : ndarray, shape (M, 4, 2)
    scatter_px : ndarray, shape (M,)
        Each marker's edge-point scatter about its fitted lines (px; NaN where the
        detector's corners were kept).
    n_points : ndarray, shape (M, 4)
        Edge points used per side.
    """
    c0 = np.asarray(corners, dtype=np.float64).reshape(-1, 4, 2)
    M = len(c0)
    if M == 0:
        return c0, np.zeros(0), np.zeros((0, 4))
    side_px = np.linalg.norm(c0[:, _NEXT] - c0, axis=2)  # (M, 4)
    usable = side_px.min(axis=1) >= 8
    bit_px = side_px.mean(axis=1) / marker_bits
    max_half = np.maximum(0.4 * bit_px, 1.5)
    half = np.minimum(2.5, max_half)  # (M,)
    step = 0.25
    centre = c0.mean(axis=1)  # (M, 2)
    work = c0.copy()
    for final in (False, True):
        stride = 1.0 if final else 3.0  # early passes only re-centre the windows
        reach = float(half.max()) + 1.0
        offsets = np.arange(-reach, reach + 1e-9, step)  # (O,)
        inside = np.abs(offsets)[None, :] <= (half + 1.0)[:, None] + 1e-9  # (M, O)
        margin = (half + 2.0)[:, None]
        p0, p1 = work, work[:, _NEXT]
        length = np.linalg.norm(p1 - p0, axis=2)  # (M, 4)
        u = (p1 - p0) / np.maximum(length, 1e-9)[..., None]
        nrm = np.stack([u[..., 1], -u[..., 0]], axis=-1)
        inward = ((nrm * ((p0 + p1) / 2 - centre[:, None, :])).sum(axis=-1) < 0)
        nrm = np.where(inward[..., None], -nrm, nrm)  # outward: black border -> white
        span = np.maximum(length - 2 * margin, 4.0)
        n_along = max(int(span.max() / stride), 4)
        t = np.linspace(0.0, 1.0, n_along)[None, None, :] * span[..., None] + margin[..., None]
        base = p0[:, :, None, :] + t[..., None] * u[:, :, None, :]  # (M, 4, T, 2)
        # Profiles along an axis-aligned edge would all share one sub-pixel phase (and its
        # discretisation bias); a golden-ratio dither averages it out.
        phase = ((np.arange(n_along) * 0.618034) % 1.0 - 0.5) * step
        offs = offsets[None, :] + phase[:, None]  # (T, O)
        vals = _sample_profiles(gray, base, nrm, offs)  # (M, 4, T, O)
        O = offsets.size
        # Signed gradient centroid = area estimate of the edge position: unbiased for any
        # symmetric blur inside the window; zero-mean noise stays zero-mean (no clipping).
        # The gradient g = diff(vals) along each profile (rising dark -> light outward) is
        # only ever summed with weights, sum_j g_j w_j = sum_i vals_i (w_{i-1} - w_i), so
        # the sums are taken on the samples directly (no (M, 4, T, O) temporaries).
        win = (inside[:, 1:] & inside[:, :-1]).astype(np.float64)  # (M, O-1)
        mid = 0.5 * (offs[:, 1:] + offs[:, :-1])  # (T, O-1)
        # Illumination gradients (shadows, vignetting) tilt the plateaus and would pull the
        # centroid off the edge; subtract the mean plateau gradient, measured at both window
        # ends and averaged along each side (it varies slowly; only a constant is removed,
        # a fitted slope would feed noise back in through the window's second moment).
        first = np.argmax(win, axis=1)[:, None]  # (M, 1)
        last = O - 2 - np.argmax(win[:, ::-1], axis=1)[:, None]
        j = np.arange(O - 1)[None, :]
        ends = (((j >= first) & (j < first + 3)) | ((j >= last - 2) & (j <= last)))
        n_ends = ends.sum(axis=1)[:, None] * n_along  # (M, 1)
        plateau = np.einsum("msti,mi->ms", vals, _by_parts(ends.astype(np.float64))
                            ) / np.maximum(n_ends, 1)  # (M, 4)
        w1, w2 = win[:, None, :] * mid, win[:, None, :] * mid * mid  # (M, T, O-1)
        # sums of (g - plateau) * win with weights 1, mid, mid^2
        contrast = (np.einsum("msti,mi->mst", vals, _by_parts(win))
                    - plateau[..., None] * win.sum(axis=1)[:, None, None])  # (M, 4, T)
        first_moment = (np.einsum("msti,mti->mst", vals, _by_parts(w1))
                        - plateau[..., None] * w1.sum(axis=2)[:, None, :])
        second_moment = (np.einsum("msti,mti->mst", vals, _by_parts(w2))
                         - plateau[..., None] * w2.sum(axis=2)[:, None, :])
        good = contrast > 0.25 * np.abs(contrast).mean(axis=2, keepdims=True) + 1e-6
        safe = np.where(good, contrast, 1.0)
        off = first_moment / safe
        spread2 = second_moment / safe - off * off  # 2nd moment about off
        usable &= good.sum(axis=2).min(axis=1) >= 4
        spread = np.sqrt(np.maximum(_masked_median(spread2.reshape(M, -1),
                                                   good.reshape(M, -1), 1.0), 0.0))
        half = np.clip(2.5 * spread, 1.5, max_half)
        edge = base + off[..., None] * nrm[:, :, None, :]  # (M, 4, T, 2)
        undistort = camera is not None and final
        if undistort:
            edge = camera.undistort_points(edge.reshape(-1, 2)).reshape(edge.shape)
        n, cst = _lines_tls(edge, good.astype(np.float64))  # (M, 4, 2), (M, 4)
        if final:
            res = (edge * n[:, :, None, :]).sum(axis=-1) - cst[..., None]  # (M, 4, T)
            n_good = np.maximum(good.sum(axis=2), 3)  # (M, 4)
            s2 = ((res * good) ** 2).sum(axis=(1, 2)) / np.maximum((n_good - 2).sum(axis=1), 1)
            scale = 0.5 * (camera.fx + camera.fy) if undistort else 1.0
            scatter_px = np.sqrt(s2) * scale
            n_points = good.sum(axis=2).astype(float)
        # Corner s = intersection of line s-1 and line s (2x2 solve by Cramer's rule).
        na, ca = n[:, _PREV], cst[:, _PREV]
        det = na[..., 0] * n[..., 1] - na[..., 1] * n[..., 0]
        det = np.where(np.abs(det) < 1e-12, np.nan, det)
        new = np.stack([(ca * n[..., 1] - na[..., 1] * cst) / det,
                        (na[..., 0] * cst - ca * n[..., 0]) / det], axis=-1)
        if undistort:
            new = camera.distort_normalized(new.reshape(-1, 2)).reshape(M, 4, 2)
        moved = np.abs(new - c0).max(axis=(1, 2))
        usable &= np.all(np.isfinite(new), axis=(1, 2)) & (moved <= np.maximum(3.0, 2 * half))
        work = np.where(usable[:, None, None], new, c0)
    return np.where(usable[:, None, None], work, c0), np.where(usable, scatter_px, np.nan), n_points


def _sample_profiles(gray: np.ndarray, base: np.ndarray, nrm: np.ndarray,
                     offs: np.ndarray) -> np.ndarray:
    """Bilinear samples (M, 4, T, O) of ``gray`` at ``base + offs * nrm``: base points
    (M, 4, T, 2), side normals (M, 4, 2), offsets along the normal (T, O) px.

    Each marker is read from its own float32 crop (converting the whole frame cost more
    than all the sampling); crops keep every sample's neighbours, or end at the image
    border, so ``BORDER_REPLICATE`` gives what it gives on the whole image.
    """
    M, _, T, _ = base.shape
    O = offs.shape[-1]
    offs32 = offs.astype(np.float32)[None, None]  # (1, 1, T, O)
    b32, n32 = base.astype(np.float32), nrm.astype(np.float32)
    mx = b32[..., 0, None] + offs32 * n32[:, :, None, None, 0]  # (M, 4, T, O)
    my = b32[..., 1, None] + offs32 * n32[:, :, None, None, 1]
    # Crops from the base points' box and the largest offset (cheaper than the extremes
    # of the maps; a wider crop changes no sample: the map minus an integer corner is
    # exact in float32, and every sample keeps its neighbours)
    h, w = gray.shape[:2]
    reach = float(np.abs(offs).max()) + 3.0
    lo = np.floor(base.min(axis=(1, 2)) - reach)  # (M, 2)
    hi = np.ceil(base.max(axis=(1, 2)) + reach) + 1
    lo_x, lo_y = np.clip(lo, 0, [w - 1, h - 1]).astype(int).T.tolist()
    hi_x, hi_y = np.clip(hi, lo + 1, [w, h]).astype(int).T.tolist()
    out = np.empty((M, 4, T, O), dtype=np.float64)
    for m in range(M):
        x0, y0 = lo_x[m], lo_y[m]
        crop = gray[y0:hi_y[m], x0:hi_x[m]].astype(np.float32)
        out[m] = cv2.remap(crop, (mx[m] - x0).reshape(-1, O), (my[m] - y0).reshape(-1, O),
                           cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
                           ).reshape(4, T, O)
    return out


def _by_parts(weights: np.ndarray) -> np.ndarray:
    """Weights ``v`` (..., O) on samples with ``sum_i vals_i v_i = sum_j diff(vals)_j w_j``
    for weights ``w`` (..., O - 1) on their differences (summation by parts).

    Examples
    --------
    >>> vals, w = np.array([1.0, 4.0, 9.0, 16.0]), np.array([0.5, 1.0, 2.0])
    >>> float(np.diff(vals) @ w), float(vals @ _by_parts(w))
    (20.5, 20.5)
    """
    zero = np.zeros(weights.shape[:-1] + (1,))
    return np.concatenate([zero, weights], axis=-1) - np.concatenate([weights, zero], axis=-1)


def _masked_median(values: np.ndarray, mask: np.ndarray, empty: float) -> np.ndarray:
    """Median of each row of ``values`` (R, K) over its ``mask``ed entries; ``empty`` for
    rows with none.

    Examples
    --------
    >>> _masked_median(np.array([[3.0, 1, 2, 9], [5, 6, 7, 8]]),
    ...                np.array([[1, 1, 1, 0], [0, 0, 0, 0]], bool), -1.0).tolist()
    [2.0, -1.0]
    """
    n = mask.sum(axis=1)
    srt = np.sort(np.where(mask, values, np.inf), axis=1)
    lo = np.take_along_axis(srt, np.maximum((n - 1) // 2, 0)[:, None], axis=1)[:, 0]
    hi = np.take_along_axis(srt, np.maximum(n // 2, 0)[:, None], axis=1)[:, 0]
    return np.where(n > 0, 0.5 * (lo + hi), empty)


def line_corner_covariances(quads: np.ndarray, scatter: np.ndarray, n_points: np.ndarray,
                            margin: float) -> np.ndarray:
    """Covariances (K, 8, 8) of K markers' corners (TL, TR, BR, BL; x, y) from their edge
    fits: quads (K, 4, 2), edge-point scatter (K,), points per side (K, 4).

    Each side's line, fitted to ``n`` points of scatter ``s`` spread over ``span = L - 2
    margin``, has an offset noise ``s / sqrt(n)`` and a tilt noise ``s sqrt(12 / n) / span``;
    a corner moves with the ends of its two lines, so the corners of one marker are
    correlated (a whole side shifts), which independent corner noise would miss.
    """
    q = np.asarray(quads, float).reshape(-1, 4, 2)
    K = len(q)
    nxt = q[:, _NEXT]
    L = np.linalg.norm(nxt - q, axis=2)  # (K, 4)
    u = (nxt - q) / np.maximum(L, 1e-12)[..., None]
    nrm = np.stack([u[..., 1], -u[..., 0]], axis=-1)
    outward = ((nrm * ((q + nxt) / 2 - q.mean(axis=1, keepdims=True))).sum(axis=-1) >= 0)
    nrm = np.where(outward[..., None], nrm, -nrm)
    n = np.maximum(np.asarray(n_points, float).reshape(K, 4), 3.0)
    span = np.maximum(L - 2 * margin, 0.25 * L)
    s2 = np.asarray(scatter, float).reshape(K, 1) ** 2
    var = np.empty((K, 8))
    var[:, 0::2] = s2 / n  # offset
    var[:, 1::2] = 12 * s2 / (n * span ** 2)  # tilt
    # D[k, corner, xy, side, (offset, tilt)]: a side's offset moves both its corners along
    # its normal, its tilt moves them oppositely by half its length
    D = np.empty((K, 4, 2, 4, 2))
    D[..., 0] = np.abs(_SIDE_ENDS)[None, :, None, :] * nrm.transpose(0, 2, 1)[:, None]
    D[..., 1] = _SIDE_ENDS[None, :, None, :] * (nrm * L[..., None] / 2).transpose(0, 2, 1)[:, None]
    D = D.reshape(K, 8, 8)
    return (D * var[:, None, :]) @ D.transpose(0, 2, 1)


# -- the steps of one image: pure functions, typed results ------------------------------


class _StepResult:
    """``to_dict()`` of the step results: their fields as JSON (arrays to lists, NaN to
    null)."""

    def to_dict(self) -> dict[str, Any]:
        return jsonable({f.name: getattr(self, f.name) for f in fields(self)})


@dataclass(frozen=True, eq=False)
class MarkerDetections(_StepResult):
    """The map's markers found in one image.

    Attributes
    ----------
    corners_px : dict
        ``{id: (4, 2) px}`` in OpenCV corner order (TL, TR, BR, BL), refined.
    edge_noise : dict
        ``{id: (edge-point scatter px, points per side (4,))}`` from the edge-line fits
        (empty unless refined by edges; markers whose fit failed are left out).
    """

    corners_px: Mapping[int, np.ndarray]
    edge_noise: Mapping[int, tuple[float, np.ndarray]]


@dataclass(frozen=True, eq=False)
class SheetPose(_StepResult):
    """``T_cam_map`` of the sheet from its corner markers, in the normalised camera.

    NaN-filled when the PnP failed (:attr:`ok` is False).

    Attributes
    ----------
    rvec : ndarray (3,)
        Rotation vector (rad).
    t_mm : ndarray (3,)
        Map origin in the camera frame.
    rms : float
        RMS over corners of the residual (Euclidean, normalised units).
    jacobian : ndarray (2N, 6)
        Of the corners' projection with respect to ``[rvec, t_mm]`` at the solution.
    residual : ndarray (2N,)
        Observed minus projected corners (x0, y0, x1, ...), normalised units.
    """

    rvec: np.ndarray
    t_mm: np.ndarray
    rms: float
    jacobian: np.ndarray
    residual: np.ndarray

    @property
    def ok(self) -> bool:
        return bool(np.isfinite(self.rms))

    @property
    def params(self) -> np.ndarray:
        """``[rvec, t_mm]`` (6,)."""
        return np.concatenate([self.rvec, self.t_mm])


@dataclass(frozen=True, eq=False)
class PlanePose(_StepResult):
    """The robot's pose from its markers' corners on their plane (map frame).

    NaN-filled when a corner's ray misses the plane (:attr:`ok` is False).

    Attributes
    ----------
    pose : ndarray (3,)
        ``x_mm, y_mm, theta_deg`` (theta not wrapped).
    centres_mm : ndarray (K, 2)
        Marker centres (origin marker first), mean of their four corners.
    """

    pose: np.ndarray
    centres_mm: np.ndarray

    @property
    def ok(self) -> bool:
        return bool(np.all(np.isfinite(self.pose)))


@dataclass(frozen=True, eq=False)
class PoseSensitivity(_StepResult):
    """First-order sensitivities of the robot pose ``(x_mm, y_mm, theta_deg)``.

    NaN-filled when a perturbed ray misses the plane or the PnP normal equations are
    singular.

    Attributes
    ----------
    to_sheet : ndarray (3, 2N)
        To the sheet corners (normalised): through the least-squares sheet pose.
    to_robot : ndarray (3, 2M)
        To the robot-marker corners (normalised), the sheet pose held.
    to_scale : ndarray (3,)
        To the sheet's relative print scale (the sheet pose's ``t`` scales with it).
    to_height : ndarray (3,)
        To the marker height (per mm).
    """

    to_sheet: np.ndarray
    to_robot: np.ndarray
    to_scale: np.ndarray
    to_height: np.ndarray

    @property
    def ok(self) -> bool:
        return bool(np.all(np.isfinite(self.to_sheet)) and np.all(np.isfinite(self.to_robot)))

    def std(self, cov_sheet: np.ndarray, cov_robot: np.ndarray) -> np.ndarray:
        """Standard uncertainties (3,) of the pose for the corners' covariances."""
        cov = (self.to_sheet @ cov_sheet @ self.to_sheet.T
               + self.to_robot @ cov_robot @ self.to_robot.T)
        return np.sqrt(np.maximum(np.diag(cov), 0.0))


@dataclass(frozen=True)
class SystematicPart(_StepResult):
    """Systematic standard uncertainties ``(x_mm, y_mm, theta_deg)`` and their sources."""

    u: tuple[float, float, float]
    sources: tuple[str, ...]


def detect_map_markers(detector: cv2.aruco.ArucoDetector, gray: np.ndarray,
                       wanted: Sequence[int], marker_bits: int, camera: CameraModel | None,
                       refine_edges: bool) -> MarkerDetections:
    """Detect the ``wanted`` markers and refine their corners (:func:`refine_markers`).

    An id seen twice is ambiguous (a reflection, a second print): neither is kept.
    """
    corners, ids, _ = detector.detectMarkers(gray)
    if ids is None:
        return MarkerDetections({}, {})
    flat = ids.ravel().tolist()
    wanted = set(wanted)
    keep = [k for k, mid in enumerate(flat) if mid in wanted and flat.count(mid) == 1]
    if not keep:
        return MarkerDetections({}, {})
    quads = np.array([corners[k].reshape(4, 2) for k in keep], dtype=np.float64)
    noise: dict[int, tuple[float, np.ndarray]] = {}
    if refine_edges:
        quads, sig, npts = refine_markers(gray, quads, marker_bits, camera)
        noise = {int(flat[k]): (float(v), n) for k, v, n in zip(keep, sig, npts, strict=True)
                 if np.isfinite(v)}
    return MarkerDetections({int(flat[k]): q for k, q in zip(keep, quads, strict=True)}, noise)


def sheet_pose(object_mm: np.ndarray, sheet_n: np.ndarray) -> SheetPose:
    """Least-squares ``T_cam_map`` from the corner-marker corners (normalised, (N, 2)).

    A plane seen nearly square-on has two IPPE poses that fit almost equally well; both are
    refined (seeprobe's PnP, :func:`seeprobe.vision.target_pose.refine_pose_lm`) and the
    better kept, or noise flips the tilt (and x, y at height).
    """
    n_sol, rvecs, tvecs, _ = cv2.solvePnPGeneric(object_mm, sheet_n.reshape(-1, 1, 2),
                                                 np.eye(3), None, flags=cv2.SOLVEPNP_IPPE)
    best = None
    for rv, tv in zip(rvecs[:n_sol], tvecs[:n_sol], strict=True):
        rvec, t, res, jac = refine_pose_lm(object_mm, sheet_n, _NORMALISED,
                                           cv2.Rodrigues(rv)[0], tv.ravel())
        ssr = float(np.sum(res**2))
        if best is None or ssr < best[0]:
            best = (ssr, rvec, t, jac, res.ravel())
    if best is None:
        nan3, n2 = np.full(3, np.nan), 2 * len(sheet_n)
        return SheetPose(nan3, nan3, math.nan, np.full((n2, 6), np.nan), np.full(n2, np.nan))
    ssr, rvec, t, jac, res = best
    return SheetPose(rvec, t, math.sqrt(ssr / len(sheet_n)), jac, res)


def _poses_on_plane(R: np.ndarray, t_mm: np.ndarray, robot_n: np.ndarray,
                    height_mm: np.ndarray, robot: RobotMarkers
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Batched ray intersection: poses (B, 3) and centres (B, K, 2) for sheet poses
    ``R`` (B, 3, 3), ``t_mm`` (B, 3), robot corners (B, 4K, 2) and heights (B,); NaN where
    a ray runs parallel to the plane or meets it behind the camera."""
    C = -(np.asarray(t_mm)[:, None, :] @ R)[:, 0]  # camera centre in the map frame, -R^T t
    rays = np.concatenate([robot_n, np.ones(robot_n.shape[:-1] + (1,))], axis=-1)
    d = rays @ R  # rows: R^T (x, y, 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = (height_mm[:, None] - C[:, None, 2]) / d[..., 2]
    lam = np.where((np.abs(d[..., 2]) < 1e-12) | ~(lam > 0), np.nan, lam)
    quads = (C[:, None, :2] + lam[..., None] * d[..., :2]).reshape(len(R), -1, 4, 2)
    return _poses_of_quads(quads, robot)


def _poses_of_quads(quads: np.ndarray, robot: RobotMarkers) -> tuple[np.ndarray, np.ndarray]:
    """Poses (B, 3) and marker centres (B, K, 2) from the robot markers' corners on their
    plane, (B, K, 4, 2) map mm: heading origin -> front marker (one marker: its x axis)."""
    centres = quads.mean(axis=2)
    if robot.front_marker is not None:
        v = centres[:, 1] - centres[:, 0]
        fo = robot.front_offset
        theta = np.arctan2(v[:, 1], v[:, 0]) - math.atan2(fo[1], fo[0])
    else:  # TL, TR, BR, BL: x axis TL->TR, y axis BL->TL; ey turned -90 deg onto ex
        q = quads[:, 0]
        ex = (q[:, 1] - q[:, 0]) + (q[:, 2] - q[:, 3])
        ey = (q[:, 0] - q[:, 3]) + (q[:, 1] - q[:, 2])
        theta = np.arctan2(ex[:, 1] - ey[:, 0], ex[:, 0] + ey[:, 1])
    ox, oy = robot.origin_offset_mm
    ct, st = np.cos(theta), np.sin(theta)
    x = centres[:, 0, 0] + ct * ox - st * oy
    y = centres[:, 0, 1] + st * ox + ct * oy
    return np.column_stack([x, y, np.degrees(theta)]), centres


def robot_on_plane(sheet: SheetPose, robot_n: np.ndarray, height_mm: float,
                   robot: RobotMarkers) -> PlanePose:
    """Intersect the robot-corner rays (normalised (4K, 2)) with the plane ``z =
    height_mm`` of the map frame; pose from the marker centres."""
    R = cv2.Rodrigues(sheet.rvec)[0]
    pose, centres = _poses_on_plane(R[None], sheet.t_mm[None], robot_n[None],
                                    np.array([height_mm]), robot)
    return PlanePose(pose[0], centres[0])


@functools.lru_cache(maxsize=8)
def _central_steps(n_robot: int) -> tuple[np.ndarray, np.ndarray]:
    """Central-difference steps (k,) of :func:`pose_sensitivity` (rotation, translation,
    robot corners, height) and their perturbations (2k, k), read-only (one per map)."""
    steps = np.concatenate([[1e-6] * 3, [1e-3] * 3, np.full(n_robot, 1e-7), [1e-3]])
    delta = np.vstack([np.diag(steps), -np.diag(steps)])
    steps.flags.writeable = delta.flags.writeable = False
    return steps, delta


def pose_sensitivity(sheet: SheetPose, robot_n: np.ndarray, height_mm: float,
                     robot: RobotMarkers) -> PoseSensitivity:
    """Sensitivities of the robot pose to every input (:class:`PoseSensitivity`).

    The sheet pose follows its corners as the least squares does, ``A = (J^T J)^-1 J^T``;
    the ray intersection is differentiated by central differences, all perturbations in
    one batch.
    """
    from scipy.linalg import lapack

    n_sheet, n_robot = sheet.jacobian.shape[0], robot_n.size
    J = sheet.jacobian
    # numpy.linalg.solve's LAPACK routine (dgesv) without its set-up cost
    A, info = lapack.dgesv(J.T @ J, J.T)[2:]  # (6, 2N)
    if info != 0 or not np.all(np.isfinite(J)):
        A = np.full((6, n_sheet), np.nan)
    steps, delta = _central_steps(n_robot)
    k = steps.size
    p = sheet.params + delta[:, :6]
    corners = robot_n.ravel() + delta[:, 6:6 + n_robot]
    heights = height_mm + delta[:, -1]
    poses, _ = _poses_on_plane(Rotation.from_rotvec(p[:, :3]).as_matrix(), p[:, 3:],
                               corners.reshape(2 * k, -1, 2), heights, robot)
    diff = poses[:k] - poses[k:]
    diff[:, 2] = wrap_deg(diff[:, 2])
    D = (diff / (2 * steps[:, None])).T  # (3, k): d pose / d [params, corners, height]
    J_pose = D[:, :6]
    return PoseSensitivity(to_sheet=J_pose @ A, to_robot=D[:, 6:6 + n_robot],
                           to_scale=J_pose[:, 3:] @ sheet.t_mm, to_height=D[:, -1])


def normalised_sensitivity(camera: CameraModel, normalised: np.ndarray,
                           names: Sequence[str]) -> np.ndarray:
    """How undistorted points move with the intrinsics ``names``: (2N, len(names)).

    At fixed pixels ``u = project(x_n; k)``, so ``dx_n/dk = -(du/dx_n)^-1 du/dk`` (implicit
    function theorem), both from one ``cv2.projectPoints`` at ``(x_n, y_n, 1)`` (its
    translation columns are ``du/dx_n`` there).
    """
    xy = np.asarray(normalised, np.float64).reshape(-1, 2)
    pts = np.column_stack([xy, np.ones(len(xy))])
    zero = np.zeros(3)
    _, jac = cv2.projectPoints(pts, zero, zero, camera.camera_matrix, camera.dist_coeffs)
    du_dx = jac[:, 3:5].reshape(-1, 2, 2)  # per point: rows (u, v), columns (x_n, y_n)
    du_dk = intrinsics_jacobian_columns(jac, tuple(names)).reshape(len(xy), 2, -1)
    return -np.linalg.solve(du_dx, du_dk).reshape(2 * len(xy), -1)


def _block_diagonal(blocks: np.ndarray) -> np.ndarray:
    """The block-diagonal matrix (K b, K b) of K square blocks (K, b, b)."""
    k, b = blocks.shape[:2]
    out = np.zeros((k, b, k, b))
    out[np.arange(k), :, np.arange(k), :] = blocks
    return out.reshape(k * b, k * b)


def declared_corner_covariance(camera: CameraModel, points_n: np.ndarray,
                               corner_bias_px: float) -> np.ndarray:
    """Covariance (2N, 2N) of undistorted, normalised corners (N, 2) from the declared
    systematic sources that move corners: the camera's intrinsics covariance (through the
    undistortion, :func:`normalised_sensitivity`) and the localisation bias (px per
    coordinate, independent between corners).

    Examples
    --------
    >>> cam = CameraModel.from_focal(1000.0, (640, 480))
    >>> float(declared_corner_covariance(cam, np.zeros((2, 2)), 0.5)[0, 0])  # (0.5/1000)^2
    2.5e-07
    """
    xy = np.asarray(points_n, np.float64).reshape(-1, 2)
    cov = (corner_bias_px / (0.5 * (camera.fx + camera.fy))) ** 2 * np.eye(xy.size)
    names, C = camera.intrinsics_covariance()
    if names:
        dn = normalised_sensitivity(camera, xy, names)
        cov += dn @ C @ dn.T
    return cov


def _residual_space(jacobian: np.ndarray) -> np.ndarray:
    """Orthonormal basis (2N, 2N - 6) of the complement of a Jacobian's (2N, 6) columns:
    the trailing columns of its complete QR (``np.linalg.qr(mode="complete")``'s
    dgeqrf + dorgqr)."""
    from scipy.linalg import lapack

    rows, cols = jacobian.shape
    if rows <= cols:
        return np.zeros((rows, 0))
    qr, tau = lapack.dgeqrf(jacobian)[:2]
    full = np.zeros((rows, rows))
    full[:, :cols] = qr
    return lapack.dorgqr(full, tau)[0][:, cols:]


def residual_noise_factor(residual: np.ndarray, jacobian: np.ndarray, cov_random: np.ndarray,
                          cov_declared: np.ndarray, floor: float) -> float:
    """The factor ``f >= floor`` on the random corner covariance that the least-squares
    residuals ask for, the declared systematic covariance held.

    Under the declared model the residuals lie in the complement of the Jacobian's columns,
    ``N(0, P (f C_random + C_declared) P)``, and their whitened square ``T(f)`` follows
    chi2(2N - 6) at the right ``f``. ``floor`` when ``T(floor) <= 2N - 6``, else the root of
    ``T(f) = 2N - 6``. Whitening weighs the residuals that a wrong camera explains by their
    declared variance, so a camera off by its std does not count again as random noise (it
    did when the residual rms was held against the random noise alone).

    Examples
    --------
    >>> J = np.vstack([np.eye(6), np.zeros((4, 6))])   # 10 residuals, 4 free
    >>> r = np.r_[np.zeros(6), 2.0, -2.0, 2.0, -2.0]   # T(f) = 16 / f
    >>> round(residual_noise_factor(r, J, np.eye(10), np.zeros((10, 10)), 1.0), 6)
    4.0
    """
    from scipy.linalg import lapack
    from scipy.optimize import brentq  # the first call pays its import, not `track --help`

    # The LAPACK routines that numpy.linalg calls (the same factorisations), through
    # scipy's thin wrappers: numpy's qr, cholesky, inv and svd cost 2-5x their LAPACK
    # time in set-up at these sizes. The eigen-decomposition of the whitened declared
    # covariance (PSD) is its SVD: LAPACK's threaded eigh stalled for up to 50 ms here.
    if not np.all(np.isfinite(residual)):  # a failed PnP: nothing to ask for
        return floor
    U = _residual_space(jacobian)  # (2N, m)
    m = U.shape[1]
    if m == 0:
        return floor
    L, info = lapack.dpotrf(U.T @ cov_random @ U, lower=1)
    if info != 0:
        raise np.linalg.LinAlgError("random corner covariance is not positive definite")
    Li = lapack.dgesv(L, np.eye(m))[2]
    V, lam = lapack.dgesdd(Li @ (U.T @ cov_declared @ U) @ Li.T)[:2]
    w2 = (V.T @ (Li @ (U.T @ residual))) ** 2
    total = float(w2.sum())

    def excess(f: float) -> float:
        return float(np.sum(w2 / (f + lam))) - m

    lo = floor if floor > 0 else 1e-12 * max(total / m, 1e-300)
    if total == 0 or excess(lo) <= 0:
        return floor
    hi = 1.001 * total / m  # T(f) <= total / f
    return float(brentq(excess, lo, hi, xtol=1e-12 * hi, rtol=1e-10))


def corner_covariances(sheet_n: np.ndarray, robot_n: np.ndarray, sheet_ids: Sequence[int],
                       robot_ids: Sequence[int],
                       edge_noise: Mapping[int, tuple[float, np.ndarray]] | None,
                       sheet: SheetPose, declared_sheet: np.ndarray, focal_px: float
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Block-diagonal covariances of the sheet and robot corners (normalised units): the
    random part.

    Every marker's correlated corner covariance from its edge fits
    (:func:`line_corner_covariances`) when ``edge_noise`` covers all markers, scaled up
    (never down) when the sheet's PnP residuals show more noise than it and the declared
    systematic sources of the sheet corners (``declared_sheet``,
    :func:`declared_corner_covariance`) explain (a model error, a warped sheet:
    :func:`residual_noise_factor`); otherwise independent corners with the variance the
    residuals show beyond the declared sources.
    """
    have = edge_noise and all(i in edge_noise for i in [*sheet_ids, *robot_ids])
    if not have:
        C_s, C_r, floor = np.eye(sheet_n.size), np.eye(robot_n.size), 0.0
    else:
        ids = [*sheet_ids, *robot_ids]
        cov = line_corner_covariances(
            np.vstack([sheet_n, robot_n]).reshape(-1, 4, 2),
            np.array([edge_noise[i][0] for i in ids]) / focal_px,
            np.array([edge_noise[i][1] for i in ids]), 4.5 / focal_px)
        C_s, C_r = _block_diagonal(cov[:len(sheet_ids)]), _block_diagonal(cov[len(sheet_ids):])
        floor = 1.0
    f = residual_noise_factor(sheet.residual, sheet.jacobian, C_s, declared_sheet, floor)
    return C_s * f, C_r * f


def systematic_part(sens: PoseSensitivity, camera: CameraModel, declared_corners: np.ndarray,
                    print_scale_std: float, height_std_mm: float,
                    corner_bias_px: float) -> SystematicPart:
    """Systematic standard uncertainties of the pose, common to every image of that camera
    and map: the declared covariance of the sheet and robot corners (normalised, sheet
    first: the camera's intrinsics through the undistortion, the corners' localisation
    bias; :func:`declared_corner_covariance`) through the sheet PnP and the rays, the
    sheet's print scale and the marker-height tolerance."""
    S = np.hstack([sens.to_sheet, sens.to_robot])
    cov = S @ declared_corners @ S.T
    names = camera.intrinsics_covariance()[0]
    sources = ["camera intrinsics (" + ", ".join(names) + ")"] if names else []
    if print_scale_std > 0:
        cov += np.outer(sens.to_scale, sens.to_scale) * print_scale_std**2
        sources.append(f"sheet print scale (std {print_scale_std:g})")
    if height_std_mm > 0:
        cov += np.outer(sens.to_height, sens.to_height) * height_std_mm**2
        sources.append(f"marker height (std {height_std_mm:g} mm)")
    if corner_bias_px > 0:
        sources.append(f"corner localisation bias ({corner_bias_px:g} px)")
    u = np.sqrt(np.maximum(np.diag(cov), 0.0))
    return SystematicPart((float(u[0]), float(u[1]), float(u[2])), tuple(sources))


def homography_pose(sheet_px: np.ndarray, object_xy: np.ndarray, robot_px: np.ndarray,
                    robot: RobotMarkers) -> tuple[PlanePose, float]:
    """Pose through a sheet-plane homography (no calibration; corrects neither parallax
    nor distortion) and the corner markers' RMS back-projection error (px); NaN-filled
    when no homography fits."""
    H, _ = cv2.findHomography(sheet_px, object_xy, 0)
    if H is None:
        return PlanePose(np.full(3, np.nan), np.full((len(robot.ids), 2), np.nan)), math.nan
    back = cv2.perspectiveTransform(object_xy.reshape(-1, 1, 2), np.linalg.inv(H)).reshape(-1, 2)
    rms = float(np.sqrt(np.mean(np.sum((back - sheet_px) ** 2, axis=1))))
    plane = cv2.perspectiveTransform(robot_px.reshape(-1, 1, 2), H).reshape(-1, 2)
    pose, centres = _poses_of_quads(plane.reshape(1, -1, 4, 2), robot)
    return PlanePose(pose[0], centres[0]), rms


# -- tracker ------------------------------------------------------------------------------


class MapTracker:
    """Tracks the robot of an :class:`ArucoMap` in images (see the module docstring).

    Holds only what every image shares: the map, the camera, the settings and the OpenCV
    detector; each image goes through the pure steps above.

    Parameters
    ----------
    aruco_map : ArucoMap
    camera : CameraModel or None
        Without one, every answer is not ok (a sheet-plane homography corrects neither the
        parallax nor the distortion); its estimate is under ``uncorrected``.
    refine : {"edges", "subpix", "none"}
        Corner refinement: line fits along the marker edges (default), OpenCV's
        ``CORNER_REFINE_SUBPIX``, or none.
    corner_bias_px : float
        Standard uncertainty of a corner's localisation bias (px per coordinate, independent
        between corners): what the edge-point scatter does not show and repeats at a pose
        (anti-aliasing, blur, the print's edge). A systematic term.
    """

    def __init__(self, aruco_map: ArucoMap, camera: CameraModel | None = None,
                 refine: str = "edges", corner_bias_px: float = DEFAULT_CORNER_BIAS_PX) -> None:
        if aruco_map.robot is None:
            raise ValueError(f"{aruco_map.path or 'map'}: robot: missing (nothing to track)")
        if refine not in ("edges", "subpix", "none"):
            raise ValueError(f"refine must be edges, subpix or none, got {refine!r}")
        self.map = aruco_map
        self.camera = camera
        self.refine = refine
        self.corner_bias_px = float(corner_bias_px)
        params = cv2.aruco.DetectorParameters()
        if refine == "subpix":
            params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        self.detector = cv2.aruco.ArucoDetector(aruco_dictionary(aruco_map.dictionary), params)
        # the corner markers' corners (4 per marker, map order), map frame (N, 3) mm: fixed
        # per map, built once (read-only)
        self._object = np.vstack([aruco_map.corner_object_points(i)
                                  for i in aruco_map.corner_markers])
        self._object.flags.writeable = False


    def detect(self, gray: np.ndarray) -> MarkerDetections:
        """The map's markers in a grey image, refined (:func:`detect_map_markers`)."""
        return detect_map_markers(self.detector, gray,
                                  [*self.map.corner_markers, *self.map.robot.ids],
                                  self.map.marker_bits, self.camera, self.refine == "edges")

    def track(self, image: str | Path | np.ndarray, name: str | None = None) -> TrackResult:
        """Track one image (a path or a grey/BGR array); failures are results, not errors."""
        if name is None and isinstance(image, (str, Path)):
            name = str(image)
        gray = read_gray(image)
        if gray is None:
            return _fail(name, "cannot be read as an image")
        if gray.size == 0 or float(cv2.meanStdDev(gray[::4, ::4])[1][0, 0]) < 1.0:
            return _fail(name, "blank image (no contrast)")
        if self.camera is not None and self.camera.image_size is not None:
            h, w = gray.shape[:2]
            if (w, h) != tuple(self.camera.image_size):
                return _fail(name, f"image is {w}x{h} but the camera calibration is for "
                                   f"{self.camera.image_size[0]}x{self.camera.image_size[1]}")
        found = self.detect(gray)
        return self.pose_from_corners(found.corners_px, name, found.edge_noise)

    def pose_from_corners(self, corners: Mapping[int, np.ndarray], name: str | None = None,
                          edge_noise: Mapping[int, tuple[float, np.ndarray]] | None = None
                          ) -> TrackResult:
        """Pose of the robot from marker corners {id: (4, 2) px} (OpenCV corner order).

        ``edge_noise`` {id: (edge-point scatter px, points per side)} from the edge fits
        gives every marker's correlated corner covariance for the uncertainties
        (:func:`line_corner_covariances`); without it the corners are taken as independent,
        with the noise the sheet's PnP (or homography) residuals show.
        """
        robot = self.map.robot
        sheet_ids = list(self.map.corner_markers)
        missing = [i for i in sheet_ids if i not in corners]
        if missing:
            return _fail(name, "corner marker" + ("s " if len(missing) > 1 else " ")
                         + ", ".join(map(str, missing)) + " not found")
        hidden = [i for i in robot.ids if i not in corners]
        if hidden:
            which = "origin" if hidden[0] == robot.origin_marker else "front"
            return _fail(name, f"robot {which} marker {hidden[0]} not found (hidden?)")
        sheet_px = np.vstack([np.asarray(corners[i], float).reshape(4, 2) for i in sheet_ids])
        robot_px = np.vstack([np.asarray(corners[i], float).reshape(4, 2) for i in robot.ids])
        object_mm = self._object
        if self.camera is None:
            return _uncalibrated(name, homography_pose(sheet_px, object_mm[:, :2], robot_px,
                                                       robot), robot)
        cam = self.camera
        focal_px = 0.5 * (cam.fx + cam.fy)
        both_n = cam.undistort_points(np.vstack([sheet_px, robot_px]))
        sheet_n, robot_n = both_n[:len(sheet_px)], both_n[len(sheet_px):]
        sheet = sheet_pose(object_mm, sheet_n)
        plane = robot_on_plane(sheet, robot_n, robot.marker_height_mm, robot) if sheet.ok \
            else None
        if plane is None or not plane.ok:
            return _fail(name, "sheet pose (PnP on the corner markers) failed")
        u_rand = u_sys = None
        u: tuple[float | None, ...] = (None, None, None)
        sources: tuple[str, ...] = ()
        sens = pose_sensitivity(sheet, robot_n, robot.marker_height_mm, robot)
        if sens.ok:
            declared = declared_corner_covariance(cam, both_n, self.corner_bias_px)
            ns = sheet_n.size
            C_s, C_r = corner_covariances(sheet_n, robot_n, sheet_ids, robot.ids, edge_noise,
                                          sheet, declared[:ns, :ns], focal_px)
            sys_part = systematic_part(sens, cam, declared, self.map.print_scale_std,
                                       robot.marker_height_std_mm, self.corner_bias_px)
            u_sys, sources = sys_part.u, sys_part.sources
            if np.any(C_s) or np.any(C_r):
                u_rand = tuple(float(v) for v in sens.std(C_s, C_r))
                u = tuple(float(np.hypot(a, b)) for a, b in zip(u_rand, u_sys, strict=True))
        pose = plane.pose
        markers = {str(i): [float(v) for v in plane.centres_mm[k]]
                   for k, i in enumerate(robot.ids)}
        return TrackResult(name, True, float(pose[0]), float(pose[1]), wrap_deg(float(pose[2])),
                           None, *u, method="pnp-ray", sheet_rms_px=float(sheet.rms * focal_px),
                           markers=markers, u_random=u_rand, u_systematic=u_sys,
                           systematic_sources=sources)


def _uncalibrated(name: str | None, solved: tuple[PlanePose, float],
                  robot: RobotMarkers) -> TrackResult:
    """The not-ok answer without a calibration, its homography estimate for a look."""
    plane, rms_px = solved
    if not plane.ok:
        return _fail(name, "homography from the corner markers failed")
    what = (f"the robot markers' height ({robot.marker_height_mm:g} mm, parallax) and "
            if robot.marker_height_mm > 0 else "")
    pose = plane.pose
    return TrackResult(
        name, False, error="no camera calibration: a sheet-plane homography corrects "
        f"neither {what}the lens distortion, and no uncertainty can be stated for "
        "them; track with --camera CAMERA.yaml", method="homography",
        sheet_rms_px=float(rms_px),
        uncorrected={"x_mm": float(pose[0]), "y_mm": float(pose[1]),
                     "theta_deg": float(wrap_deg(float(pose[2])))})
