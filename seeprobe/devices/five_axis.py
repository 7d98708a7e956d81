"""The simulated five-axis platform of the paper and the world it moves.

- :func:`draw_true_errors` — the hidden true Φ, drawn from the seed at the paper's scale
  (≈ 100 µm mean position error and ≈ 0.1–0.3° orientation error of the uncalibrated model).
- :class:`SimulatedFiveAxis` — a :class:`~seeprobe.devices.base.MotionController`: travel
  limits, positioning scatter, backlash (reversal) on every axis, encoder noise (≈ 0.5 µm), and
  the carriage's true position behind the encoder value.
- :class:`PlatformWorld` — where the target really is for given true axis positions:
  ``F(Q_true, Φ_true)`` plus the real-rig errors outside the model (:class:`UnmodelledErrors`:
  scale, periodic, straightness and angular errors of the linear axes, thermal drift, the
  target's print scale and bow), sizes in :data:`RIG_ERROR_DEFAULTS`, draws from the seed.
- :func:`draw_camera_error` — how far the camera file is from the true camera (one draw per run).

A hardware controller (``driver: grbl``) may be combined with the world: the synthetic camera
then renders the scene at the positions the controller reports.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np

from seeprobe.conventions.jsonclean import jsonable
from seeprobe.devices.base import DeviceFault
from seeprobe.kinematics import PARAMETERS, PlatformGeometry, forward, free_mask
from seeprobe.vision.camera_model import STD_KEYS, CameraModel

AXES = ("x", "y", "z", "a", "c")
LINEAR = ("x", "y", "z")

#: 1σ of the hidden errors (reported units: mm, deg), chosen so that the uncalibrated model
#: is off by ≈ 100 µm and ≈ 0.1–0.3° on the validation circle, as in the paper.
TRUE_ERROR_SIGMA: dict[str, float] = {"E_B0A": 0.02, "E_C0A": 0.02, "E_Y0C": 0.030, "E_A0C": 0.02,
                                      "E_B0C": 0.02, "E_C0Y": 0.005, "E_A0Z": 0.005, "E_B0Z": 0.005,
                                      "T_Z_cam.t_x": 0.035, "T_Z_cam.t_y": 0.035,
                                      "T_Z_cam.t_z": 0.035, "T_Z_cam.r_x": 0.01,
                                      "T_Z_cam.r_y": 0.01, "T_Z_cam.r_z": 0.10,
                                      "T_C_target.t_x": 0.035, "T_C_target.t_y": 0.035,
                                      "T_C_target.t_z": 0.035, "T_C_target.r_x": 0.15,
                                      "T_C_target.r_y": 0.15, "T_C_target.r_z": 0.15}


def draw_true_errors(seed: int) -> np.ndarray:
    """The hidden true error vector Φ (internal units mm, rad) of the platform ``seed``.

    Only parameters of the identified basis get an error; the merged ones (E_Y0A, E_Z0A,
    E_X0C, E_A0A, E_C0C) are carried by the mounts by construction, so the truth is stated in
    the same basis as what is identified.
    """
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x5A7E]))
    drawn = [rng.normal(0.0, TRUE_ERROR_SIGMA.get(p.name, 0.0)) / p.to_report for p in PARAMETERS]
    return np.where(free_mask(), drawn, 0.0)


#: realistic sizes of the real-rig errors outside the model (ISO 230-1 component errors of a
#: small precision stage, a photolithographic target, a lab without climate control); the
#: protocol's ``device.rig_errors`` overrides them, ``device.unmodelled_errors: false`` drops all
RIG_ERROR_DEFAULTS: dict[str, float] = {
    "scale_ppm": 8.0,            # positioning scale error per linear axis (signed, ±)
    "periodic_um": 1.5,          # periodic (lead-screw) error amplitude
    "period_mm": 7.0,
    "straightness_um": 1.0,      # 1σ of the quadratic bow over the half travel, per direction
    "angular_urad": 5.0,         # 1σ of pitch/yaw/roll changing linearly over the half travel
    "half_travel_mm": 50.0,
    "drift_um": 1.0,             # slow thermal drift of the camera side over the whole run
    "target_scale_ppm": 20.0,    # 1σ of the target's print scale
    "target_flatness_um": 1.0,   # 1σ of the target's bow (paraboloid sag at the grid's corner)
}


@dataclass(frozen=True)
class UnmodelledErrors:
    """Real-rig errors the model does not have (mm in, mm out), drawn once per platform.

    Per linear axis j (ISO 230-1 component errors): a scale error and a periodic error along
    the axis; straightness (a quadratic bow of the two transverse directions — the constant and
    linear parts would be offsets and squareness, which the model has); angular errors (roll,
    pitch, yaw growing linearly with the position: the camera turns as its carriage moves);
    a slow thermal drift of the camera side over the run; the target's print scale and bow.
    """

    scale_ppm: np.ndarray  # (3,) signed scale error of x, y, z
    periodic_um: float
    period_mm: float
    phase_rad: np.ndarray  # (3,)
    straightness_um: np.ndarray  # (3, 3) [axis, dir]
    angular_urad: np.ndarray  # (3, 3) [axis, about]
    half_travel_mm: float
    drift_um: np.ndarray  # (3,) over the run, in M
    target_scale_ppm: float
    target_flatness_um: float

    @classmethod
    def draw(cls, seed: int, sizes: Mapping[str, float] | None = None) -> UnmodelledErrors:
        """One draw of the rig's errors from the seed (own streams: never the step seeds)."""
        s = {**RIG_ERROR_DEFAULTS, **(sizes or {})}
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x0E77]))
        scale = s["scale_ppm"] * rng.choice([-1.0, 1.0], 3)
        phase = rng.uniform(0, 2 * np.pi, 3)
        # a second stream: the draws above keep the values they had before these were added
        rng2 = np.random.default_rng(np.random.SeedSequence([int(seed), 0x0E78]))
        straight = rng2.normal(0.0, s["straightness_um"], (3, 3)) * (1.0 - np.eye(3))
        angular = rng2.normal(0.0, s["angular_urad"], (3, 3))
        drift_dir = np.array([0.3, 0.3, 1.0]) * rng2.normal(0.0, 1.0, 3)
        drift = s["drift_um"] * drift_dir / max(np.linalg.norm(drift_dir), 1e-12)
        return cls(scale_ppm=scale, periodic_um=s["periodic_um"], period_mm=s["period_mm"],
                   phase_rad=phase, straightness_um=straight, angular_urad=angular,
                   half_travel_mm=s["half_travel_mm"], drift_um=drift,
                   target_scale_ppm=float(rng2.normal(0.0, s["target_scale_ppm"])),
                   target_flatness_um=float(rng2.normal(0.0, s["target_flatness_um"])))

    def apply(self, q_linear_mm: np.ndarray) -> np.ndarray:
        """Effective carriage displacement along each axis for true positions ``(N, 3)``."""
        q = np.asarray(q_linear_mm, float)
        periodic = 1e-3 * self.periodic_um * np.sin(2 * np.pi * q / self.period_mm + self.phase_rad)
        return q * (1.0 + 1e-6 * self.scale_ppm) + periodic

    def carriage_error(self, q_linear_mm: np.ndarray, progress: float = 0.0,
                       ) -> tuple[np.ndarray, np.ndarray]:
        """Transverse displacement (mm, in M) and rotation (rad, about M's axes) of the camera
        carriage, ``(N, 3)`` each, for true positions ``(N, 3)`` at ``progress`` (0..1) of the run."""
        u = np.asarray(q_linear_mm, float) / self.half_travel_mm
        dp = 1e-3 * (u**2) @ self.straightness_um + 1e-3 * float(progress) * self.drift_um
        dtheta = 1e-6 * u @ self.angular_urad
        return dp, dtheta

    def target_points(self, obj_mm: np.ndarray, centre_mm: np.ndarray) -> np.ndarray:
        """Where the printed corners truly are: scaled about the origin, bowed about the centre."""
        pts = np.asarray(obj_mm, float) * (1.0 + 1e-6 * self.target_scale_ppm)
        d = pts[:, :2] - np.asarray(centre_mm, float)[:2]
        r2 = np.sum(d**2, axis=1)
        sag = 1e-3 * self.target_flatness_um * r2 / max(float(r2.max()), 1e-12)
        pts[:, 2] += sag
        return pts

    def describe(self) -> dict[str, Any]:
        return jsonable(asdict(self))


