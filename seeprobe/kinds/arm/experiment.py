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

    def prompt(self, step: Step) -> str:
        return arm_prompt(step, self.repeats_of(step), step.params["mass_g"])

    def sample_extra(self, step: Step) -> dict[str, float]:
        return {"mass_g": step.params["mass_g"]}
