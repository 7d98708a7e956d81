"""``arm-pick-place``: an arm places a block; the camera takes ``frames`` frames of it."""

from __future__ import annotations

from typing import Any

import numpy as np

from seeprobe.devices.arm import SimulatedArm
from seeprobe.devices.base import DeviceFault
from seeprobe.devices.manual import ManualSession, arm_prompt, check_manual_config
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
        if p.device.driver == "manual":
            problems = check_manual_config(p.camera.model_dump(), self.base_dir)
            if problems:
                raise ProtocolError(problems)
        fields = set(SimulatedArm.__dataclass_fields__) - {"base_xy_mm"}
        self.arm = SimulatedArm(**p.device.model_dump(include=fields))
        self.mass_g = {c.name: c.mass_g for c in p.conditions}
        self.steps = super().plan()
        return self.steps

    def open(self) -> dict[str, Any]:
        p = self.protocol
        self.sensor = make_sensor(p.measurement, p.camera.model_dump(), self.base_dir)
        self.manual = None
        if p.device.driver == "manual":  # operator-prompted trials (seeprobe.devices.manual)
            try:
                self.manual = ManualSession(p.camera.model_dump(), self.base_dir, self.operator,
                                            getattr(self, "steps", None))
            except ValueError as exc:
                raise DeviceFault(str(exc)) from None
        return {"device": p.device.model_dump(), "camera": p.camera.model_dump(),
                "sensor": self.sensor.describe(),
                **({"manual": self.manual.describe()} if self.manual else {})}

    def close(self) -> None:
        if getattr(self, "manual", None) is not None:
            self.manual.close()

    def measure(self, step: Step, seq: np.random.SeedSequence) -> SampleRecord:
        if getattr(self, "manual", None) is not None:
            cond = next(c for c in self.protocol.conditions if c.name == step.condition)
            prompt = arm_prompt(step, self.protocol.repeats_of(cond), self.mass_g[step.condition])
            outcome, frames, extra = self.manual.run(step, prompt)
            extra["mass_g"] = self.mass_g[step.condition]
            if outcome == "skipped":
                return self.sample_record(step, self.manual.skipped_frames(), extra=extra)
            if outcome == "measured":
                return self.sample_record(step, frames, extra=extra)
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