#: intrinsics a camera calibration error can affect, in CAMERA.yaml's ``std`` order
INTRINSICS = STD_KEYS


def draw_camera_error(seed: int, std: Mapping[str, float] | None = None,
                      offsets: Mapping[str, float] | None = None,
                      camera: CameraModel | None = None) -> dict[str, float]:
    """The camera file minus the true camera, per intrinsic (px; 1 for distortion).

    Explicit ``offsets`` win; else one draw from the run's own stream
    (``SeedSequence([seed, 0xCA3E])``, never the per-step seeds): from ``camera``'s declared
    covariance when it has one (CAMERA.yaml ``covariance:``, correlations kept; the draw
    of :meth:`CameraModel.draw_intrinsics_error`, as the planar rig's), else one normal draw
    per parameter from ``std`` (default: the camera's own std).

    Examples
    --------
    >>> draw_camera_error(0, offsets={"cx": 2.0})["cx"]
    2.0
    """
    if offsets:
        return {k: float(offsets.get(k, 0.0)) for k in INTRINSICS}
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0xCA3E]))
    if std is None and camera is not None and camera.covariance is not None:
        drawn = camera.draw_intrinsics_error(rng)
        return {k: drawn.get(k, 0.0) for k in INTRINSICS}
    z = rng.standard_normal(len(INTRINSICS))
    if std is None:
        std = getattr(camera, "std", None) or {}
    return {k: float(std.get(k, 0.0) or 0.0) * float(zk) for k, zk in zip(INTRINSICS, z, strict=True)}


