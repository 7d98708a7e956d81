"""Five-axis kinds: ``five-axis-calibration``, ``five-axis-repeats``, ``single-axis-distance``.

The platform (nominal geometry, target, camera, travel limits) comes from PLATFORM.yaml,
named by ``platform`` relative to the protocol file; the camera section's ``calibration``
may replace the platform's camera and its ``noise_sigma`` / ``blur_sigma_px`` drive the
synthetic camera. ``device.driver: simulated`` is the embedded platform of the paper with a
hidden true Φ drawn from ``seed``; ``grbl`` moves real axes (the synthetic camera then renders
the simulated world at the positions the controller reports).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, StrictBool, StrictInt, field_validator

from seeprobe.protocol.sections import (
    CameraSection,
    ConditionBase,
    DeviceBase,
    NonNegativeFloat,
    PositiveFloat,
    ProtocolBase,
    StrictModel,
)

Axis = Literal["x", "y", "z", "a", "c"]
LinearAxis = Literal["x", "y", "z"]
Vector3 = tuple[float, float, float]
AngleRange = tuple[float, float]


class RigErrors(StrictModel):
    """Sizes of the simulated rig's errors outside the model (ISO 230-1 style), drawn once per
    platform from the seed; defaults are a small precision stage in an ordinary lab."""

    scale_ppm: NonNegativeFloat = Field(8.0, description="positioning scale error, ± per axis")
    periodic_um: NonNegativeFloat = Field(1.5, description="periodic (lead-screw) error")
    period_mm: PositiveFloat = 7.0
    straightness_um: NonNegativeFloat = Field(
        1.0, description="1σ quadratic bow over the half travel, per transverse direction")
    angular_urad: NonNegativeFloat = Field(
        5.0, description="1σ roll/pitch/yaw growing linearly over the half travel")
    half_travel_mm: PositiveFloat = 50.0
    drift_um: NonNegativeFloat = Field(1.0, description="thermal drift of the camera over the run")
    target_scale_ppm: NonNegativeFloat = Field(20.0, description="1σ print scale of the target")
    target_flatness_um: NonNegativeFloat = Field(1.0, description="1σ bow of the target")


class FiveAxisDevice(DeviceBase):
    """The axes; for ``driver: simulated`` the error model of the simulated platform."""

    unmodelled_errors: StrictBool = Field(
        True, description="the real-rig errors (rig_errors, camera.calibration_error) on; "
                          "false: every one of them off (the exact model)"
    )
    rig_errors: RigErrors = Field(default_factory=RigErrors)
    encoder_noise_um: NonNegativeFloat = 0.5
    encoder_noise_deg: NonNegativeFloat = 0.0003
    repeatability_um: NonNegativeFloat = 0.3
    repeatability_deg: NonNegativeFloat = 0.0003
    backlash_um: NonNegativeFloat = 1.5
    backlash_deg: NonNegativeFloat = 0.001
    approach_mm: NonNegativeFloat = Field(
        0.5, description="every target is approached from below by this much (one side)"
    )
    approach_deg: NonNegativeFloat = 0.5


class Optics(StrictModel):
    """The synthetic camera's lens: thin-lens depth of field and the pixel noise of corners."""

    aperture_mm: NonNegativeFloat = 4.0
    focus_distance_mm: PositiveFloat | None = Field(
        None, description="best-focus distance; default the focus point's depth"
    )
    corner_noise_px: NonNegativeFloat = Field(
        0.02, description="pixel noise of measurement: corners (matched to the image pipeline)"
    )
    roi_margin_px: Annotated[StrictInt, Field(ge=8)] = 24
    workers: Annotated[StrictInt, Field(ge=0)] = Field(
        2, description="processes measuring images in parallel (0: in the run's process)"
    )


class CalibrationError(StrictModel):
    """How far the camera file is from the simulated true camera: the file minus the truth.

    ``offsets`` (explicit, px / 1) win; else one draw per run from ``std`` (default: the camera
    file's own ``covariance``, correlations kept, else its ``std``), from the run's own seed
    stream."""

    std: dict[Literal["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"],
              NonNegativeFloat] | None = None
    offsets: dict[Literal["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"], float] | None = None


class FiveAxisCamera(CameraSection):
    calibration_error: CalibrationError = Field(default_factory=CalibrationError)


