"""Five-axis kinds (``five-axis-calibration``, ``five-axis-repeats``, ``single-axis-distance``).

Owned by the five-axis issue; these minimal models let such protocols validate until it lands.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from seeprobe.protocol.sections import ConditionBase, DeviceBase, ProtocolBase


class FiveAxisDevice(DeviceBase):
    unmodelled_errors: bool = True


class FiveAxisProtocol(ProtocolBase):
    kind: Literal["five-axis-calibration", "five-axis-repeats", "single-axis-distance"]
    device: FiveAxisDevice = Field(default_factory=FiveAxisDevice)
    platform: str = "platforms/paper-platform.yaml"
    conditions: list[ConditionBase] = Field(default_factory=list)


PROTOCOLS = [FiveAxisProtocol]
