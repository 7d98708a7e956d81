"""Sections shared by every protocol kind: device, camera, analysis, and the base model."""

from __future__ import annotations

import re
from functools import partial
from typing import Annotated, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    StrictInt,
    field_validator,
    model_validator,
)

from seeprobe.conventions.analysis import ALL_METRICS, DEFAULT_POLICY, PolicyError, parse_outlier_policy

#: Device fields that describe the connection, not the experiment: left out of the protocol
#: hash, so a run can be resumed when a restarted controller comes back on another port.
#: ``homing`` and ``confirm_position`` prepare the machine (re-establish its position after an
#: alarm) and may be added on ``--resume``.
CONNECTION_FIELDS = ("port", "baud", "timeout_s", "homing", "confirm_position")
#: Optional top-level sections; when absent they are left out of the protocol hash.
OPTIONAL_SECTIONS = ("environment", "operator", "acceptance")

PositiveFloat = Annotated[float, Field(gt=0)]
NonNegativeFloat = Annotated[float, Field(ge=0)]
Repeats = Annotated[StrictInt, Field(ge=1, description="number of trials, an integer >= 1")]


def _known_driver(role: str, name: str) -> str:
    """``name`` if a built-in or installed driver of ``role`` has it (``seeprobe.devices``)."""
    from seeprobe.conventions.plugins import driver_names

    known = driver_names(role)
    if name not in known:
        raise ValueError(f"unknown {role} driver {name!r} (expected one of {', '.join(known)})")
    return name


class StrictModel(BaseModel):
    """Unknown keys, NaN and infinities are errors; models are immutable."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


class DeviceBase(StrictModel):
    """How the protocol's motion is produced: a simulated model, GRBL over serial, an operator."""

    driver: Annotated[str, AfterValidator(partial(_known_driver, "device"))] = Field(
        "simulated", description="simulated, grbl, manual, or a plugin's driver (seeprobe kinds)")
    port: str | None = Field(None, description="serial port of a grbl controller")
    baud: Annotated[StrictInt, Field(gt=0)] = 115200
    timeout_s: PositiveFloat = 10.0
    homing: StrictBool = False
    confirm_position: StrictBool = Field(
        False, description="the operator checked the machine position: unlock an alarm after "
        "which it may be lost (grbl), instead of refusing to run without homing")
    feed_mm_min: PositiveFloat = 600.0
    streaming: Literal["send-response", "character-counting"] = "send-response"


class CameraSection(StrictModel):
    """Where the frames come from and the camera model that measures them."""

    driver: Annotated[str, AfterValidator(partial(_known_driver, "camera"))] = Field(
        "synthetic", description="synthetic, opencv, folder, video, or a plugin's driver "
        "(seeprobe kinds)")
    calibration: str | None = Field(None, description="CAMERA.yaml, relative to the protocol")
    image_size: tuple[Annotated[StrictInt, Field(gt=0)], Annotated[StrictInt, Field(gt=0)]] = (
        1920,
        1080,
    )
    focal_px: PositiveFloat = 1500.0
    dist_coeffs: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
    distance_mm: PositiveFloat = 1100.0
    noise_sigma: NonNegativeFloat = 2.0
    blur_sigma_px: NonNegativeFloat = 0.0
    map: str | None = Field(None, description="MAP.yaml, relative to the protocol")
    source: str | int | None = Field(None, description="capture index/path/URL, image folder, video")
    exposure: float | None = None
    autofocus: StrictBool = False


class AnalysisSection(StrictModel):
    """How runs of this protocol are analysed (the CLI's flags override it)."""

    outliers: str = DEFAULT_POLICY
    alpha: Annotated[float, Field(gt=0, lt=1)] = 0.05
    metrics: list[Literal[ALL_METRICS]] = Field(default_factory=list)  # type: ignore[valid-type]
    #: Welch pairs: every pair of conditions, or only conditions commanded to the same pose
    pairs: Literal["all", "same-nominal"] = "same-nominal"

    @field_validator("outliers")
    @classmethod
    def _policy(cls, value: str) -> str:
        try:
            parse_outlier_policy(value)  # the one parser
        except PolicyError as exc:
            raise ValueError(f"{exc.reason}, got {value!r}") from None
        return value.strip()


