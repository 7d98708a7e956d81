"""The simulated five-axis platform of the paper and the world it moves.

- :func:`draw_true_errors` — the hidden true Φ, drawn from the seed at the paper's scale
  (≈ 100 µm mean position error and ≈ 0.1–0.3° orientation error of the uncalibrated model).
- :class:`SimulatedFiveAxis` — a :class:`~seeprobe.devices.base.MotionController`: travel
  limits, positioning scatter, backlash (reversal) on every axis, encoder noise (≈ 0.5 µm), and
  the carriage's true position behind the encoder value.
- :class:`PlatformWorld` — where the target really is for given true axis positions:
  ``F(Q_true, Φ_true)`` plus, per linear axis, the unmodelled position-dependent errors
  (an 8 ppm scale error and a 1.5 µm periodic error of 7 mm period, phases from the seed).

A hardware controller (``driver: grbl``) may be combined with the world: the synthetic camera
then renders the scene at the positions the controller reports.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from seeprobe.devices.base import DeviceFault
from seeprobe.kinematics import NAMES, PARAMETERS, PlatformGeometry, forward, free_mask

AXES = ("x", "y", "z", "a", "c")
LINEAR = ("x", "y", "z")

#: 1σ of the hidden errors (reported units: mm, deg), chosen so that the uncalibrated model
#: is off by ≈ 100 µm and ≈ 0.1–0.3° on the validation circle, as in the paper.
TRUE_ERROR_SIGMA: dict[str, float] = {
    "E_B0A": 0.02,
    "E_C0A": 0.02,
    "E_Y0C": 0.030,
    "E_A0C": 0.02,
    "E_B0C": 0.02,
    "E_C0Y": 0.005,
    "E_A0Z": 0.005,
    "E_B0Z": 0.005,
    "T_Z_cam.t_x": 0.035,
    "T_Z_cam.t_y": 0.035,
    "T_Z_cam.t_z": 0.035,
    "T_Z_cam.r_x": 0.01,
    "T_Z_cam.r_y": 0.01,
    "T_Z_cam.r_z": 0.10,
    "T_C_target.t_x": 0.035,
    "T_C_target.t_y": 0.035,
    "T_C_target.t_z": 0.035,
    "T_C_target.r_x": 0.15,
    "T_C_target.r_y": 0.15,
    "T_C_target.r_z": 0.15,
}


def draw_true_errors(seed: int) -> np.ndarray:
    """The hidden true error vector Φ (internal units mm, rad) of the platform ``seed``.

    Only parameters of the identified basis get an error; the merged ones (E_Y0A, E_Z0A,
    E_X0C, E_A0A, E_C0C) are carried by the mounts by construction, so the truth is stated in
    the same basis as what is identified.
    """
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x5A7E]))
    phi = np.zeros(len(NAMES))
    ident = free_mask()
    for i, p in enumerate(PARAMETERS):
        sigma = TRUE_ERROR_SIGMA.get(p.name, 0.0)
        value = rng.normal(0.0, sigma)
        if ident[i]:
            phi[i] = value / p.to_report
    return phi


@dataclass(frozen=True)
class UnmodelledErrors:
    """Position-dependent errors the model does not have, per linear axis (mm in, mm out)."""

    scale_ppm: np.ndarray  # (3,) signed scale error of x, y, z
    periodic_um: float = 1.5
    period_mm: float = 7.0
    phase_rad: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @classmethod
    def draw(cls, seed: int, scale_ppm: float = 8.0, periodic_um: float = 1.5,
             period_mm: float = 7.0) -> UnmodelledErrors:
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x0E77]))
        return cls(
            scale_ppm=scale_ppm * rng.choice([-1.0, 1.0], 3),
            periodic_um=periodic_um,
            period_mm=period_mm,
            phase_rad=rng.uniform(0, 2 * np.pi, 3),
        )

    def apply(self, q_linear_mm: np.ndarray) -> np.ndarray:
        """Effective carriage displacement for true axis positions ``(N, 3)``."""
        q = np.asarray(q_linear_mm, float)
        periodic = 1e-3 * self.periodic_um * np.sin(2 * np.pi * q / self.period_mm + self.phase_rad)
        return q * (1.0 + 1e-6 * self.scale_ppm) + periodic


@dataclass(frozen=True)
class PlatformWorld:
    """Where the target truly is: ``T_cam_target = F(Q_eff, Φ_true)``.

    Parameters
    ----------
    geometry : the nominal geometry (what PLATFORM.yaml says).
    phi_true : hidden error vector.
    unmodelled : position-dependent errors of the linear axes, or ``None``.
    """

    geometry: PlatformGeometry
    phi_true: np.ndarray
    unmodelled: UnmodelledErrors | None = None

    @classmethod
    def from_seed(cls, geometry: PlatformGeometry, seed: int, unmodelled_errors: bool = True,
                  ) -> PlatformWorld:
        return cls(geometry, draw_true_errors(seed),
                   UnmodelledErrors.draw(seed) if unmodelled_errors else None)

    def T_cam_target(self, q_true: Mapping[str, float] | np.ndarray) -> np.ndarray:
        """True target pose(s) in the camera frame for true axis positions."""
        Q = _as_array(q_true)
        if self.unmodelled is not None:
            Q = Q.copy()
            Q[:, :3] = self.unmodelled.apply(Q[:, :3])
        return forward(Q, self.geometry, self.phi_true)

    def describe(self) -> dict[str, Any]:
        from seeprobe.kinematics import phi_to_report

        out: dict[str, Any] = {"true_errors": phi_to_report(self.phi_true)}
        if self.unmodelled is not None:
            u = self.unmodelled
            out["unmodelled"] = {"scale_ppm": u.scale_ppm.tolist(), "periodic_um": u.periodic_um,
                                 "period_mm": u.period_mm, "phase_rad": u.phase_rad.tolist()}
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
        return {
            "driver": "simulated",
            "model": "five-axis XYZ camera / AC table",
            "limits": {k: list(v) for k, v in self.limits.items()},
            "encoder_noise_um": self.encoder_noise_um,
            "encoder_noise_deg": self.encoder_noise_deg,
            "repeatability_um": self.repeatability_um,
            "repeatability_deg": self.repeatability_deg,
            "backlash_um": self.backlash_um,
            "backlash_deg": self.backlash_deg,
        }

    # -- simulation only ------------------------------------------------------------------
    def reseed(self, rng: np.random.Generator) -> None:
        """Use ``rng`` for the noise of the next moves."""
        self.rng = rng

    def true_position(self) -> dict[str, float]:
        """Where the axes really are (the world renders from this)."""
        return dict(self._true)