@dataclass(frozen=True)
class PlatformWorld:
    """Where the target truly is: ``T_cam_target = F(Q_eff, Φ_true)`` plus the real-rig errors.

    Parameters
    ----------
    geometry : the nominal geometry (what PLATFORM.yaml says).
    phi_true : hidden error vector.
    unmodelled : real-rig errors outside the model, or ``None``.
    """

    geometry: PlatformGeometry
    phi_true: np.ndarray
    unmodelled: UnmodelledErrors | None = None

    @classmethod
    def from_seed(cls, geometry: PlatformGeometry, seed: int, unmodelled_errors: bool = True,
                  sizes: Mapping[str, float] | None = None) -> PlatformWorld:
        return cls(geometry, draw_true_errors(seed),
                   UnmodelledErrors.draw(seed, sizes) if unmodelled_errors else None)

    def T_cam_target(self, q_true: Mapping[str, float] | np.ndarray, progress: float = 0.0,
                     ) -> np.ndarray:
        """True target pose(s) in the (true) camera frame for true axis positions."""
        Q = _as_array(q_true)
        u = self.unmodelled
        if u is None:
            return forward(Q, self.geometry, self.phi_true)
        Q = Q.copy()
        q_lin = Q[:, :3].copy()
        Q[:, :3] = u.apply(q_lin)
        T = forward(Q, self.geometry, self.phi_true)
        # the carriage shifted by dp and turned by dθ about its own origin: in the camera
        # frame, T_cam_target ← T_Z_cam⁻¹ · R(dθ)ᵀ · Trans(−dp) · T_Z_cam · T_cam_target
        from scipy.spatial.transform import Rotation

        from seeprobe.kinematics.model import chain
        from seeprobe.kinematics.se3 import inv_T

        T_Z_cam = chain(self.geometry, self.phi_true).T_Z_cam
        dp, dth = u.carriage_error(q_lin, progress)
        D = np.tile(np.eye(4), (Q.shape[0], 1, 1))
        R = Rotation.from_rotvec(dth).as_matrix()
        D[:, :3, :3] = np.transpose(R, (0, 2, 1))
        D[:, :3, 3] = -np.einsum("nij,nj->ni", D[:, :3, :3], dp)
        return inv_T(T_Z_cam) @ D @ T_Z_cam @ T

    def describe(self) -> dict[str, Any]:
        from seeprobe.kinematics import phi_to_report

        out: dict[str, Any] = {"true_errors": phi_to_report(self.phi_true)}
        if self.unmodelled is not None:
            out["unmodelled"] = self.unmodelled.describe()
        return out


