"""Calibration targets from DESIGN.md's board specs.

``checkerboard:COLSxROWS:PITCH_MM`` counts *inner* corners;
``charuco:SQUARES_XxSQUARES_Y:SQUARE_MM:MARKER_MM:DICT`` counts *squares*.

Target frame (DESIGN.md): inner corner ``(i, j)`` is the object point
``(i * pitch, j * pitch, 0)``, ``i = 0..COLS-1`` along x, ``j = 0..ROWS-1`` along y,
``z = x × y``; the flat index of a corner is ``k = j * COLS + i`` (OpenCV's order for
``findChessboardCorners`` with ``patternSize=(COLS, ROWS)`` and ChArUco corner ids).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["CheckerboardSpec", "CharucoSpec", "parse_board", "aruco_dictionary",
           "dictionary_name"]


def dictionary_name(name: str) -> str:
    """OpenCV's name of a predefined ArUco dictionary, ``DICT_`` optional in ``name``.

    Examples
    --------
    >>> dictionary_name("4x4_50")
    'DICT_4X4_50'
    """
    key = name.strip().upper()
    return key if key.startswith("DICT_") else "DICT_" + key


def aruco_dictionary(name: str) -> cv2.aruco.Dictionary:
    """The predefined ArUco dictionary called ``name`` (``DICT_4X4_50``; ``4X4_50`` works too).

    Raises
    ------
    ValueError
        If OpenCV has no such predefined dictionary.
    """
    value = getattr(cv2.aruco, dictionary_name(name), None)
    if not isinstance(value, int):
        raise ValueError(f"unknown ArUco dictionary {name!r} (e.g. DICT_4X4_50, DICT_5X5_100)")
    return cv2.aruco.getPredefinedDictionary(value)


def _grid_points(cols: int, rows: int, pitch_mm: float) -> np.ndarray:
    j, i = np.mgrid[0:rows, 0:cols]
    pts = np.zeros((rows * cols, 3), dtype=np.float64)
    pts[:, 0] = i.ravel() * pitch_mm
    pts[:, 1] = j.ravel() * pitch_mm
    return pts


def _grid_centre(cols: int, rows: int, pitch_mm: float) -> np.ndarray:
    return np.array([(cols - 1) * pitch_mm / 2, (rows - 1) * pitch_mm / 2, 0.0])


def centred_pose(board, R: np.ndarray, centre_mm) -> np.ndarray:
    """``T_cam_target`` (4x4) with rotation ``R`` that puts the board's centre at ``centre_mm``."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(centre_mm, dtype=np.float64) - R @ board.centre_mm
    return T


@dataclass(frozen=True)
class CheckerboardSpec:
    """Plain checkerboard with ``cols x rows`` inner corners ``pitch_mm`` apart."""

    cols: int
    rows: int
    pitch_mm: float

    @property
    def pattern_size(self) -> tuple[int, int]:
        """``patternSize`` for ``cv2.findChessboardCorners``: (corners per row, rows)."""
        return (self.cols, self.rows)

    @property
    def n_corners(self) -> int:
        return self.cols * self.rows

    @property
    def squares(self) -> tuple[int, int]:
        """Number of squares along x and y (inner corners + 1)."""
        return (self.cols + 1, self.rows + 1)

    def object_points(self) -> np.ndarray:
        """Inner corners (cols*rows, 3) in mm in the target frame, flat index ``j*cols + i``."""
        return _grid_points(self.cols, self.rows, self.pitch_mm)

    @property
    def centre_mm(self) -> np.ndarray:
        """Centre of the inner-corner grid in the target frame (mm)."""
        return _grid_centre(self.cols, self.rows, self.pitch_mm)

    def spec(self) -> str:
        return f"checkerboard:{self.cols}x{self.rows}:{self.pitch_mm:g}"


