"""ArUco map tracking: a robot's (x, y, heading) on a sheet carrying corner markers.

Map frame (MAP.yaml): x right, y up on the sheet, z = x × y out of the sheet toward the
camera; lengths in mm. Corner markers are printed upright (top edge toward +y), so a
marker's OpenCV corner 0 (top-left) lies at ``centre + (-L/2, +L/2)``. Robot markers sit on
a plane ``marker_height_mm`` above the sheet and are printed upright in the robot frame
(x = heading, y = left).

With a camera calibration (:class:`MapTracker` with ``camera``):

1. detect markers (``cv2.aruco.ArucoDetector``), then refine every marker's four corners by
   fitting straight lines to sub-pixel edge points along its whole border — in undistorted
   (normalised) coordinates, where the printed edges are straight — and intersecting them;
2. pose ``T_cam_map`` of the sheet plane from all corner-marker corners (both IPPE
   solutions, each refined by Gauss-Newton to the least-squares optimum);
3. intersect the rays of the robot-marker corners with the plane ``z = marker_height_mm``
   (the parallax the NXT study could not correct); marker centres are the means of the
   four intersected corners (float, never truncated);
4. heading = direction origin→front marker, counter-clockwise from map +x (one-marker
   objects: the marker's own x axis); robot origin = origin-marker centre + ``origin_offset_mm``
   rotated into the heading;
5. standard uncertainties ``u_x_mm, u_y_mm, u_theta_deg``: every marker's corner covariance
   from the scatter of its edge points about the fitted lines (corners of one marker are
   correlated: a whole side shifts), carried through the PnP Jacobian and the ray
   intersection; scaled up if the sheet's PnP residuals are larger (a type-B input for
   the GUM budget; matches the observed scatter within ~±20 % on renders) -- the random
   part ``u_random_*``; the systematic part ``u_systematic_*`` (common to every image of
   that camera and map) from the camera's intrinsics covariance (CAMERA.yaml ``covariance:``
   / ``std:``), the sheet's print scale (MAP.yaml ``print_scale_std``, default
   :data:`DEFAULT_PRINT_SCALE_STD`) and the marker-height tolerance (``robot.
   marker_height_std_mm``, default :data:`DEFAULT_MARKER_HEIGHT_STD_MM`), by central
   differences of the whole pipeline; ``u_*`` is their combination.

Without a calibration, a homography on the sheet plane maps marker centres to the map. It
corrects neither the robot markers' height (parallax, tens of mm toward the sheet's edges)
nor the lens distortion, and no uncertainty can be stated for either: the fit residuals on
the corner markers say nothing of the distortion between them (on the NXT camera the
interior error reached 7x a residual-based u). So the answer is not ok, says why, and
carries the homography's estimate only under ``uncorrected_mm`` (x_mm, y_mm, theta_deg)
for a look, never as a measurement.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from seeprobe.conventions import load_yaml_text, wrap_deg
from seeprobe.conventions.files import read_text
from seeprobe.vision.boards import aruco_dictionary
from seeprobe.vision.camera_model import STD_KEYS, CameraModel
from seeprobe.vision.target_pose import solve_pnp

__all__ = [
    "RobotMarkers",
    "ArucoMap",
    "load_map",
    "TrackResult",
    "MapTracker",
    "refine_marker_corners",
    "refine_markers",
    "line_corner_covariance",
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
    dictionary = str(doc["dictionary"]).upper()
    if not dictionary.startswith("DICT_"):
        dictionary = "DICT_" + dictionary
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
    time_s: float | None = None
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


def _fail(image: str | None, reason: str, t0: float | None = None) -> TrackResult:
    return TrackResult(image, False, error=reason,
                       time_s=None if t0 is None else time.perf_counter() - t0)


# -- corner refinement --------------------------------------------------------------------


def refine_marker_corners(gray: np.ndarray, corners: np.ndarray, marker_bits: int,
                          camera: CameraModel | None = None, iterations: int = 2) -> np.ndarray:
    """Refine one marker's corners (4, 2) px; see :func:`refine_markers`."""
    return refine_markers(gray, [corners], marker_bits, camera, iterations)[0]


