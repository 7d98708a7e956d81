"""The five-axis platform model ``S = F(Q, Φ)`` with ISO 230-7 position-independent errors.

Platform (the paper's): X, Y, Z carry the camera; A tilts and C turns the table that carries the
target. In the machine frame M::

    T_M_cam(Q)    = Trans(x·d_x + y·d_y + z·d_z) · T_Z_cam
    T_M_target(Q) = Rot(A-line, a) · Rot(C-line, c) · T_C_target
    T_cam_target  = T_M_cam⁻¹ · T_M_target

``Rot(line, θ)`` turns about a line (direction u through point p) by the right-hand rule about u;
the C-line is given at a = 0 and is carried by A; at a = c = 0 the C-table frame is M.

Φ = nominal geometry (:class:`PlatformGeometry`) + an error vector ``phi`` (:data:`PARAMETERS`),
internally in mm and radians. Every angular error is a small right-hand rotation about the named
machine axis applied to the nominal direction; every linear error a shift along the named axis:

- A-axis location: E_Y0A, E_Z0A (shift of the A-line), E_B0A, E_C0A (tilt of its direction
  about Y, Z);
- C relative to A (at a = 0): E_X0C, E_Y0C (shift of the C-line), E_A0C, E_B0C (tilt about X, Y);
- zero offsets: E_A0A, E_C0C (added to the commanded a, c);
- squareness of the linear axes: E_C0Y (Y direction turned about Z), E_A0Z, E_B0Z (Z direction
  turned about X, then Y); X is the reference direction;
- the camera mount ``T_Z_cam`` and target mount ``T_C_target``: translation (mm, in the parent
  frame) and a small rotation error about the mount's own axes, ``R = R_nominal·exp([r]×)``.

Five named errors cannot be separated from the others with a camera on XYZ and the target on
the table; they are *merged* (fixed at zero, their effect carried by the parameters named in
:data:`MERGED_INTO`). See :func:`default_status`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from seeprobe.kinematics.se3 import inv_T, make_T, pose_from_t_rotvec, rot_about_line, rot_axis_angle, trans

AXES = ("x", "y", "z", "a", "c")
MOTOR_COLUMNS = ("x_mm", "y_mm", "z_mm", "a_deg", "c_deg")

E_X = np.array([1.0, 0.0, 0.0])
E_Y = np.array([0.0, 1.0, 0.0])
E_Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class ParamSpec:
    """One entry of the error vector Φ: its name and unit at the interfaces."""

    name: str
    unit: str  # "mm" or "deg" (radians internally)

    @property
    def label(self) -> str:
        """The name with its unit, as used in JSON and YAML (``E_B0A_deg``)."""
        return f"{self.name}_{self.unit}"

    @property
    def to_report(self) -> float:
        """Factor from the internal unit (mm, rad) to the reported unit (mm, deg)."""
        return float(np.degrees(1.0)) if self.unit == "deg" else 1.0


def _mount(prefix: str) -> list[ParamSpec]:
    return [ParamSpec(f"{prefix}.{q}_{k}", unit) for q, unit in (("t", "mm"), ("r", "deg"))
            for k in "xyz"]


PARAMETERS: tuple[ParamSpec, ...] = tuple(
    # A-axis location, C relative to A, the zero offsets, the squareness of the linear axes
    [ParamSpec("E_Y0A", "mm"), ParamSpec("E_Z0A", "mm"), ParamSpec("E_B0A", "deg"),
     ParamSpec("E_C0A", "deg"),
     ParamSpec("E_X0C", "mm"), ParamSpec("E_Y0C", "mm"), ParamSpec("E_A0C", "deg"),
     ParamSpec("E_B0C", "deg"),
     ParamSpec("E_A0A", "deg"), ParamSpec("E_C0C", "deg"),
     ParamSpec("E_C0Y", "deg"), ParamSpec("E_A0Z", "deg"), ParamSpec("E_B0Z", "deg")]
    + _mount("T_Z_cam") + _mount("T_C_target")
)
N_PARAMS = len(PARAMETERS)
NAMES = tuple(p.name for p in PARAMETERS)
INDEX = {p.name: i for i, p in enumerate(PARAMETERS)}
TO_REPORT = np.array([p.to_report for p in PARAMETERS])

#: Named errors that are not separable, and what carries them.
MERGED_INTO: dict[str, str] = {
    "E_Y0A": "T_Z_cam translation and E_Y0C (a shift of the A-line is a shift of the camera "
    "and of the C-line)",
    "E_Z0A": "T_Z_cam translation (a shift of the A-line along Z moves the C-line along itself)",
    "E_A0A": "E_A0C, E_Y0C and T_C_target (a turn of A at a = 0 tilts and shifts the C-line and "
    "turns the target mount)",
    "E_X0C": "T_Z_cam and T_C_target translations (with A along X, a shift of the C-line along "
    "the A-line commutes with turning A: it moves camera and target alike)",
    "E_C0C": "T_C_target rotation (a turn of C at c = 0 is a turn of the target mount about C)",
}


def default_status() -> dict[str, str]:
    """``identified`` for every parameter but the four ``merged`` ones of :data:`MERGED_INTO`."""
    return {p.name: ("merged" if p.name in MERGED_INTO else "identified") for p in PARAMETERS}


def _unit(v: Any, what: str) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)) or np.linalg.norm(v) < 1e-12:
        raise ValueError(f"{what}: expected a non-zero 3-vector, got {v.tolist()}")
    return v / np.linalg.norm(v)


@dataclass(frozen=True)
class PlatformGeometry:
    """Nominal geometry of the platform (the Φ_d of Eq. 9), as in PLATFORM.yaml.

    Parameters
    ----------
    axis_directions : (3, 3) rows are the directions in M of the X, Y, Z axes (camera side).
    a_direction, a_point_mm : the A-line.
    c_direction, c_point_mm : the C-line at a = 0 (carried by A).
    T_Z_cam : camera in the Z-carriage frame.
    T_C_target : target (DESIGN.md board frame) in the C-table frame.
    limits : travel limits ``{"x_mm": (lo, hi), ...}``; missing axes are unlimited.
    """

    axis_directions: np.ndarray
    a_direction: np.ndarray
    a_point_mm: np.ndarray
    c_direction: np.ndarray
    c_point_mm: np.ndarray
    T_Z_cam: np.ndarray
    T_C_target: np.ndarray
    limits: dict[str, tuple[float, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        dirs = np.asarray(self.axis_directions, dtype=float).reshape(3, 3)
        axes = np.array([_unit(d, f"axes.{k}") for k, d in zip("xyz", dirs, strict=True)])
        if abs(np.linalg.det(axes)) < 1e-6:
            raise ValueError("axes: the X, Y, Z directions are not independent")
        object.__setattr__(self, "axis_directions", axes)
        object.__setattr__(self, "a_direction", _unit(self.a_direction, "a_axis.direction"))
        object.__setattr__(self, "c_direction", _unit(self.c_direction, "c_axis.direction"))
        object.__setattr__(self, "a_point_mm", np.asarray(self.a_point_mm, dtype=float))
        object.__setattr__(self, "c_point_mm", np.asarray(self.c_point_mm, dtype=float))
        object.__setattr__(self, "T_Z_cam", np.asarray(self.T_Z_cam, dtype=float))
        object.__setattr__(self, "T_C_target", np.asarray(self.T_C_target, dtype=float))

    @classmethod
    def paper(cls) -> PlatformGeometry:
        """The example platform of the issue: camera 200 mm above the C table, A 60 mm below."""
        return cls(
            axis_directions=np.eye(3),
            a_direction=E_X,
            a_point_mm=np.array([0.0, 0.0, -60.0]),
            c_direction=E_Z,
            c_point_mm=np.zeros(3),
            T_Z_cam=pose_from_t_rotvec([0.0, 0.0, 200.0], [180.0, 0.0, 0.0]),
            T_C_target=pose_from_t_rotvec([-13.0, 13.0, 0.0], [180.0, 0.0, 0.0]),
            limits={"x_mm": (-50.0, 50.0), "y_mm": (-50.0, 50.0), "z_mm": (-30.0, 30.0),
                    "a_deg": (-30.0, 30.0), "c_deg": (-180.0, 180.0)},
        )


@dataclass(frozen=True)
class Chain:
    """The chain's elements for one Φ (geometry with errors applied)."""

    D: np.ndarray  # (3, 3) columns: directions of X, Y, Z
    u_a: np.ndarray
    p_a: np.ndarray
    u_c: np.ndarray
    p_c: np.ndarray
    a0_rad: float
    c0_rad: float
    T_Z_cam: np.ndarray
    T_C_target: np.ndarray


