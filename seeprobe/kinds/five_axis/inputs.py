"""Reading the five-axis inputs: PLATFORM.yaml / MODEL.yaml, its camera and target, and
motors.csv; every problem is an :class:`InputError` naming the file, line and field."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from seeprobe.conventions import InputError
from seeprobe.kinematics import MOTOR_COLUMNS, NAMES
from seeprobe.kinematics.platform_file import Platform


def camera_of(platform: Platform, data_dir: Path | None = None):
    """The camera model: DATA_DIR/camera.yaml, else the one PLATFORM.yaml names or holds."""
    from seeprobe.vision.camera_model import camera_from_doc, load_camera

    try:
        if data_dir is not None and (data_dir / "camera.yaml").is_file():
            return load_camera(data_dir / "camera.yaml")
        if isinstance(platform.camera, Path):
            return load_camera(platform.camera)
        if isinstance(platform.camera, dict):
            return camera_from_doc(platform.camera, f"{platform.path}: camera")
    except (ValueError, KeyError) as exc:
        raise InputError(f"camera: {exc}") from None
    where = f"{data_dir}/camera.yaml" if data_dir is not None else "the platform's camera"
    raise InputError(f"{where}: no camera model (put camera.yaml in DATA_DIR or name one in "
                    "PLATFORM.yaml)")


def board_of(platform: Platform):
    """The platform's checkerboard target."""
    from seeprobe.vision.boards import CheckerboardSpec, parse_board

    try:
        board = parse_board(platform.target)
    except ValueError as exc:
        raise InputError(f"{platform.path}: target: {exc}") from None
    if not isinstance(board, CheckerboardSpec):
        raise InputError(f"{platform.path}: target: the platform calibration uses a checkerboard")
    return board


def read_motors_csv(path: Path, *, need_image: bool) -> tuple[list[str | None], np.ndarray,
                                                               list[str]]:
    """``(images, Q (N, 5), roles)`` of a motors.csv; raises :class:`InputError`."""
    import pandas as pd  # loaded only when a CSV is read

    need = (["image"] if need_image else []) + list(MOTOR_COLUMNS)
    if not path.is_file():
        raise InputError(f"{path}: no such file (expected columns {', '.join(need)})")
    try:
        with warnings.catch_warnings():
            # index_col=False: a row with more fields than the header is an error, not a
            # silent shift of the motor values into an index
            warnings.simplefilter("error", pd.errors.ParserWarning)
            frame = pd.read_csv(path, skipinitialspace=True, comment="#", index_col=False)
    except pd.errors.ParserWarning:
        raise InputError(f"{path}: cannot be read as CSV (a row has more fields than the "
                        "header)") from None
    except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as exc:
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(f"{path}: cannot be read as CSV ({reason})") from None
    missing = [c for c in need if c not in frame.columns]
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)} (has "
                        f"{', '.join(map(str, frame.columns))})")
    if frame.empty:
        raise InputError(f"{path}: no rows")
    Q = frame[list(MOTOR_COLUMNS)].apply(pd.to_numeric, errors="coerce").to_numpy(float)
    bad = np.argwhere(~np.isfinite(Q))
    if bad.size:
        r, c = bad[0]
        raise InputError(f"{path}:{r + 2}: {MOTOR_COLUMNS[c]}: not a number")
    images = [str(v) for v in frame["image"]] if "image" in frame.columns else [None] * len(Q)
    roles = [str(v).strip().lower() for v in frame["role"]] if "role" in frame.columns else (
        ["identification"] * len(Q))
    bad_roles = sorted(set(roles) - {"identification", "validation"})
    if bad_roles:
        raise InputError(f"{path}: role: expected identification or validation, got "
                        f"{bad_roles[0]!r}")
    return images, Q, roles


def fixed_names(fix: tuple[str, ...] | list[str]) -> tuple[str, ...]:
    """Parameter names of ``--fix``/``identification.fix``: ``e_x_mm`` is ``e_x``.

    Examples
    --------
    >>> fixed_names(["E_Y0A_mm", "E_Z0A"])
    ('E_Y0A', 'E_Z0A')
    """
    return tuple(f.rsplit("_", 1)[0] if f.rsplit("_", 1)[0] in NAMES else f for f in fix)


def encoder_sigma(linear_um: float, rotary_deg: float) -> np.ndarray:
    """Standard uncertainty of the motor values (x, y, z in mm; a, c in degrees).

    Examples
    --------
    >>> encoder_sigma(0.5, 0.001).tolist()
    [0.0005, 0.0005, 0.0005, 0.001, 0.001]
    """
    return np.array([linear_um * 1e-3] * 3 + [rotary_deg] * 2, float)
