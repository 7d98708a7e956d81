"""PLATFORM.yaml (nominal geometry) and MODEL.yaml (PLATFORM.yaml + identified errors).

PLATFORM.yaml::

    axes: {x: [1, 0, 0], y: [0, 1, 0], z: [0, 0, 1]}        # directions in M of X, Y, Z
    a_axis: {direction: [1, 0, 0], point_mm: [0, 0, -60]}   # the A line
    c_axis: {direction: [0, 0, 1], point_mm: [0, 0, 0]}     # the C line at a = 0
    T_Z_cam: {t_mm: [0, 0, 200], rotvec_deg: [180, 0, 0]}   # camera in the Z-carriage frame
    T_C_target: {t_mm: [-13, 13, 0], rotvec_deg: [180, 0, 0]}  # target in the C-table frame
    target: checkerboard:14x14:2
    camera: camera.yaml                                     # relative to this file
    limits: {x_mm: [-50, 50], ...}                          # optional
    focus_point_mm: [0, 0, 200]                             # optional, camera frame
    target_scale_std_ppm: 20                                # optional, print scale std

MODEL.yaml adds ``calibration:`` (identified errors in reported units, their standard
deviations, status, covariance, fit statistics) and holds the camera inline, so it works from
any folder.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from seeprobe.conventions import load_yaml_text
from seeprobe.conventions.errors import InputError
from seeprobe.conventions.files import read_text
from seeprobe.kinematics.model import MOTOR_COLUMNS, N_PARAMS, PARAMETERS, PlatformGeometry, phi_from_report
from seeprobe.kinematics.se3 import pose_from_t_rotvec

Vector3 = tuple[float, float, float]


class PlatformFileError(InputError, ValueError):
    """PLATFORM.yaml / MODEL.yaml cannot be used; the message names file, line and field."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


class _Axes(_Strict):
    x: Vector3 = (1.0, 0.0, 0.0)
    y: Vector3 = (0.0, 1.0, 0.0)
    z: Vector3 = (0.0, 0.0, 1.0)


class _Line(_Strict):
    direction: Vector3
    point_mm: Vector3 = (0.0, 0.0, 0.0)


class _Mount(_Strict):
    t_mm: Vector3
    rotvec_deg: Vector3 = (0.0, 0.0, 0.0)


class _Calibration(_Strict):
    model_config = ConfigDict(extra="allow", allow_inf_nan=True, frozen=True)
    errors: dict[str, float]
    std: dict[str, float] = Field(default_factory=dict)
    status: dict[str, Literal["identified", "fixed", "merged"]] = Field(default_factory=dict)


class _PlatformSpec(_Strict):
    axes: _Axes = Field(default_factory=_Axes)
    a_axis: _Line
    c_axis: _Line
    T_Z_cam: _Mount
    T_C_target: _Mount
    target: Annotated[str, Field(min_length=1)] = "checkerboard:14x14:2"
    camera: str | dict[str, Any] | None = None
    limits: dict[Literal[MOTOR_COLUMNS], tuple[float, float]] = Field(  # type: ignore[valid-type]
        default_factory=dict
    )
    focus_point_mm: Vector3 | None = None
    #: standard uncertainty of the target's print scale (ppm): the prior of the refinement
    target_scale_std_ppm: Annotated[float, Field(ge=0)] = 0.0
    calibration: _Calibration | None = None
    description: str = ""


@dataclass(frozen=True)
class Platform:
    """A loaded PLATFORM.yaml or MODEL.yaml.

    ``camera`` is an absolute path (PLATFORM.yaml), an inline camera mapping (MODEL.yaml), or
    ``None``; ``phi`` the identified errors (zeros for PLATFORM.yaml).
    """

    geometry: PlatformGeometry
    target: str
    camera: Path | dict[str, Any] | None
    focus_point_mm: np.ndarray
    phi: np.ndarray
    path: Path | None = None
    calibration: dict[str, Any] | None = None
    raw: dict[str, Any] = field(default_factory=dict)


def _lines(text: str) -> dict[tuple, int]:
    """Line (1-based) of every mapping key / sequence item path in a YAML text."""
    out: dict[tuple, int] = {}

    def walk(node: yaml.Node, path: tuple, above: frozenset[int] = frozenset()) -> None:
        out.setdefault(path, node.start_mark.line + 1)
        if id(node) in above:  # ``a: &x [*x]``: an alias inside its own anchor
            return
        above = above | {id(node)}
        if isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                key = path + (k.value,)
                out[key] = k.start_mark.line + 1
                walk(v, key, above)
        elif isinstance(node, yaml.SequenceNode):
            for i, v in enumerate(node.value):
                walk(v, path + (i,), above)

    try:
        root = yaml.compose(text)
    except yaml.YAMLError:
        return out
    if root is not None:
        walk(root, ())
    return out


