"""``diffdrive-runs``: a differential-drive robot driven along declared paths (the NXT study)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from seeprobe.protocol.sections import (
    ConditionBase,
    DeviceBase,
    NonNegativeFloat,
    PositiveFloat,
    ProtocolBase,
    StrictModel,
)


class DiffDriveDevice(DeviceBase):
    """The robot and, for ``driver: simulated``, its error model (ground truth in the store)."""

    speed_mm_s: PositiveFloat = 180.0
    duration_s: PositiveFloat = 3.0
    turn_rate_pct: Annotated[float, Field(ge=0, lt=100)] = 10.0
    wheel_base_mm: PositiveFloat = 120.0
    right_wheel_bias_pct: float = 2.0
    traction_noise_pct: NonNegativeFloat = 0.6
    start_noise_mm: NonNegativeFloat = 1.5
    start_noise_deg: NonNegativeFloat = 0.4


class Pose2D(StrictModel):
    x_mm: float
    y_mm: float
    theta_deg: float = 0.0

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.x_mm, self.y_mm, self.theta_deg)


class DiffDriveCondition(ConditionBase):
    """A path: ``straight``, or an arc to the ``left``/``right`` at the device's turn rate."""

    path: Literal["straight", "left", "right"] | None = None

    @model_validator(mode="after")
    def _named_path(self) -> DiffDriveCondition:
        if self.path is None and self.name not in ("straight", "left", "right"):
            raise ValueError(f"path: missing: the name {self.name!r} is not a path "
                             "(straight, left or right)")
        return self

    def path_name(self) -> str:
        return self.path or self.name


class DiffDriveProtocol(ProtocolBase):
    kind: Literal["diffdrive-runs"]
    device: DiffDriveDevice = Field(default_factory=DiffDriveDevice)
    start_pose: Pose2D = Pose2D(x_mm=150.0, y_mm=342.9, theta_deg=0.0)
    samples: list[Literal["start", "end"]] = Field(default_factory=lambda: ["start", "end"], min_length=1)
    conditions: list[DiffDriveCondition] = Field(min_length=1)