class _FiveAxisBase(ProtocolBase):
    measurement: Literal["ideal", "camera", "corners"] = "camera"
    camera: FiveAxisCamera = Field(default_factory=FiveAxisCamera)
    platform: Annotated[str, Field(min_length=1)] = "platforms/paper-platform.yaml"
    device: FiveAxisDevice = Field(default_factory=FiveAxisDevice)
    optics: Optics = Field(default_factory=Optics)
    focus_point_mm: Vector3 | None = Field(
        None, description="(x0, y0, z0) in the camera frame; default the platform's"
    )


class Identification(StrictModel):
    poses: Annotated[StrictInt, Field(ge=1)] = 50
    method: Literal["gauss-newton", "lm"] = "gauss-newton"
    optimise_o1: StrictBool = False
    a_range_deg: AngleRange | None = None
    c_range_deg: AngleRange | None = None
    fix: list[str] = Field(default_factory=list, description="parameters held at nominal")
    max_iterations: Annotated[StrictInt, Field(ge=1)] = Field(
        50, description="iterations of the two-step identification (Gauss-Newton / LM)")
    poses_file: str | None = Field(
        None, description="CSV of motor values (x_mm, y_mm, z_mm, a_deg, c_deg) instead of planning"
    )
    refine_camera: StrictBool = Field(
        True, description="identify the camera's intrinsics with the geometry from the corners "
                          "(the camera file's std as prior) where the run stored corners")


class Validation(StrictModel):
    poses: Annotated[StrictInt, Field(ge=0)] = 200
    tilt_amplitude_deg: float = 10.0
    a_start_deg: float = 0.0
    c_start_deg: float = 0.0


class FiveAxisCalibrationProtocol(_FiveAxisBase):
    kind: Literal["five-axis-calibration"]
    identification: Identification = Field(default_factory=Identification)
    validation: Validation = Field(default_factory=Validation)

    @field_validator("repeats")
    @classmethod
    def _one_session(cls, value: int) -> int:
        if value != 1:
            raise ValueError("a calibration is one session (repeats: 1); run it again for another")
        return value


class PoseCondition(ConditionBase):
    """A pose of the repeatability test: ``nominal`` holds all of x_mm, y_mm, z_mm, a_deg, c_deg."""


class Bidirectional(StrictModel):
    """ISO 230-2 bidirectional runs of one linear axis (a = c = 0, the others at focus)."""

    axis: LinearAxis = "x"
    targets_mm: list[float] | None = Field(
        None, description="target positions; default 8 irregularly spaced over ±30 mm (the board in view)"
    )
    runs: Annotated[StrictInt, Field(ge=1)] = 5
    overrun_mm: PositiveFloat = 1.0


class FiveAxisRepeatsProtocol(_FiveAxisBase):
    kind: Literal["five-axis-repeats"]
    repeats: Annotated[StrictInt, Field(ge=1)] = 30
    conditions: list[PoseCondition] = Field(
        default_factory=list, description="poses P1..; default five planned at focus"
    )
    bidirectional: Bidirectional | None = Field(default_factory=Bidirectional)

    @field_validator("conditions")
    @classmethod
    def _poses(cls, value: list[PoseCondition]) -> list[PoseCondition]:
        need = {"x_mm", "y_mm", "z_mm", "a_deg", "c_deg"}
        for cond in value:
            missing = need - set(cond.nominal)
            if missing:
                raise ValueError(
                    f"condition {cond.name!r}: nominal needs {', '.join(sorted(missing))}"
                )
        return value


class DistanceCheck(StrictModel):
    axes: list[LinearAxis] = Field(default_factory=lambda: ["x", "y", "z"], min_length=1)
    step_mm: float = 1.0
    steps: Annotated[StrictInt, Field(ge=1)] = 10

    @field_validator("step_mm")
    @classmethod
    def _nonzero(cls, value: float) -> float:
        if value == 0:
            raise ValueError("step_mm must not be 0")
        return value


class SingleAxisDistanceProtocol(_FiveAxisBase):
    kind: Literal["single-axis-distance"]
    distance: DistanceCheck = Field(default_factory=DistanceCheck)
    start: dict[Literal["x_mm", "y_mm", "z_mm", "a_deg", "c_deg"], float] = Field(
        default_factory=dict,
        description="start motor values; a, c default 0 and x, y, z to the focus pose",
    )


__all__ = ["FiveAxisCalibrationProtocol", "FiveAxisRepeatsProtocol", "SingleAxisDistanceProtocol",
           "PositiveFloat"]
