"""Pinhole camera with OpenCV's 5-coefficient distortion: the model, its file formats.

A :class:`CameraModel` is what calibration produces and what the synthetic renderer, the
target-pose estimator and the ArUco map tracker consume. Frames follow DESIGN.md:
``T_cam_obj`` is the 4x4 pose of an object frame in the camera frame (maps object
coordinates into camera coordinates); the camera frame is OpenCV's (x right, y down,
z forward along the optical axis). Pixel centres sit at integer coordinates.

Two file formats load:

- CAMERA.yaml (written by :func:`save_camera`)::

      image_size: [w, h]
      camera_matrix: [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]
      dist_coeffs: [k1, k2, p1, p2, k3]
      rms_px: 0.21          # optional
      std: {fx: .., ...}    # optional; 0 or a missing entry = fixed (not estimated)
      covariance: [[..], ..]            # optional, full covariance of the intrinsics ...
      covariance_parameters: [fx, ..]   # ... naming its rows (of fx fy cx cy k1 k2 p1 p2 k3)

  The covariance (else the std, as independent) is what :meth:`CameraModel.intrinsics_covariance`
  gives the pose estimators, which propagate it into every pose as its systematic part.

- OpenCV FileStorage YAML (``%YAML:1.0``, ``!!opencv-matrix``) with ``camera_matrix`` and
  ``dist_coeff`` or ``distortion_coefficients`` (``image_width``/``image_height`` when present).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from seeprobe.conventions import load_yaml_text
from seeprobe.conventions.files import read_text

__all__ = [
    "CameraModel",
    "load_camera",
    "save_camera",
    "STD_KEYS",
    "intrinsics_jacobian_columns",
]

#: Order of the intrinsic standard deviations of ``cv2.calibrateCameraExtended``.
STD_KEYS = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")
#: Where fx, fy, cx, cy sit in the camera matrix.
_K_ENTRY = {"fx": (0, 0), "fy": (1, 1), "cx": (0, 2), "cy": (1, 2)}


def _is_covariance(C: np.ndarray) -> bool:
    """Finite, symmetric and positive semi-definite, judged on the correlation matrix (the
    parameters' scales differ by 10 orders: fx in px^2, p1 dimensionless)."""
    if not np.all(np.isfinite(C)):
        return False
    d = np.diag(C)
    if np.any(d < 0):
        return False
    s = np.sqrt(np.where(d > 0, d, 1.0))
    R = C / np.outer(s, s)
    return bool(np.max(np.abs(R - R.T)) <= 1e-6 and np.min(np.linalg.eigvalsh((R + R.T) / 2))
                >= -1e-6)


def _distort(x: np.ndarray, y: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, ...]:
    """OpenCV's 5-coefficient distortion ``xd, yd`` of normalised coordinates and its
    Jacobian ``d(xd, yd)/d(x, y)`` (symmetric: ``j00, j01, j11``), sharing their terms."""
    k1, k2, p1, p2, k3 = d[:5]
    xx, yy, xy = x * x, y * y, x * y
    r2 = xx + yy
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    dr = 2 * k1 + r2 * (4 * k2 + 6 * k3 * r2)  # d(radial)/dx = dr * x
    return (x * radial + 2 * p1 * xy + p2 * (r2 + 2 * xx),
            y * radial + p1 * (r2 + 2 * yy) + 2 * p2 * xy,
            radial + dr * xx + 2 * p1 * y + 6 * p2 * x,
            dr * xy + 2 * p1 * x + 2 * p2 * y,
            radial + dr * yy + 6 * p1 * y + 2 * p2 * x)


def _newton_undistort(xd: np.ndarray, yd: np.ndarray, d: np.ndarray, iterations: int
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Plain Newton steps solving ``_distort(x, y) = (xd, yd)`` from ``(xd, yd)``; returns
    ``x, y`` and the Jacobian determinant at the last step's start."""
    x, y = xd.copy(), yd.copy()
    det = np.ones_like(x)
    for _ in range(iterations):
        mx, my, j00, j01, j11 = _distort(x, y, d)
        ex, ey = mx - xd, my - yd
        det = j00 * j11 - j01 * j01
        safe = np.where(np.abs(det) < 1e-12, 1e-12, det)
        x = x - (j11 * ex - j01 * ey) / safe
        y = y - (j00 * ey - j01 * ex) / safe
    return x, y, det


@dataclass(frozen=True, eq=False)
class CameraModel:
    """Intrinsics of one camera.

    Parameters
    ----------
    camera_matrix : ndarray, shape (3, 3)
        ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` in pixels.
    dist_coeffs : ndarray, shape (5,)
        OpenCV ``k1, k2, p1, p2, k3``.
    image_size : tuple of int or None
        ``(width, height)`` in pixels; ``None`` when the file did not say (OpenCV files).
    rms_px : float, optional
        RMS reprojection error of the calibration that produced the model.
    std : dict, optional
        Standard deviations keyed ``fx, fy, cx, cy, k1, k2, p1, p2, k3``.
    """

    camera_matrix: np.ndarray
    dist_coeffs: np.ndarray
    image_size: tuple[int, int] | None
    rms_px: float | None = None
    std: dict | None = field(default=None)
    covariance: np.ndarray | None = field(default=None)
    covariance_parameters: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if self.covariance is not None:
            C = np.asarray(self.covariance, dtype=np.float64)
            names = tuple(self.covariance_parameters or ())
            if C.shape != (len(names), len(names)) or not names:
                raise ValueError(f"covariance must be {len(names)}x{len(names)} "
                                 "(one row per covariance_parameters entry)")
            unknown = [p for p in names if p not in STD_KEYS]
            if unknown:
                raise ValueError(f"covariance_parameters: {unknown[0]!r} is not one of "
                                 f"{', '.join(STD_KEYS)}")
            if not _is_covariance(C):
                raise ValueError("covariance must be finite, symmetric, positive semi-definite")
            C = (C + C.T) / 2
            C.setflags(write=False)
            object.__setattr__(self, "covariance", C)
            object.__setattr__(self, "covariance_parameters", names)
        K = np.asarray(self.camera_matrix, dtype=np.float64)
        d = np.asarray(self.dist_coeffs, dtype=np.float64).reshape(-1)
        if K.shape != (3, 3):
            raise ValueError(f"camera_matrix must be 3x3, got shape {K.shape}")
        if d.size < 5:
            d = np.concatenate([d, np.zeros(5 - d.size)])
        if d.size != 5:
            raise ValueError(f"dist_coeffs must have 5 values (k1 k2 p1 p2 k3), got {d.size}")
        if not (np.all(np.isfinite(K)) and np.all(np.isfinite(d))):
            raise ValueError("camera_matrix and dist_coeffs must be finite")
        if K[0, 0] <= 0 or K[1, 1] <= 0:
            raise ValueError("camera_matrix focal lengths fx, fy must be positive")
        K.setflags(write=False)
        d.setflags(write=False)
        object.__setattr__(self, "camera_matrix", K)
        object.__setattr__(self, "dist_coeffs", d)
        if self.image_size is not None:
            w, h = (int(v) for v in self.image_size)
            if w <= 0 or h <= 0:
                raise ValueError(f"image_size must be positive, got {self.image_size}")
            object.__setattr__(self, "image_size", (w, h))

    # -- convenience -----------------------------------------------------------------------
    @classmethod
    def from_focal(
        cls,
        focal_px: float,
        image_size: tuple[int, int],
        dist_coeffs: Any = (0, 0, 0, 0, 0),
        principal_point: tuple[float, float] | None = None,
    ) -> CameraModel:
        """Square-pixel camera with the principal point at the image centre (or as given)."""
        w, h = image_size
        cx, cy = principal_point if principal_point is not None else ((w - 1) / 2, (h - 1) / 2)
        K = np.array([[focal_px, 0, cx], [0, focal_px, cy], [0, 0, 1]], dtype=np.float64)
        return cls(K, np.asarray(dist_coeffs, dtype=np.float64), (int(w), int(h)))

    @property
    def fx(self) -> float:
        return float(self.camera_matrix[0, 0])

    @property
    def fy(self) -> float:
        return float(self.camera_matrix[1, 1])

    @property
    def cx(self) -> float:
        return float(self.camera_matrix[0, 2])

    @property
    def cy(self) -> float:
        return float(self.camera_matrix[1, 2])

    def intrinsics_covariance(self) -> tuple[tuple[str, ...], np.ndarray]:
        """``(names, C)``: the covariance of the estimated intrinsics (of :data:`STD_KEYS`).

        The full ``covariance`` when the file has one, else ``std`` as independent terms.
        Parameters with a std of 0 or none are fixed (not estimated) and left out; a camera
        without either gives ``((), 0x0)`` (nothing to propagate).

        Examples
        --------
        >>> cam = CameraModel.from_focal(800, (640, 480))
        >>> cam.intrinsics_covariance()[0]
        ()
        """
        if self.covariance is not None:
            names = self.covariance_parameters
            keep = [i for i in range(len(names)) if self.covariance[i, i] > 0]
            return tuple(names[i] for i in keep), self.covariance[np.ix_(keep, keep)].copy()
        std = {k: float(v) for k, v in (self.std or {}).items()
               if k in STD_KEYS and v is not None and float(v) > 0}
        names = tuple(k for k in STD_KEYS if k in std)
        return names, np.diag([std[k] ** 2 for k in names])

    @property
    def has_distortion(self) -> bool:
        return bool(np.any(self.dist_coeffs != 0))

    def project(self, object_points: np.ndarray, T_cam_obj: np.ndarray) -> np.ndarray:
        """Project object points (N, 3) in mm, given in the object frame, to pixels (N, 2).

        Uses ``cv2.projectPoints`` (distortion included). Points behind the camera are
        returned as NaN.
        """
        pts = np.asarray(object_points, dtype=np.float64).reshape(-1, 3)
        T = np.asarray(T_cam_obj, dtype=np.float64)
        px = cv2.projectPoints(pts, cv2.Rodrigues(T[:3, :3])[0], T[:3, 3], self.camera_matrix,
                               self.dist_coeffs)[0].reshape(-1, 2)
        px[(T[:3, :3] @ pts.T)[2] + T[2, 3] <= 0] = np.nan
        return px

    def undistort_points(self, pixels: np.ndarray) -> np.ndarray:
        """Normalised image coordinates (N, 2) (``x/z, y/z``) of distorted pixels (N, 2).

        Damped Newton iterations on the 5-coefficient model with its analytic Jacobian,
        converged to ~1e-15. (``cv2.undistortPoints``' fixed-point iteration diverges
        towards the corners for strong higher-order terms such as the NXT camera's
        k2 = 0.34, k3 = -0.71, by tens of pixels.) Pixels beyond the fold of the model
        (where ``r_d(r)`` stops growing: such a calibration is over-fitted there) get the
        closest point the iteration reaches.
        """
        px = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        K = self.camera_matrix
        fx, fy, cx, cy, skew = K[0, 0], K[1, 1], K[0, 2], K[1, 2], K[0, 1]
        yd = (px[:, 1] - cy) / fy
        xd = (px[:, 0] - cx - skew * yd) / fx
        if not self.has_distortion:
            return np.column_stack([xd, yd])
        d = self.dist_coeffs
        # Fast path: three plain Newton steps from the distorted coordinates (converged to
        # ~1e-16 for ordinary lenses; a third of the cost of cv2.undistortPoints as the
        # start); points left unconverged, or on the far side of a fold (Jacobian
        # determinant <= 0, a second root), go through the damped iteration below.
        x, y, det = _newton_undistort(xd, yd, d, 3)
        mx, my = _distort(x, y, d)[:2]
        bad = ~((np.hypot(mx - xd, my - yd) < 1e-13) & (det > 0))
        if not bad.any():
            return np.column_stack([x, y])
        x[bad], y[bad] = xd[bad], yd[bad]
        active = np.flatnonzero(bad)
        for _ in range(40):
            xa, ya = x[active], y[active]
            mx, my, j00, j01, j11 = _distort(xa, ya, d)
            ex, ey = mx - xd[active], my - yd[active]
            norm0 = np.hypot(ex, ey)
            todo = norm0 > 1e-15
            if not todo.any():
                break
            active, xa, ya, norm0 = active[todo], xa[todo], ya[todo], norm0[todo]
            ex, ey, j00, j01, j11 = ex[todo], ey[todo], j00[todo], j01[todo], j11[todo]
            det = j00 * j11 - j01 * j01
            det = np.where(np.abs(det) < 1e-12, 1e-12, det)
            dx = (j11 * ex - j01 * ey) / det
            dy = (-j01 * ex + j00 * ey) / det
            # Backtracking: halve the step where it would grow the residual.
            step = np.ones_like(xa)
            for _ in range(6):
                mx, my = _distort(xa - step * dx, ya - step * dy, d)[:2]
                worse = np.hypot(mx - xd[active], my - yd[active]) > norm0
                if not worse.any():
                    break
                step = np.where(worse, step * 0.5, step)
            stuck = worse & (step < 0.03)
            x[active] = np.where(stuck, xa, xa - step * dx)
            y[active] = np.where(stuck, ya, ya - step * dy)
            active = active[~stuck]
            if active.size == 0:
                break
        return np.column_stack([x, y])

    def distort_normalized(self, normalized: np.ndarray) -> np.ndarray:
        """Pixels (N, 2) of normalised image coordinates (N, 2) (inverse of undistort)."""
        xy = np.asarray(normalized, dtype=np.float64).reshape(-1, 2)
        pts = np.column_stack([xy, np.ones(len(xy))])
        zero = np.zeros((3, 1))
        px = cv2.projectPoints(pts, zero, zero, self.camera_matrix, self.dist_coeffs)[0]
        return px.reshape(-1, 2)

    def shifted(self, offsets: Mapping[str, float]) -> CameraModel:
        """This camera with its intrinsics moved by ``offsets`` (of :data:`STD_KEYS`; px,
        1 for distortion): a simulated rig's true camera beside the declared one. Without
        std or covariance (a true camera states none).

        Examples
        --------
        >>> CameraModel.from_focal(800, (640, 480)).shifted({"fx": 2.0, "k1": -0.01}).fx
        802.0
        """
        K, d = self.camera_matrix.copy(), self.dist_coeffs.copy()
        for key, value in offsets.items():
            if key in _K_ENTRY:
                K[_K_ENTRY[key]] += value
            else:
                d[STD_KEYS.index(key) - 4] += value
        return CameraModel(K, d, self.image_size)

    def draw_intrinsics_error(self, rng: np.random.Generator) -> dict[str, float]:
        """One draw of an intrinsics error (px; 1 for distortion) from the declared
        :meth:`intrinsics_covariance` (CAMERA.yaml ``covariance:`` with its correlations,
        else ``std`` as independent), its parameters only: how a simulated rig's true
        camera differs from this declared one (:meth:`shifted`).

        Examples
        --------
        >>> CameraModel.from_focal(800, (640, 480)).draw_intrinsics_error(
        ...     np.random.default_rng(0))  # no std: an exact camera
        {}
        """
        names, C = self.intrinsics_covariance()
        delta = rng.multivariate_normal(np.zeros(len(names)), C) if names else []
        return {k: float(v) for k, v in zip(names, delta, strict=True)}

    def to_dict(self) -> dict[str, Any]:
        """The CAMERA.yaml / JSON document (plain lists and floats)."""
        doc: dict[str, Any] = {
            "image_size": list(self.image_size) if self.image_size is not None else None,
            "camera_matrix": [[float(v) for v in row] for row in self.camera_matrix],
            "dist_coeffs": [float(v) for v in self.dist_coeffs],
        }
        if self.rms_px is not None:
            doc["rms_px"] = float(self.rms_px)
        if self.std is not None:
            doc["std"] = {k: float(v) for k, v in self.std.items()}
        if self.covariance is not None:
            doc["covariance"] = [[float(v) for v in row] for row in self.covariance]
            doc["covariance_parameters"] = list(self.covariance_parameters)
        return doc


#: Columns of ``cv2.projectPoints``' Jacobian for each of :data:`STD_KEYS` (after rvec, tvec).
_JAC_COLUMN = {k: 6 + i for i, k in enumerate(STD_KEYS)}


def intrinsics_jacobian_columns(jacobian: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    """The columns of a ``cv2.projectPoints`` Jacobian (2N, 15+) for the intrinsics ``names``.

    Examples
    --------
    >>> intrinsics_jacobian_columns(np.arange(30.0).reshape(2, 15), ("fx", "k3")).tolist()
    [[6.0, 14.0], [21.0, 29.0]]
    """
    return np.asarray(jacobian)[:, [_JAC_COLUMN[k] for k in names]]


# -- files --------------------------------------------------------------------------------


def _matrix(value: Any, path: Path, name: str, shape: tuple[int, ...]) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{path}: {name}: not a numeric matrix") from None
    if arr.size != int(np.prod(shape)):
        raise ValueError(f"{path}: {name}: expected {'x'.join(map(str, shape))} values, "
                         f"got {arr.size}")
    return arr.reshape(shape)


def _load_opencv_storage(path: Path) -> CameraModel:
    try:
        return _read_opencv_storage(path)
    except (cv2.error, SystemError) as exc:  # a syntax error, data that does not fit rows x cols
        cause = exc.__cause__ if isinstance(exc, SystemError) and exc.__cause__ else exc
        reason = getattr(cause, "err", None) or str(cause).strip().splitlines()[-1]
        raise ValueError(f"{path}: cannot be read as OpenCV FileStorage YAML ({reason})") from None


def _read_opencv_storage(path: Path) -> CameraModel:
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    try:
        if not fs.isOpened():
            raise ValueError(f"{path}: cannot be read as OpenCV FileStorage YAML")
        K_node = fs.getNode("camera_matrix")
        if K_node.empty():
            raise ValueError(f"{path}: camera_matrix: missing")
        K = K_node.mat()
        if K is None:
            raise ValueError(f"{path}: camera_matrix: not an !!opencv-matrix")
        dist = None
        for name in ("dist_coeff", "distortion_coefficients", "dist_coeffs"):
            node = fs.getNode(name)
            if not node.empty():
                dist = node.mat()
                dist_name = name
                break
        if dist is None:
            raise ValueError(f"{path}: dist_coeff (or distortion_coefficients): missing")
        dist = dist.reshape(-1)
        if dist.size < 4:
            raise ValueError(f"{path}: {dist_name}: expected 5 values [k1, k2, p1, p2, k3], "
                             f"got {dist.size}")
        if dist.size > 5 and np.any(dist[5:] != 0):
            raise ValueError(f"{path}: {dist_name}: only the 5-coefficient model "
                             f"(k1 k2 p1 p2 k3) is supported, got {dist.size} values")
        w_node, h_node = fs.getNode("image_width"), fs.getNode("image_height")
        size = None
        if not w_node.empty() and not h_node.empty():
            size = (int(w_node.real()), int(h_node.real()))
        try:
            return CameraModel(_matrix(K, path, "camera_matrix", (3, 3)), dist[:5], size)
        except ValueError as exc:
            raise ValueError(exc.args[0] if str(exc).startswith(str(path))
                             else f"{path}: {exc}") from None
    finally:
        fs.release()


def load_camera(path: str | Path) -> CameraModel:
    """Load a camera model from CAMERA.yaml or an OpenCV FileStorage YAML file.

    Raises
    ------
    ValueError
        If the file is missing or cannot be read as a camera file; the message names the
        file and the field.
    """
    path = Path(path)
    text = read_text(path, "camera file", ValueError, errors="replace")
    if text.lstrip().startswith("%YAML:1") or "!!opencv-matrix" in text:
        return _load_opencv_storage(path)
    return camera_from_doc(load_yaml_text(text, str(path)), path)


def camera_from_doc(doc: Any, path: str | Path) -> CameraModel:
    """A camera model from a parsed CAMERA.yaml mapping; ``path`` names it in the errors
    (a file, or e.g. ``PLATFORM.yaml: camera`` for an inline one). Raises ``ValueError``."""
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: expected a mapping with camera_matrix, dist_coeffs, "
                         f"image_size")
    for key in ("camera_matrix", "dist_coeffs"):
        if key not in doc:
            raise ValueError(f"{path}: {key}: missing")
    K = _matrix(doc["camera_matrix"], path, "camera_matrix", (3, 3))
    d = np.asarray(doc["dist_coeffs"], dtype=object).reshape(-1)
    if d.size not in (4, 5):
        raise ValueError(f"{path}: dist_coeffs: expected 5 values [k1, k2, p1, p2, k3], "
                         f"got {d.size}")
    d = _matrix(list(d), path, "dist_coeffs", (d.size,))
    size = doc.get("image_size")
    if size is not None:
        if not (isinstance(size, (list, tuple)) and len(size) == 2
                and all(isinstance(v, int) and v > 0 for v in size)):
            raise ValueError(f"{path}: image_size: expected [width, height] in pixels")
        size = (int(size[0]), int(size[1]))
    rms = doc.get("rms_px")
    if rms is not None and (isinstance(rms, bool) or not isinstance(rms, (int, float))):
        raise ValueError(f"{path}: rms_px: expected a number")
    std = doc.get("std")
    if std is not None and not isinstance(std, dict):
        raise ValueError(f"{path}: std: expected a mapping {{fx: .., fy: .., ...}}")
    for key, value in (std or {}).items():
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise ValueError(f"{path}: std.{key}: expected a number, got {value!r}")
    cov, cov_names = doc.get("covariance"), doc.get("covariance_parameters")
    if (cov is None) != (cov_names is None):
        raise ValueError(f"{path}: covariance and covariance_parameters go together")
    if cov is not None:
        if not (isinstance(cov_names, list) and all(isinstance(p, str) for p in cov_names)):
            raise ValueError(f"{path}: covariance_parameters: expected a list of names"
                             f" ({', '.join(STD_KEYS)})")
        cov = _matrix(cov, path, "covariance", (len(cov_names), len(cov_names)))
    try:
        return CameraModel(K, d, size, None if rms is None else float(rms), std, cov,
                           None if cov_names is None else tuple(cov_names))
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def save_camera(model: CameraModel, path: str | Path, comment: str | None = None) -> Path:
    """Write ``model`` as CAMERA.yaml (flow-style matrices, one row per line)."""
    path = Path(path)
    doc = model.to_dict()
    lines = []
    if comment:
        lines += [f"# {line}" for line in comment.splitlines()]
    if doc["image_size"] is not None:
        lines.append(f"image_size: [{doc['image_size'][0]}, {doc['image_size'][1]}]")
    rows = ", ".join("[" + ", ".join(repr(v) for v in row) + "]" for row in doc["camera_matrix"])
    lines.append(f"camera_matrix: [{rows}]")
    lines.append("dist_coeffs: [" + ", ".join(repr(v) for v in doc["dist_coeffs"]) + "]"
                 + "  # k1, k2, p1, p2, k3")
    if "rms_px" in doc:
        lines.append(f"rms_px: {doc['rms_px']!r}")
    if "std" in doc:
        lines.append("std: {" + ", ".join(f"{k}: {v!r}" for k, v in doc["std"].items()) + "}")
    if "covariance" in doc:
        lines.append("covariance_parameters: [" + ", ".join(doc["covariance_parameters"]) + "]")
        lines.append("covariance:  # of the intrinsics, rows as covariance_parameters")
        lines += ["  - [" + ", ".join(repr(v) for v in row) + "]" for row in doc["covariance"]]
    tmp = path.with_name(f".{path.name}.tmp")  # a failed write leaves the old file intact
    try:
        tmp.write_text("\n".join(lines) + "\n")
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
    return path
