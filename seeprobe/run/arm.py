"""``arm-pick-place``: an arm places a block; the camera takes ``frames`` frames of it."""

from __future__ import annotations

from typing import Any

import numpy as np

from seeprobe.devices.arm import SimulatedArm
from seeprobe.devices.planar import make_sensor
from seeprobe.protocol import ProtocolError, Step
from seeprobe.run.experiment import Experiment, register
from seeprobe.store import SampleRecord


@register("arm-pick-place")
class ArmExperiment(Experiment):
    def plan(self) -> list[Step]:
        p = self.protocol
        if p.device.driver == "grbl":
            raise ProtocolError(
                ["device.driver: grbl drives machine axes; arm-pick-place takes simulated or manual"]
            )
        missing = [c.name for c in p.conditions if not {"x_mm", "y_mm"} <= set(c.nominal)]
        if missing:
            raise ProtocolError(
                [f"conditions.{name}.nominal: needs x_mm and y_mm (and theta_deg)" for name in missing]
            )
        fields = set(SimulatedArm.__dataclass_fields__) - {"base_xy_mm"}
        self.arm = SimulatedArm(**p.device.model_dump(include=fields))
        self.mass_g = {c.name: c.mass_g for c in p.conditions}
        return super().plan()

    def open(self) -> dict[str, Any]:
        p = self.protocol
        self.sensor = make_sensor(p.measurement, p.camera.model_dump(), self.base_dir)
        return {"device": p.device.model_dump(), "camera": p.camera.model_dump(),
                "sensor": self.sensor.describe()}

    def measure(self, step: Step, seq: np.random.SeedSequence) -> SampleRecord:
        device_seq, sensor_seq = seq.spawn(2)
        device_rng = np.random.default_rng(device_seq)
        sensor_rng = np.random.default_rng(sensor_seq)
        nominal = (step.nominal["x_mm"], step.nominal["y_mm"], step.nominal.get("theta_deg", 0.0))
        mass = self.mass_g[step.condition]
        rest = self.arm.place(nominal, mass, device_rng)
        frames = []
        for pose in self.arm.settling(rest, mass, step.frames, device_rng):
            frames.extend(self.sensor.measure(pose, 1, sensor_rng))
        truth = {"x_mm": rest[0], "y_mm": rest[1], "theta_deg": rest[2]}
        return self.sample_record(step, frames, truth=truth, extra={"mass_g": mass})