def _as_array(q: Mapping[str, float] | np.ndarray) -> np.ndarray:
    if isinstance(q, Mapping):
        return np.array([[float(q[k]) for k in AXES]])
    Q = np.asarray(q, float)
    return Q[None, :] if Q.ndim == 1 else Q


@dataclass
class SimulatedFiveAxis:
    """A simulated X, Y, Z, A, C controller (implements ``MotionController``).

    Parameters
    ----------
    limits : travel limits ``{"x_mm": (lo, hi), ...}``; a move outside raises ``DeviceFault``
        (as a controller's soft limits would: an alarm, nothing moves).
    encoder_noise_um, encoder_noise_deg : noise of the reported positions.
    repeatability_um, repeatability_deg : scatter of where the axis settles.
    backlash_um, backlash_deg : reversal error: the carriage lags the motor by half of it
        against the last direction of motion.
    rng : noise source; experiments reseed it per step (``reseed``) so that a resumed run
        records what an uninterrupted one would.
    """

    limits: dict[str, tuple[float, float]] = field(default_factory=dict)
    encoder_noise_um: float = 0.5
    encoder_noise_deg: float = 0.0003
    repeatability_um: float = 0.3
    repeatability_deg: float = 0.0003
    backlash_um: float = 1.5
    backlash_deg: float = 0.001
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    axes: tuple[str, ...] = AXES

    def __post_init__(self) -> None:
        self._motor = dict.fromkeys(AXES, 0.0)
        self._direction = dict.fromkeys(AXES, 1.0)
        self._true = dict.fromkeys(AXES, 0.0)
        self._reported = dict.fromkeys(AXES, 0.0)
        self._connected = False

    # -- MotionController -----------------------------------------------------------------
    def connect(self) -> None:
        self._connected = True

    def home(self) -> None:
        self.move_to(dict.fromkeys(AXES, 0.0))

    def move_to(self, target: Mapping[str, float]) -> dict[str, float]:
        if not self._connected:
            raise DeviceFault("simulated five-axis platform: move before connect()")
        goal = {k: float(target.get(k, self._motor[k])) for k in AXES}
        for k, v in goal.items():
            key = f"{k}_{'mm' if k in LINEAR else 'deg'}"
            if key in self.limits:
                lo, hi = self.limits[key]
                if not lo - 1e-9 <= v <= hi + 1e-9:
                    raise DeviceFault(
                        f"simulated five-axis platform: soft limit, {key} = {v:.4f} outside "
                        f"[{lo:g}, {hi:g}] (last command G1 {k.upper()}{v:.4f})"
                    )
        # the same number of draws whatever moved: a step's outcome then depends only on its
        # own commands and seed (resume, look-ahead), not on where the axes came from
        settle_draw = self.rng.standard_normal(len(AXES))
        noise_draw = self.rng.standard_normal(len(AXES))
        for n, k in enumerate(AXES):
            lin = k in LINEAR
            step = goal[k] - self._motor[k]
            moved = abs(step) > 1e-9
            if moved:
                self._direction[k] = 1.0 if step > 0 else -1.0
                settle = self.repeatability_um * 1e-3 if lin else self.repeatability_deg
                self._motor[k] = goal[k] + settle * settle_draw[n]
            lag = 0.5 * (self.backlash_um * 1e-3 if lin else self.backlash_deg)
            self._true[k] = self._motor[k] - self._direction[k] * lag
            noise = self.encoder_noise_um * 1e-3 if lin else self.encoder_noise_deg
            self._reported[k] = self._motor[k] + noise * noise_draw[n]
        return dict(self._reported)

    def position(self) -> dict[str, float]:
        return dict(self._reported)

    def abort(self) -> None:
        pass

    def close(self) -> None:
        self._connected = False

    def describe(self) -> dict[str, Any]:
        return {"driver": "simulated", "model": "five-axis XYZ camera / AC table",
                **{f.name: jsonable(getattr(self, f.name)) for f in fields(self)
                   if f.name not in ("rng", "axes")}}

    # -- simulation only ------------------------------------------------------------------
    def reseed(self, rng: np.random.Generator) -> None:
        """Use ``rng`` for the noise of the next moves."""
        self.rng = rng

    def true_position(self) -> dict[str, float]:
        """Where the axes really are (the world renders from this)."""
        return dict(self._true)