def parse_platform(text: str, *, source: str = "<platform>", base_dir: Path | None = None,
                   ) -> Platform:
    """Validate PLATFORM.yaml / MODEL.yaml text; raise :class:`PlatformFileError`."""
    doc = load_yaml_text(text, source, PlatformFileError)
    if not isinstance(doc, dict):
        raise PlatformFileError(f"{source}:1: expected a mapping (axes, a_axis, c_axis, ...)")
    try:
        spec = _PlatformSpec.model_validate(doc)
    except ValidationError as exc:
        lines = _lines(text)
        err = exc.errors()[0]
        loc = tuple(err["loc"])
        line = next((lines[loc[:n]] for n in range(len(loc), -1, -1) if loc[:n] in lines), 1)
        msg = err["msg"].removeprefix("Value error, ")
        more = f" (and {len(exc.errors()) - 1} more problems)" if len(exc.errors()) > 1 else ""
        raise PlatformFileError(
            f"{source}:{line}: {'.'.join(map(str, loc)) or '<top>'}: {msg}{more}"
        ) from None
    try:
        geometry = PlatformGeometry(
            axis_directions=np.array([spec.axes.x, spec.axes.y, spec.axes.z]),
            a_direction=np.array(spec.a_axis.direction),
            a_point_mm=np.array(spec.a_axis.point_mm),
            c_direction=np.array(spec.c_axis.direction),
            c_point_mm=np.array(spec.c_axis.point_mm),
            T_Z_cam=pose_from_t_rotvec(spec.T_Z_cam.t_mm, spec.T_Z_cam.rotvec_deg),
            T_C_target=pose_from_t_rotvec(spec.T_C_target.t_mm, spec.T_C_target.rotvec_deg),
            limits={k: (float(lo), float(hi)) for k, (lo, hi) in spec.limits.items()},
        )
    except ValueError as exc:
        raise PlatformFileError(f"{source}: {exc}") from None
    for key, (lo, hi) in geometry.limits.items():
        if lo > hi:
            raise PlatformFileError(f"{source}: limits.{key}: lower limit {lo} > upper {hi}")
    camera: Path | dict[str, Any] | None
    if isinstance(spec.camera, str):
        camera = ((base_dir or Path.cwd()) / spec.camera).resolve()
    else:
        camera = spec.camera
    phi = np.zeros(N_PARAMS)
    calibration = None
    if spec.calibration is not None:
        try:
            phi = phi_from_report(spec.calibration.errors)
        except KeyError as exc:
            raise PlatformFileError(f"{source}: calibration.errors: {exc.args[0]}") from None
        calibration = doc["calibration"]
    if spec.focus_point_mm is not None:
        focus = np.array(spec.focus_point_mm, float)
    else:
        from seeprobe.kinematics.model import forward

        # the target origin at a = c = 0, x = y = z = 0 seen straight below the camera
        depth = forward(np.zeros(5), geometry)[0][2, 3]
        focus = np.array([0.0, 0.0, depth])
    return Platform(geometry, spec.target, camera, focus, phi, None, calibration, doc)


def load_platform(path: str | Path) -> Platform:
    """Load PLATFORM.yaml or MODEL.yaml; raise :class:`PlatformFileError`."""
    path = Path(path)
    text = read_text(path, "platform file", PlatformFileError)
    return replace(parse_platform(text, source=str(path), base_dir=path.resolve().parent),
                   path=path)


def model_document(platform: Platform, calibration: dict[str, Any],
                   camera: dict[str, Any]) -> dict[str, Any]:
    """MODEL.yaml content: the platform's own keys, the camera inline, the calibration."""
    doc = {k: v for k, v in platform.raw.items() if k not in ("calibration", "camera")}
    doc["camera"] = camera
    doc["calibration"] = calibration
    return doc


def calibration_section(result: Any, table: list[dict[str, Any]], **extra: Any) -> dict[str, Any]:
    """The ``calibration:`` section of MODEL.yaml from an identification result."""
    errors = {}
    std = {}
    status = {}
    for i, p in enumerate(PARAMETERS):
        errors[p.label] = float(result.phi[i] * p.to_report)
        std[p.label] = float(result.std[i] * p.to_report)
        status[p.label] = table[i]["status"]
    free_labels = [p.label for i, p in enumerate(PARAMETERS) if result.free[i]]
    return {
        **result.to_dict(),
        "errors": errors,
        "std": std,
        "status": status,
        "covariance": {"parameters": free_labels,
                       "matrix": result.covariance_report().tolist()},
        **extra,
    }