def _mount_T(T_nominal: np.ndarray, dt: np.ndarray, dr: np.ndarray) -> np.ndarray:
    angle = np.linalg.norm(dr)
    dR = np.eye(3) if angle == 0 else rot_axis_angle(dr / angle, angle)
    return make_T(T_nominal[:3, :3] @ dR, T_nominal[:3, 3] + dt)


def chain(geometry: PlatformGeometry, phi: np.ndarray | None = None) -> Chain:
    """Apply the error vector ``phi`` (internal units) to the nominal geometry."""
    p = np.zeros(N_PARAMS) if phi is None else np.asarray(phi, dtype=float)
    if p.shape != (N_PARAMS,):
        raise ValueError(f"phi must have {N_PARAMS} entries, got shape {p.shape}")
    g = geometry
    e = {name: p[i] for i, name in enumerate(NAMES)}
    d_x = g.axis_directions[0]
    d_y = rot_axis_angle(E_Z, e["E_C0Y"]) @ g.axis_directions[1]
    d_z = rot_axis_angle(E_Y, e["E_B0Z"]) @ rot_axis_angle(E_X, e["E_A0Z"]) @ g.axis_directions[2]
    u_a = rot_axis_angle(E_Z, e["E_C0A"]) @ rot_axis_angle(E_Y, e["E_B0A"]) @ g.a_direction
    p_a = g.a_point_mm + np.array([0.0, e["E_Y0A"], e["E_Z0A"]])
    u_c = rot_axis_angle(E_X, e["E_A0C"]) @ rot_axis_angle(E_Y, e["E_B0C"]) @ g.c_direction
    p_c = g.c_point_mm + np.array([e["E_X0C"], e["E_Y0C"], 0.0])
    i_cam = INDEX["T_Z_cam.t_x"]
    i_tgt = INDEX["T_C_target.t_x"]
    return Chain(D=np.column_stack([d_x, d_y, d_z]), u_a=u_a, p_a=p_a, u_c=u_c, p_c=p_c,
                 a0_rad=float(e["E_A0A"]), c0_rad=float(e["E_C0C"]),
                 T_Z_cam=_mount_T(g.T_Z_cam, p[i_cam : i_cam + 3], p[i_cam + 3 : i_cam + 6]),
                 T_C_target=_mount_T(g.T_C_target, p[i_tgt : i_tgt + 3], p[i_tgt + 3 : i_tgt + 6]))