def _lines_tls(points: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted total-least-squares lines through point sets (..., T, 2): unit normals
    (..., 2) and offsets (...,) with ``n . p = c``."""
    wsum = np.maximum(weights.sum(axis=-1), 1e-12)
    mean = (points * weights[..., None]).sum(axis=-2) / wsum[..., None]
    d = (points - mean[..., None, :]) * np.sqrt(weights)[..., None]
    sxx, syy = (d[..., 0] ** 2).sum(axis=-1), (d[..., 1] ** 2).sum(axis=-1)
    sxy = (d[..., 0] * d[..., 1]).sum(axis=-1)
    theta = 0.5 * np.arctan2(2 * sxy, sxx - syy)  # principal axis of the scatter
    n = np.stack([-np.sin(theta), np.cos(theta)], axis=-1)
    return n, (n * mean).sum(axis=-1)


def refine_markers(gray: np.ndarray, corners: Sequence[np.ndarray], marker_bits: int,
                   camera: CameraModel | None = None, iterations: int = 2,
                   return_sigma: bool = False):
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
        Only with ``return_sigma``: each marker's edge-point scatter about its fitted lines
        (px; NaN where the detector's corners were kept).
    n_points : ndarray, shape (M, 4)
        Only with ``return_sigma``: edge points used per side.
    """
    c0 = np.asarray(corners, dtype=np.float64).reshape(-1, 4, 2)
    M = len(c0)
    if M == 0:
        return (c0, np.zeros(0), np.zeros((0, 4))) if return_sigma else c0
    scatter_px = np.full(M, np.nan)
    n_points = np.zeros((M, 4))
    img = gray if gray.dtype == np.float32 else gray.astype(np.float32)
    side_px = np.linalg.norm(np.roll(c0, -1, axis=1) - c0, axis=2)  # (M, 4)
    usable = side_px.min(axis=1) >= 8
    bit_px = side_px.mean(axis=1) / marker_bits
    max_half = np.maximum(0.4 * bit_px, 1.5)
    half = np.minimum(2.5, max_half)  # (M,)
    step = 0.25
    centre = c0.mean(axis=1)  # (M, 2)
    work = c0.copy()
    for it in range(iterations):
        final = it == iterations - 1
        stride = 1.0 if final else 3.0  # early passes only re-centre the windows
        reach = float(half.max()) + 1.0
        offsets = np.arange(-reach, reach + 1e-9, step)  # (O,)
        inside = np.abs(offsets)[None, :] <= (half + 1.0)[:, None] + 1e-9  # (M, O)
        margin = (half + 2.0)[:, None]
        p0, p1 = work, np.roll(work, -1, axis=1)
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
        pts = base[..., None, :] + offs[None, None, :, :, None] * nrm[:, :, None, None, :]
        O = offsets.size
        vals = cv2.remap(img, pts[..., 0].reshape(-1, O).astype(np.float32),
                         pts[..., 1].reshape(-1, O).astype(np.float32), cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)
        vals = vals.reshape(M, 4, n_along, O).astype(np.float64)
        # Signed gradient centroid = area estimate of the edge position: unbiased for any
        # symmetric blur inside the window; zero-mean noise stays zero-mean (no clipping).
        g = np.diff(vals, axis=3)  # (M, 4, T, O-1), rising dark -> light outward
        win = (inside[:, 1:] & inside[:, :-1])[:, None, None, :]  # (M, 1, 1, O-1)
        mid = 0.5 * (offs[:, 1:] + offs[:, :-1])[None, None]  # (1, 1, T, O-1)
        # Illumination gradients (shadows, vignetting) tilt the plateaus and would pull the
        # centroid off the edge; subtract the mean plateau gradient, measured at both window
        # ends and averaged along each side (it varies slowly; only a constant is removed,
        # a fitted slope would feed noise back in through the window's second moment).
        first = np.argmax(win[:, 0, 0, :], axis=1)  # (M,)
        last = win.shape[-1] - 1 - np.argmax(win[:, 0, 0, ::-1], axis=1)
        ends = np.zeros(win.shape[-1], dtype=bool)[None].repeat(M, axis=0)
        for m in range(M):
            ends[m, first[m]:first[m] + 3] = True
            ends[m, last[m] - 2:last[m] + 1] = True
        ends = ends[:, None, None, :]
        n_ends = ends[:, 0, 0, :].sum(axis=1)[:, None] * n_along  # (M, 1)
        plateau = (g * ends).sum(axis=(2, 3)) / np.maximum(n_ends, 1)  # (M, 4)
        g = (g - plateau[..., None, None]) * win
        contrast = g.sum(axis=3)  # (M, 4, T)
        good = contrast > 0.25 * np.abs(contrast).mean(axis=2, keepdims=True) + 1e-6
        safe = np.where(good, contrast, 1.0)
        off = (g * mid).sum(axis=3) / safe
        spread2 = (g * (mid - off[..., None]) ** 2).sum(axis=3) / safe
        usable &= good.sum(axis=2).min(axis=1) >= 4
        spread = np.array([np.sqrt(max(np.median(spread2[m][good[m]]), 0.0))
                           if good[m].any() else 1.0 for m in range(M)])
        half = np.clip(2.5 * spread, 1.5, max_half)
        edge = base + off[..., None] * nrm[:, :, None, :]  # (M, 4, T, 2)
        undistort = camera is not None and final
        if undistort:
            edge = camera.undistort_points(edge.reshape(-1, 2)).reshape(edge.shape)
        n, cst = _lines_tls(edge, good.astype(np.float64))  # (M, 4, 2), (M, 4)
        if final and return_sigma:
            res = (edge * n[:, :, None, :]).sum(axis=-1) - cst[..., None]  # (M, 4, T)
            n_good = np.maximum(good.sum(axis=2), 3)  # (M, 4)
            s2 = ((res * good) ** 2).sum(axis=(1, 2)) / np.maximum((n_good - 2).sum(axis=1), 1)
            scale = 0.5 * (camera.fx + camera.fy) if undistort else 1.0
            scatter_px = np.sqrt(s2) * scale
            n_points = good.sum(axis=2).astype(float)
        # Corner s = intersection of line s-1 and line s (2x2 solve by Cramer's rule).
        na, ca = np.roll(n, 1, axis=1), np.roll(cst, 1, axis=1)
        det = na[..., 0] * n[..., 1] - na[..., 1] * n[..., 0]
        det = np.where(np.abs(det) < 1e-12, np.nan, det)
        new = np.stack([(ca * n[..., 1] - na[..., 1] * cst) / det,
                        (na[..., 0] * cst - ca * n[..., 0]) / det], axis=-1)
        if undistort:
            new = camera.distort_normalized(new.reshape(-1, 2)).reshape(M, 4, 2)
        moved = np.abs(new - c0).max(axis=(1, 2))
        usable &= np.all(np.isfinite(new), axis=(1, 2)) & (moved <= np.maximum(3.0, 2 * half))
        work = np.where(usable[:, None, None], new, c0)
    out = np.where(usable[:, None, None], work, c0)
    if return_sigma:
        return out, np.where(usable, scatter_px, np.nan), n_points
    return out


def line_corner_covariance(quad: np.ndarray, scatter: float, n_points: np.ndarray,
                           margin: float) -> np.ndarray:
    """Covariance (8, 8) of a marker's corners (TL, TR, BR, BL; x, y) from its edge fits.

    Each side's line, fitted to ``n`` points of scatter ``s`` spread over ``span = L - 2
    margin``, has an offset noise ``s / sqrt(n)`` and a tilt noise ``s sqrt(12 / n) / span``;
    a corner moves with the ends of its two lines, so the corners of one marker are
    correlated (a whole side shifts), which independent corner noise would miss.
    """
    q = np.asarray(quad, float).reshape(4, 2)
    centre = q.mean(axis=0)
    D = np.zeros((8, 8))
    var = np.zeros(8)
    for side in range(4):
        a, b = q[side], q[(side + 1) % 4]
        L = float(np.linalg.norm(b - a))
        u = (b - a) / max(L, 1e-12)
        nrm = np.array([u[1], -u[0]])
        if nrm @ ((a + b) / 2 - centre) < 0:
            nrm = -nrm
        n = max(float(n_points[side]), 3.0)
        span = max(L - 2 * margin, 0.25 * L)
        var[2 * side] = scatter ** 2 / n  # offset
        var[2 * side + 1] = 12 * scatter ** 2 / (n * span ** 2)  # tilt
        for corner, sign in ((side, -1.0), ((side + 1) % 4, 1.0)):
            D[2 * corner:2 * corner + 2, 2 * side] += nrm
            D[2 * corner:2 * corner + 2, 2 * side + 1] += sign * nrm * L / 2
    return D @ np.diag(var) @ D.T


# -- tracker ------------------------------------------------------------------------------


class MapTracker:
    """Tracks the robot of an :class:`ArucoMap` in images (see the module docstring).

    Parameters
    ----------
    aruco_map : ArucoMap
    camera : CameraModel or None
        Without one, every answer is not ok (a sheet-plane homography corrects neither the
        parallax nor the distortion); its estimate is under ``uncorrected``.
    refine : {"edges", "subpix", "none"}
        Corner refinement: line fits along the marker edges (default), OpenCV's
        ``CORNER_REFINE_SUBPIX``, or none.
    uncertainty : bool
        Compute ``u_x_mm, u_y_mm, u_theta_deg`` (costs ~50 small PnP solves per image).
    corner_bias_px : float
        Standard uncertainty of a corner's localisation bias (px per coordinate, independent
        between corners): what the edge-point scatter does not show and repeats at a pose
        (anti-aliasing, blur, the print's edge). A systematic term.
    """

    def __init__(self, aruco_map: ArucoMap, camera: CameraModel | None = None,
                 refine: str = "edges", uncertainty: bool = True,
                 corner_bias_px: float = DEFAULT_CORNER_BIAS_PX) -> None:
        if aruco_map.robot is None:
            raise ValueError(f"{aruco_map.path or 'map'}: robot: missing (nothing to track)")
        if refine not in ("edges", "subpix", "none"):
            raise ValueError(f"refine must be edges, subpix or none, got {refine!r}")
        self.map = aruco_map
        self.camera = camera
        self.refine = refine
        self.uncertainty = uncertainty
        self.corner_bias_px = float(corner_bias_px)
        params = cv2.aruco.DetectorParameters()
        if refine == "subpix":
            params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        self.detector = cv2.aruco.ArucoDetector(aruco_dictionary(aruco_map.dictionary), params)
        self._bits = aruco_map.marker_bits
        ids = list(aruco_map.corner_markers)
        self._corner_ids = ids
        self._object = np.vstack([aruco_map.corner_object_points(i) for i in ids])

    # -- detection -----------------------------------------------------------------------
    def detect(self, gray: np.ndarray) -> dict[int, np.ndarray]:
        """Detected (and refined) marker corners {id: (4, 2) px} of the map's markers.

        Sets ``edge_noise`` {id: (edge-point scatter px, points per side)} from the fits.
        """
        self.edge_noise: dict[int, tuple[float, np.ndarray]] = {}
        corners, ids, _ = self.detector.detectMarkers(gray)
        out: dict[int, np.ndarray] = {}
        if ids is None:
            return out
        wanted = set(self._corner_ids) | set(self.map.robot.ids)
        flat = ids.ravel().tolist()
        # An id seen twice is ambiguous (a reflection, a second print): keep neither.
        keep = [k for k, mid in enumerate(flat) if mid in wanted and flat.count(mid) == 1]
        if not keep:
            return out
        quads = np.array([corners[k].reshape(4, 2) for k in keep], dtype=np.float64)
        if self.refine == "edges":
            quads, sig, npts = refine_markers(gray, quads, self._bits, self.camera,
                                              return_sigma=True)
            self.edge_noise = {int(flat[k]): (float(v), n) for k, v, n in zip(keep, sig, npts,
                                                                              strict=True)
                               if np.isfinite(v)}
        for k, quad in zip(keep, quads, strict=True):
            out[int(flat[k])] = quad
        return out

    def track(self, image: str | Path | np.ndarray, name: str | None = None) -> TrackResult:
        """Track one image (a path or a grey/BGR array); failures are results, not errors."""
        t0 = time.perf_counter()
        if isinstance(image, (str, Path)):
            name = str(image) if name is None else name
            gray = cv2.imread(str(image), cv2.IMREAD_GRAYSCALE)
            if gray is None:
                return _fail(name, "cannot be read as an image", t0)
        else:
            gray = np.asarray(image)
            if gray.ndim == 3:
                gray = cv2.cvtColor(gray, cv2.COLOR_BGR2GRAY)
            if gray.dtype != np.uint8:
                gray = np.clip(gray, 0, 255).astype(np.uint8)
        if gray.size == 0 or float(cv2.meanStdDev(gray[::4, ::4])[1][0, 0]) < 1.0:
            return _fail(name, "blank image (no contrast)", t0)
        if self.camera is not None and self.camera.image_size is not None:
            h, w = gray.shape[:2]
            if (w, h) != tuple(self.camera.image_size):
                return _fail(name, f"image is {w}x{h} but the camera calibration is for "
                                   f"{self.camera.image_size[0]}x{self.camera.image_size[1]}", t0)
        corners = self.detect(gray)
        result = self.pose_from_corners(corners, name, self.edge_noise)
        return _with_time(result, time.perf_counter() - t0)

    # -- geometry ------------------------------------------------------------------------
    def pose_from_corners(self, corners: Mapping[int, np.ndarray], name: str | None = None,
                          edge_noise: Mapping[int, tuple[float, np.ndarray]] | None = None
                          ) -> TrackResult:
        """Pose of the robot from marker corners {id: (4, 2) px} (OpenCV corner order).

        ``edge_noise`` {id: (edge-point scatter px, points per side)} from the edge fits
        gives every marker's correlated corner covariance for the uncertainties
        (:func:`line_corner_covariance`); without it the corners are taken as independent,
        with the noise the sheet's PnP (or homography) residuals show.
        """
        missing = [i for i in self._corner_ids if i not in corners]
        if missing:
            return _fail(name, "corner marker" + ("s " if len(missing) > 1 else " ")
                         + ", ".join(map(str, missing)) + " not found")
        robot = self.map.robot
        hidden = [i for i in robot.ids if i not in corners]
        if hidden:
            which = "origin" if hidden[0] == robot.origin_marker else "front"
            return _fail(name, f"robot {which} marker {hidden[0]} not found (hidden?)")
        sheet_px = np.vstack([np.asarray(corners[i], float).reshape(4, 2)
                              for i in self._corner_ids])
        robot_px = np.vstack([np.asarray(corners[i], float).reshape(4, 2) for i in robot.ids])
        if self.camera is not None:
            sheet_n = self.camera.undistort_points(sheet_px)
            robot_n = self.camera.undistort_points(robot_px)
            solved = self._solve_calibrated(sheet_n, robot_n)
            if solved is None:
                return _fail(name, "sheet pose (PnP on the corner markers) failed")
            pose, centres, rms_n = solved
            rms_px = rms_n * 0.5 * (self.camera.fx + self.camera.fy)
            method, warnings = "pnp-ray", ()
            # Per-coordinate corner noise from the PnP residuals: sqrt(SSR / (2N - 6)).
            sigma_in = rms_n * np.sqrt(len(sheet_n) / max(2 * len(sheet_n) - 6, 1))
        else:
            solved = self._solve_homography(sheet_px, robot_px)
            if solved is None:
                return _fail(name, "homography from the corner markers failed")
            pose, _, rms_px = solved
            what = (f"the robot markers' height ({robot.marker_height_mm:g} mm, parallax) and "
                    if robot.marker_height_mm > 0 else "")
            return TrackResult(
                name, False, error="no camera calibration: a sheet-plane homography corrects "
                f"neither {what}the lens distortion, and no uncertainty can be stated for "
                "them; track with --camera CAMERA.yaml", method="homography",
                sheet_rms_px=float(rms_px),
                uncorrected={"x_mm": float(pose[0]), "y_mm": float(pose[1]),
                             "theta_deg": float(wrap_deg(pose[2]))})
        u_rand = u_sys = None
        sources: tuple[str, ...] = ()
        if self.uncertainty:
            cov_sheet, cov_robot = self._corner_covariances(sheet_n, robot_n, edge_noise,
                                                            float(sigma_in))
            u_rand = self._uncertainty(sheet_n, robot_n, cov_sheet, cov_robot)
            u_sys, sources = self._systematic(sheet_px, robot_px)
            b = self.corner_bias_px / (0.5 * (self.camera.fx + self.camera.fy))
            u_bias = self._uncertainty(sheet_n, robot_n, b * b * np.eye(sheet_n.size),
                                       b * b * np.eye(robot_n.size)) if b > 0 else None
            if u_sys is not None and u_bias is not None and u_bias[0] is not None:
                u_sys = tuple(float(np.hypot(a, c)) for a, c in zip(u_sys, u_bias, strict=True))
                sources = (*sources, f"corner localisation bias ({self.corner_bias_px:g} px)")
        u = (None, None, None)
        if u_rand is not None and u_rand[0] is not None and u_sys is not None:
            u = tuple(float(np.hypot(a, b)) for a, b in zip(u_rand, u_sys, strict=True))
        elif u_rand is not None:
            u = u_rand
        markers = {str(i): [float(v) for v in centres[k]] for k, i in enumerate(robot.ids)}
        return TrackResult(name, True, float(pose[0]), float(pose[1]), wrap_deg(pose[2]),
                           None, *u, method=method, sheet_rms_px=float(rms_px),
                           markers=markers, warnings=warnings,
                           u_random=None if u_rand is None or u_rand[0] is None else u_rand,
                           u_systematic=u_sys, systematic_sources=sources)

    def _systematic(self, sheet_px: np.ndarray, robot_px: np.ndarray
                    ) -> tuple[tuple[float, float, float] | None, tuple[str, ...]]:
        """Systematic standard uncertainties of (x, y, theta): the camera's intrinsics
        covariance, the sheet's print scale and the marker-height tolerance, each carried
        through the whole pipeline (undistortion, sheet PnP, rays) by central differences
        of one standard deviation."""
        cam, amap = self.camera, self.map
        saved = getattr(self, "_last_pnp", None)

        def pose_of(camera=cam, scale=1.0, height=None):
            out = self._solve_calibrated(camera.undistort_points(sheet_px),
                                         camera.undistort_points(robot_px), scale, height)
            return None if out is None else out[0]

        def derivative(fp, fm, h):
            if fp is None or fm is None:
                return None
            d = fp - fm
            d[2] = wrap_deg(d[2])
            return d / (2 * h)

        cov = np.zeros((3, 3))
        sources = []
        try:
            names, C = cam.intrinsics_covariance()
            if names:
                J = np.zeros((3, len(names)))
                for j, key in enumerate(names):
                    h = math.sqrt(C[j, j])
                    col = derivative(pose_of(_perturbed(cam, key, h)),
                                     pose_of(_perturbed(cam, key, -h)), h)
                    if col is None:
                        return None, ()
                    J[:, j] = col
                cov += J @ C @ J.T
                sources.append("camera intrinsics (" + ", ".join(names) + ")")
            if amap.print_scale_std > 0:
                h = amap.print_scale_std
                col = derivative(pose_of(scale=1 + h), pose_of(scale=1 - h), h)
                if col is None:
                    return None, ()
                cov += np.outer(col, col) * h**2
                sources.append(f"sheet print scale (std {h:g})")
            rob = amap.robot
            if rob.marker_height_std_mm > 0:
                h = rob.marker_height_std_mm
                col = derivative(pose_of(height=rob.marker_height_mm + h),
                                 pose_of(height=rob.marker_height_mm - h), h)
                if col is None:
                    return None, ()
                cov += np.outer(col, col) * h**2
                sources.append(f"marker height (std {h:g} mm)")
        finally:
            self._last_pnp = saved
        u = np.sqrt(np.maximum(np.diag(cov), 0.0))
        return (float(u[0]), float(u[1]), float(u[2])), tuple(sources)

    def _robot_pose(self, plane_corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(x, y, theta_deg) and marker centres from robot corners on their plane (map mm)."""
        robot = self.map.robot
        quads = plane_corners.reshape(-1, 4, 2)
        centres = quads.mean(axis=1)
        if robot.front_marker is not None:
            d = centres[1] - centres[0]
            fo = robot.front_offset
            theta = math.atan2(d[1], d[0]) - math.atan2(fo[1], fo[0])
        else:
            q = quads[0]  # TL, TR, BR, BL: x axis TL->TR, y axis BL->TL
            ex = (q[1] - q[0]) + (q[2] - q[3])
            ey = (q[0] - q[3]) + (q[1] - q[2])
            v = ex + np.array([ey[1], -ey[0]])  # ey turned -90 deg onto ex
            theta = math.atan2(v[1], v[0])
        ox, oy = robot.origin_offset_mm
        ct, st = math.cos(theta), math.sin(theta)
        origin = centres[0] + [ct * ox - st * oy, st * ox + ct * oy]
        return np.array([origin[0], origin[1], math.degrees(theta)]), centres

    def _solve_calibrated(self, sheet_n: np.ndarray, robot_n: np.ndarray, scale: float = 1.0,
                          height: float | None = None):
        """PnP of the sheet from normalised corner coordinates, then the robot on its plane
        (``scale``: the sheet printed that much larger; ``height``: another marker height)."""
        obj = self._object * scale
        I3 = np.eye(3)
        img = sheet_n.reshape(-1, 1, 2)
        # A plane seen nearly square-on has two IPPE poses that fit almost equally well;
        # refine both and keep the better, or noise flips the tilt (and x, y at height).
        n_sol, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, img, I3, None,
                                                     flags=cv2.SOLVEPNP_IPPE)
        if not n_sol:
            return None
        best = None
        for rv, tv in zip(rvecs, tvecs, strict=True):
            R, t, res, _ = solve_pnp(obj, sheet_n, _NORMALISED, cv2.Rodrigues(rv)[0], tv.ravel())
            err = float(np.sum(res**2))
            if best is None or err < best[0]:
                best = (err, cv2.Rodrigues(R)[0], t.reshape(3, 1))
        err, rvec, tvec = best
        rms = float(np.sqrt(err / len(sheet_n)))
        out = self._robot_on_plane(rvec, tvec, robot_n, height)
        if out is None:
            return None
        self._last_pnp = (rvec, tvec)
        return out[0], out[1], rms

    def _robot_on_plane(self, rvec: np.ndarray, tvec: np.ndarray, robot_n: np.ndarray,
                        height: float | None = None):
        """Intersect the robot-corner rays with the plane z = marker height (map frame)."""
        R = cv2.Rodrigues(rvec)[0]
        t = np.asarray(tvec, dtype=np.float64).reshape(3)
        C = -R.T @ t  # camera centre in the map frame
        d = np.column_stack([robot_n, np.ones(len(robot_n))]) @ R  # rows: R^T (x, y, 1)
        h = self.map.robot.marker_height_mm if height is None else height
        if np.any(np.abs(d[:, 2]) < 1e-12):
            return None
        lam = (h - C[2]) / d[:, 2]
        if np.any(lam <= 0):
            return None
        P = C + lam[:, None] * d
        return self._robot_pose(P[:, :2])

    def _solve_homography(self, sheet_px: np.ndarray, robot_px: np.ndarray):
        obj = self._object[:, :2]
        H, _ = cv2.findHomography(sheet_px, obj, 0)
        if H is None:
            return None
        self._last_H = H
        back = cv2.perspectiveTransform(obj.reshape(-1, 1, 2), np.linalg.inv(H)).reshape(-1, 2)
        rms = float(np.sqrt(np.mean(np.sum((back - sheet_px) ** 2, axis=1))))
        plane = cv2.perspectiveTransform(robot_px.reshape(-1, 1, 2), H).reshape(-1, 2)
        pose, centres = self._robot_pose(plane)
        return pose, centres, rms

    def _corner_covariances(self, sheet: np.ndarray, robot: np.ndarray,
                            edge_noise: Mapping[int, tuple[float, np.ndarray]] | None,
                            sigma_resid: float) -> tuple[np.ndarray, np.ndarray]:
        """Block-diagonal corner covariances of the sheet and robot corners (their units)."""
        ids_s, ids_r = self._corner_ids, list(self.map.robot.ids)
        scale = (0.5 * (self.camera.fx + self.camera.fy)) if self.camera is not None else 1.0
        have = edge_noise and all(i in edge_noise for i in ids_s + ids_r)
        if not have:
            s2 = sigma_resid ** 2 if np.isfinite(sigma_resid) else 0.0
            return s2 * np.eye(sheet.size), s2 * np.eye(robot.size)

        def blocks(ids, pts):
            out = np.zeros((pts.size, pts.size))
            for k, mid in enumerate(ids):
                scatter, n = edge_noise[mid]
                out[8 * k:8 * k + 8, 8 * k:8 * k + 8] = line_corner_covariance(
                    pts[4 * k:4 * k + 4], scatter / scale, n, 4.5 / scale)
            return out

        C_s, C_r = blocks(ids_s, sheet), blocks(ids_r, robot)
        # Residuals larger than the edge fits predict (a model error, a warped sheet) scale
        # the budget up; never down.
        predicted = float(np.sqrt(np.mean(np.diag(C_s))))
        if np.isfinite(sigma_resid) and predicted > 0 and sigma_resid > predicted:
            factor = (sigma_resid / predicted) ** 2
            C_s, C_r = C_s * factor, C_r * factor
        return C_s, C_r

    def _uncertainty(self, sheet: np.ndarray, robot: np.ndarray, cov_sheet: np.ndarray,
                     cov_robot: np.ndarray) -> tuple[float | None, float | None, float | None]:
        """Random standard uncertainties of (x, y, theta) for the given corner covariances
        (normalised units): the sheet pose covariance ``A C A^T`` with ``A = (J^T J)^-1 J^T``
        from the PnP Jacobian (``cv2.projectPoints``), carried through the ray intersection
        together with the robot corners' own covariance (central differences)."""
        if not (np.any(cov_sheet) or np.any(cov_robot)):
            return (None, None, None)

        def diff(fp, fm, step):
            d = fp - fm
            d[2] = wrap_deg(d[2])
            return d / (2 * step)

        rvec, tvec = self._last_pnp
        jac = cv2.projectPoints(self._object, rvec, tvec, np.eye(3), None)[1][:, :6]
        try:
            A = np.linalg.solve(jac.T @ jac, jac.T)
        except np.linalg.LinAlgError:
            return (None, None, None)
        cov_pose = A @ cov_sheet @ A.T
        p0 = np.concatenate([rvec.ravel(), tvec.ravel()])
        steps = np.array([1e-6] * 3 + [1e-3] * 3)
        J_pose = np.zeros((3, 6))
        for k in range(6):
            pp, pm = p0.copy(), p0.copy()
            pp[k] += steps[k]
            pm[k] -= steps[k]
            fp = self._robot_on_plane(pp[:3], pp[3:], robot)
            fm = self._robot_on_plane(pm[:3], pm[3:], robot)
            if fp is None or fm is None:
                return (None, None, None)
            J_pose[:, k] = diff(fp[0], fm[0], steps[k])
        x0 = robot.ravel()
        step = 1e-7
        J_c = np.zeros((3, x0.size))
        for k in range(x0.size):
            xp, xm = x0.copy(), x0.copy()
            xp[k] += step
            xm[k] -= step
            fp = self._robot_on_plane(rvec, tvec, xp.reshape(-1, 2))
            fm = self._robot_on_plane(rvec, tvec, xm.reshape(-1, 2))
            if fp is None or fm is None:
                return (None, None, None)
            J_c[:, k] = diff(fp[0], fm[0], step)
        cov = J_pose @ cov_pose @ J_pose.T + J_c @ cov_robot @ J_c.T
        u = np.sqrt(np.maximum(np.diag(cov), 0.0))
        return (float(u[0]), float(u[1]), float(u[2]))


def _perturbed(camera: CameraModel, key: str, delta: float) -> CameraModel:
    """``camera`` with one intrinsic parameter (of :data:`STD_KEYS`) moved by ``delta``."""
    K = camera.camera_matrix.copy()
    d = camera.dist_coeffs.copy()
    where = {"fx": (0, 0), "fy": (1, 1), "cx": (0, 2), "cy": (1, 2)}
    if key in where:
        K[where[key]] += delta
    else:
        d[STD_KEYS.index(key) - 4] += delta
    return CameraModel(K, d, camera.image_size)


def _with_time(result: TrackResult, dt: float) -> TrackResult:
    from dataclasses import replace

    return replace(result, time_s=dt)