class EnvironmentSection(StrictModel):
    """The environmental conditions of the measurement, as the operator declares them."""

    temperature_C: float | None = Field(None, description="air temperature at the rig, °C")
    humidity_pct: Annotated[float, Field(ge=0, le=100)] | None = Field(
        None, description="relative humidity, %")
    notes: str = ""


#: Decision rules for acceptance limits (ILAC-G8:2019): ``simple`` compares the value with
#: the limit; ``guarded`` takes the expanded uncertainty U as the guard band.
DECISION_RULES = ("simple", "guarded")


class Limit(StrictModel):
    """A tolerance interval on one statistic: an upper limit, a lower limit or both."""

    max: float | None = None
    min: float | None = None
    rule: Literal[DECISION_RULES] | None = None  # type: ignore[valid-type]

    @model_validator(mode="after")
    def _bounds(self) -> Limit:
        if self.max is None and self.min is None:
            raise ValueError("a limit needs max, min or both")
        if self.max is not None and self.min is not None and self.min > self.max:
            raise ValueError(f"min {self.min} > max {self.max}")
        return self


LimitSpec = float | Limit  # a bare number is an upper limit


class AcceptanceSection(StrictModel):
    """Acceptance limits on statistics ``analyze --json`` names, and the decision rule.

    ``limits`` apply to every group (ISO 9283 keys such as ``RP_l_mm``, or a dotted path
    into the group's document such as ``mean.x_mm``) and to every ISO 230-2 axis
    (``R_mm``, ``A_mm``); ``groups`` adds or overrides limits of one group, axis or pose.
    """

    rule: Literal[DECISION_RULES] = "simple"  # type: ignore[valid-type]
    limits: dict[str, LimitSpec] = Field(default_factory=dict)
    groups: dict[str, dict[str, LimitSpec]] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _some(self) -> AcceptanceSection:
        if not self.limits and not any(self.groups.values()):
            raise ValueError("declares no limit (limits: {STATISTIC: LIMIT} or groups: "
                             "{GROUP: {STATISTIC: LIMIT}})")
        return self


class ConditionBase(StrictModel):
    """One commanded situation; ``repeats`` overrides the protocol's."""

    name: Annotated[str, Field(min_length=1, pattern=r"^[A-Za-z0-9_.@+-]+$")]
    repeats: Repeats | None = None
    nominal: dict[str, float] = Field(default_factory=dict)

    @field_validator("nominal")
    @classmethod
    def _units(cls, value: dict[str, float]) -> dict[str, float]:
        for key in value:
            if not re.search(r"_(mm|um|deg|px|s|g|kg|pct)$", key):
                raise ValueError(f"nominal key {key!r} must end in its unit (_mm, _deg, ...)")
        return value


class ProtocolBase(StrictModel):
    """Fields every protocol kind has."""

    title: Annotated[str, Field(min_length=1)]
    description: str = ""
    # the store keeps the seed as an SQLite INTEGER (64-bit signed)
    seed: Annotated[StrictInt, Field(ge=0, le=2**63 - 1,
                                     description="an integer from 0 to 2**63 - 1")] = 0
    measurement: Literal["ideal", "camera", "corners"] = "ideal"
    repeats: Repeats = 1
    frames: Annotated[StrictInt, Field(ge=1)] = 1
    camera: CameraSection = Field(default_factory=CameraSection)
    analysis: AnalysisSection = Field(default_factory=AnalysisSection)
    environment: EnvironmentSection | None = None
    operator: str | None = Field(None, description="who carried out the measurement")
    acceptance: AcceptanceSection | None = None

    def repeats_of(self, condition: ConditionBase) -> int:
        return condition.repeats if condition.repeats is not None else self.repeats