def as_motor_array(Q: Any) -> np.ndarray:
    """Motor values as ``(N, 5)`` (x, y, z in mm; a, c in degrees)."""
    Q = np.asarray(Q, dtype=float)
    if Q.ndim == 1:
        Q = Q[None, :]
    if Q.ndim != 2 or Q.shape[1] != 5:
        raise ValueError(f"motor values must be (N, 5) = x, y, z, a, c; got shape {Q.shape}")
    return Q


def T_M_cam(Q: Any, ch: Chain) -> np.ndarray:
    """Camera pose in M for motor values ``Q`` (N, 5)."""
    Q = as_motor_array(Q)
    return trans(Q[:, :3] @ ch.D.T) @ ch.T_Z_cam


def T_M_target(Q: Any, ch: Chain) -> np.ndarray:
    """Target pose in M for motor values ``Q`` (N, 5)."""
    Q = as_motor_array(Q)
    a = np.radians(Q[:, 3]) + ch.a0_rad
    c = np.radians(Q[:, 4]) + ch.c0_rad
    return rot_about_line(ch.u_a, ch.p_a, a) @ rot_about_line(ch.u_c, ch.p_c, c) @ ch.T_C_target


def forward(Q: Any, geometry: PlatformGeometry, phi: np.ndarray | None = None) -> np.ndarray:
    """``S = F(Q, Φ)`` (Eq. 9/11): ``T_cam_target`` ``(N, 4, 4)`` for motor values ``(N, 5)``."""
    ch = chain(geometry, phi)
    return inv_T(T_M_cam(Q, ch)) @ T_M_target(Q, ch)


def limit_violations(Q: Any, limits: dict[str, tuple[float, float]]) -> list[str]:
    """Human-readable list of motor values outside the travel limits (empty if none)."""
    Q = as_motor_array(Q)
    out: list[str] = []
    for j, col in enumerate(MOTOR_COLUMNS):
        if col not in limits:
            continue
        lo, hi = limits[col]
        bad = np.flatnonzero((Q[:, j] < lo - 1e-9) | (Q[:, j] > hi + 1e-9))
        for i in bad:
            out.append(f"pose {i + 1}: {col} = {Q[i, j]:.4f} outside [{lo:g}, {hi:g}]")
    return out


def phi_from_report(values: dict[str, float]) -> np.ndarray:
    """Error vector (internal units) from ``{"E_B0A_deg": .., "T_Z_cam.t_x_mm": ..}``.

    Mount translations are given as the full value (nominal + error) and converted by the
    caller; here every value is the *error* in the reported unit.
    """
    phi = np.zeros(N_PARAMS)
    labels = {p.label: i for i, p in enumerate(PARAMETERS)}
    for key, value in values.items():
        if key not in labels:
            raise KeyError(f"unknown parameter {key!r}; known: {', '.join(labels)}")
        phi[labels[key]] = float(value) / TO_REPORT[labels[key]]
    return phi


def phi_to_report(phi: np.ndarray) -> dict[str, float]:
    """``{"E_B0A_deg": value, ...}`` (errors in reported units) from the internal vector."""
    phi = np.asarray(phi, dtype=float)
    return {p.label: float(phi[i] * TO_REPORT[i]) for i, p in enumerate(PARAMETERS)}
