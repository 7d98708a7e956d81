"""The five-axis platform of the paper: geometric calibration with a camera, repeatability
(ISO 9283, ISO 230-2) and single-axis distance checks."""

from functools import partial

from seeprobe.conventions.pose import POSE_COLUMNS
from seeprobe.kinds import Kind
from seeprobe.kinds.five_axis.schema import (
    FiveAxisCalibrationProtocol,
    FiveAxisRepeatsProtocol,
    SingleAxisDistanceProtocol,
)

_MOTORS = ("x_mm", "y_mm", "z_mm", "a_deg", "c_deg")
_HERE = "seeprobe.kinds.five_axis"
#: every five-axis kind reports its own sections and measures the motors and the pose
_kind = partial(Kind, report_sections=f"{_HERE}.report:add_sections",
                value_columns=_MOTORS + POSE_COLUMNS)

KINDS = (
    _kind(name="five-axis-calibration", title="Geometric calibration of a five-axis platform",
          schema=FiveAxisCalibrationProtocol, experiment=f"{_HERE}.experiment:FiveAxisCalibration",
          analysis=f"{_HERE}.analysis:analyze_calibration_run"),
    _kind(name="five-axis-repeats", title="Repeatability of a five-axis platform",
          schema=FiveAxisRepeatsProtocol, experiment=f"{_HERE}.experiment:FiveAxisRepeats",
          analysis=f"{_HERE}.analysis:analyze_repeats_run",
          value_columns=_MOTORS + POSE_COLUMNS + ("position_mm", "deviation_um")),
    _kind(name="single-axis-distance", title="Single-axis distance checks",
          schema=SingleAxisDistanceProtocol, experiment=f"{_HERE}.experiment:SingleAxisDistance",
          analysis=f"{_HERE}.analysis:analyze_distance_run"),
)
