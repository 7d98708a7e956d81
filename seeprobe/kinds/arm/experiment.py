"""``arm-pick-place``: an arm places a block; the camera takes ``frames`` frames of it."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace

import numpy as np

from seeprobe.conventions import Devices
from seeprobe.devices.arm import SimulatedArm
from seeprobe.devices.manual import arm_prompt
from seeprobe.kinds.planar import PlanarExperiment
from seeprobe.protocol import ProtocolError, Step, expand
from seeprobe.store import SampleRecord


class ArmExperiment(PlanarExperiment):
    def plan(self) -> list[Step]:
        p = self.protocol
        self.check_device()
        missing = [c.name for c in p.conditions if not {"x_mm", "y_mm"} <= set(c.nominal)]
        if missing:
            raise ProtocolError(
                [f"conditions.{name}.nominal: needs x_mm and y_mm (and theta_deg)" for name in missing]
            )
        mass_g = {c.name: c.mass_g for c in p.conditions}
        return [replace(s, params={"mass_g": mass_g[s.condition]}) for s in expand(p)]

    def open(self, steps: Sequence[Step], prior_events: Sequence[Mapping[str, str]] = ()
             ) -> Devices:
        fields = set(SimulatedArm.__dataclass_fields__) - {"base_xy_mm"}
        self.arm = SimulatedArm(**self.protocol.device.model_dump(include=fields))
        return super().open(steps, prior_events)

    def simulate(self, step: Step, device_seq: np.random.SeedSequence):
        """Where the block comes to rest and where it is in each frame while it settles."""
        mass = step.params["mass_g"]
        device_rng = np.random.default_rng(device_seq)
        nominal = (step.nominal["x_mm"], step.nominal["y_mm"], step.nominal.get("theta_deg", 0.0))
        rest = self.arm.place(nominal, mass, device_rng)
        return list(self.arm.settling(rest, mass, step.frames, device_rng)), rest

    def measure(self, step: Step, seq: np.random.SeedSequence) -> SampleRecord:
        mass = step.params["mass_g"]
        record = self.measure_manually(step, arm_prompt(step, self.repeats_of(step), mass),
                                       extra={"mass_g": mass})
        if record is not None:
            return record
        device_seq, sensor_seq = seq.spawn(2)
        poses, rest = self.simulate(step, device_seq)
        if self.renders():
            frames = self.measure_frames(step, poses, sensor_seq)
        else:
            sensor_rng = np.random.default_rng(sensor_seq)
            frames = [f for pose in poses for f in self.sensor.measure(pose, 1, sensor_rng)]
        truth = {"x_mm": rest[0], "y_mm": rest[1], "theta_deg": rest[2]}
        return self.sample_record(step, frames, truth=truth, extra={"mass_g": mass})