@dataclass(frozen=True)
class CharucoSpec:
    """ChArUco board of ``squares_x x squares_y`` squares (inner corners one fewer each way)."""

    squares_x: int
    squares_y: int
    square_mm: float
    marker_mm: float
    dictionary: str

    @property
    def cols(self) -> int:
        """Inner corners along x."""
        return self.squares_x - 1

    @property
    def rows(self) -> int:
        """Inner corners along y."""
        return self.squares_y - 1

    @property
    def pitch_mm(self) -> float:
        return self.square_mm

    @property
    def n_corners(self) -> int:
        return self.cols * self.rows

    def object_points(self) -> np.ndarray:
        """Inner corners (cols*rows, 3) in mm, index = ChArUco corner id ``j*cols + i``."""
        return _grid_points(self.cols, self.rows, self.square_mm)

    @property
    def centre_mm(self) -> np.ndarray:
        """Centre of the inner-corner grid in the target frame (mm)."""
        return _grid_centre(self.cols, self.rows, self.square_mm)

    def cv_board(self) -> cv2.aruco.CharucoBoard:
        """The OpenCV board (its own frame has the board's outer corner at the origin; its
        corner ``k`` sits at ``object_points()[k] + (square_mm, square_mm, 0)``)."""
        return cv2.aruco.CharucoBoard((self.squares_x, self.squares_y), float(self.square_mm),
                                      float(self.marker_mm), aruco_dictionary(self.dictionary))

    def detect_corners(self, gray: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The board's corners in a grey uint8 image (``cv2.aruco.CharucoDetector``, its own
        refinement): pixels (N, 2) and their ids (N,) (``object_points()`` indices)."""
        corners, ids = cv2.aruco.CharucoDetector(self.cv_board()).detectBoard(gray)[:2]
        if ids is None:
            return np.zeros((0, 2)), np.zeros(0, int)
        return corners.reshape(-1, 2).astype(np.float64), ids.ravel()

    def spec(self) -> str:
        return (f"charuco:{self.squares_x}x{self.squares_y}:{self.square_mm:g}:"
                f"{self.marker_mm:g}:{self.dictionary}")


_SIZE = re.compile(r"^\s*(\d+)\s*[xX×]\s*(\d+)\s*$")


def _size(text: str, spec: str, what: str) -> tuple[int, int]:
    m = _SIZE.match(text)
    if not m:
        raise ValueError(f"board spec {spec!r}: {what} must look like 7x5, got {text!r}")
    return int(m.group(1)), int(m.group(2))


def _length(text: str, spec: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"board spec {spec!r}: {what} must be a number in mm, "
                         f"got {text!r}") from None
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"board spec {spec!r}: {what} must be positive, got {text!r}")
    return value


def parse_board(spec: str) -> CheckerboardSpec | CharucoSpec:
    """Parse ``checkerboard:COLSxROWS:PITCH_MM`` or ``charuco:SXxSY:SQUARE_MM:MARKER_MM:DICT``.

    Raises
    ------
    ValueError
        With a one-line message saying what is wrong with the spec.
    """
    parts = [p.strip() for p in str(spec).split(":")]
    kind = parts[0].lower()
    if kind == "checkerboard":
        if len(parts) != 3:
            raise ValueError(f"board spec {spec!r}: expected checkerboard:COLSxROWS:PITCH_MM "
                             f"(inner corners, e.g. checkerboard:7x7:25)")
        cols, rows = _size(parts[1], spec, "COLSxROWS (inner corners)")
        if cols < 2 or rows < 2:
            raise ValueError(f"board spec {spec!r}: need at least 2x2 inner corners")
        return CheckerboardSpec(cols, rows, _length(parts[2], spec, "PITCH_MM"))
    if kind == "charuco":
        if len(parts) != 5:
            raise ValueError(f"board spec {spec!r}: expected "
                             f"charuco:SQUARES_XxSQUARES_Y:SQUARE_MM:MARKER_MM:DICT "
                             f"(e.g. charuco:7x5:30:22:DICT_4X4_50)")
        sx, sy = _size(parts[1], spec, "SQUARES_XxSQUARES_Y")
        if sx < 3 or sy < 3:
            raise ValueError(f"board spec {spec!r}: need at least 3x3 squares")
        square = _length(parts[2], spec, "SQUARE_MM")
        marker = _length(parts[3], spec, "MARKER_MM")
        if marker >= square:
            raise ValueError(f"board spec {spec!r}: MARKER_MM ({marker:g}) must be smaller "
                             f"than SQUARE_MM ({square:g})")
        dictionary = dictionary_name(parts[4])
        try:
            d = aruco_dictionary(dictionary)
        except ValueError as exc:
            raise ValueError(f"board spec {spec!r}: {exc}") from None
        n_markers = (sx * sy) // 2
        if d.bytesList.shape[0] < n_markers:
            raise ValueError(f"board spec {spec!r}: {dictionary} has "
                             f"{d.bytesList.shape[0]} markers, the board needs {n_markers}")
        return CharucoSpec(sx, sy, square, marker, dictionary)
    raise ValueError(f"board spec {spec!r}: unknown kind {parts[0]!r} "
                     f"(checkerboard:COLSxROWS:PITCH_MM or charuco:SXxSY:SQ_MM:MK_MM:DICT)")
