"""The public interface of seeprobe for a package that adds kinds or drivers.

A plugin imports from here, and from nothing else of seeprobe: these names keep their
meaning across releases, the modules behind them may move. See docs/writing-a-kind.md
(worked example: ``examples/seeprobe-rotary``).

Registering (in the plugin's pyproject.toml)::

    [project.entry-points."seeprobe.kinds"]
    rotary = "seeprobe_rotary:KINDS"        # a Kind or a tuple of Kind
    [project.entry-points."seeprobe.devices"]
    mydrv = "my_package:DRIVERS"            # a Driver or a tuple of Driver

What is here: ``__all__``, and grouped with where each name lives, ``_EXPORTS`` below
(records, schema base classes, experiments and the five-axis plan stubs, device interfaces,
errors, analysis and report building blocks).
"""

from __future__ import annotations

import pkgutil
from typing import Any

#: public name -> "module:attribute"; imported on first use, so that a plugin's KINDS
#: (records and schemas only) load without OpenCV, scipy or the kinematics
_EXPORTS = {
    "Kind": "seeprobe.kinds:Kind",
    "Driver": "seeprobe.conventions.plugins:Driver",
    # schema
    "ProtocolBase": "seeprobe.protocol.sections:ProtocolBase",
    "StrictModel": "seeprobe.protocol.sections:StrictModel",
    "ConditionBase": "seeprobe.protocol.sections:ConditionBase",
    "DeviceBase": "seeprobe.protocol.sections:DeviceBase",
    "CameraSection": "seeprobe.protocol.sections:CameraSection",
    "PositiveFloat": "seeprobe.protocol.sections:PositiveFloat",
    "NonNegativeFloat": "seeprobe.protocol.sections:NonNegativeFloat",
    "FiveAxisProtocolBase": "seeprobe.kinds.five_axis.schema:_FiveAxisBase",
    "ProtocolError": "seeprobe.protocol:ProtocolError",
    "InputError": "seeprobe.conventions:InputError",
    # experiments
    "Experiment": "seeprobe.run.experiment:Experiment",
    "Step": "seeprobe.protocol:Step",
    "SampleRecord": "seeprobe.store:SampleRecord",
    "Devices": "seeprobe.conventions:Devices",
    "FiveAxisExperiment": "seeprobe.kinds.five_axis.experiment:_FiveAxisExperiment",
    "Rig": "seeprobe.kinds.five_axis.experiment:Rig",
    "pose_step": "seeprobe.kinds.five_axis.experiment:pose_step",
    "approach": "seeprobe.kinds.five_axis.experiment:approach",
    "only_moved": "seeprobe.kinds.five_axis.experiment:only_moved",
    "mean_pose": "seeprobe.kinds.five_axis.experiment:mean_pose",
    "plan_focus_poses": "seeprobe.kinematics:plan_focus_poses",
    # devices
    "MotionController": "seeprobe.devices.base:MotionController",
    "FrameSource": "seeprobe.devices.base:FrameSource",
    "DeviceFault": "seeprobe.devices.base:DeviceFault",
    "MeasurementFailed": "seeprobe.devices.base:MeasurementFailed",
    # analysis
    "AnalysisSettings": "seeprobe.kinds.analysis:AnalysisSettings",
    "run_source": "seeprobe.kinds.analysis:run_source",
    "run_header": "seeprobe.kinds.analysis:run_header",
    "iso230_2_deviations": "seeprobe.stats.iso230_2:iso230_2_deviations",
    "ISO2302Result": "seeprobe.stats.iso230_2:ISO2302Result",
    "wrap_deg": "seeprobe.conventions:wrap_deg",
    "POSE_COLUMNS": "seeprobe.conventions:POSE_COLUMNS",
    "pose_from_values": "seeprobe.conventions:pose_from_values",
    "pose_values": "seeprobe.conventions:pose_values",
    # report
    "ReportDocument": "seeprobe.report.document:ReportDocument",
    "format_number": "seeprobe.report.formatting:format_number",
    "is_finite_number": "seeprobe.report.formatting:is_finite_number",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    ref = _EXPORTS.get(name)
    if ref is None:
        raise AttributeError(f"module 'seeprobe.plugin' has no attribute {name!r}")
    value = pkgutil.resolve_name(ref)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
