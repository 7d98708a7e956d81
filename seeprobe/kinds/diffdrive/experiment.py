"""``diffdrive-runs``: start and end pose of a robot driven along each declared path."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace

import numpy as np

from seeprobe.conventions import Devices
from seeprobe.devices.diffdrive import SimulatedDiffDrive, program_end_pose
from seeprobe.devices.manual import diffdrive_prompt
from seeprobe.kinds.planar import PlanarExperiment
from seeprobe.protocol import Step, expand, step_seed

_PROGRAM = ("speed_mm_s", "turn_rate_pct", "wheel_base_mm", "duration_s")


class DiffDriveExperiment(PlanarExperiment):
    """Each trial places the robot on the start template (sample ``start``), drives one
    path and lets it stop (sample ``end``); the camera measures each sample's pose."""

    def plan(self) -> list[Step]:
        p = self.protocol
        self.check_device()
        program = p.device.model_dump(include=set(_PROGRAM))
        start = p.start_pose.as_tuple()
        paths = {c.name: c.path_name() for c in p.conditions}
        steps = []
        for step in expand(p):
            path = paths[step.condition]
            end = step.sample == "end"
            pose = program_end_pose(start, path, **program) if end else start
            nominal = {"x_mm": pose[0], "y_mm": pose[1], "theta_deg": pose[2]}
            nominal.update(step.nominal if end else {})
            steps.append(replace(step, nominal=nominal, params={"path": path}))
        return steps

    def open(self, steps: Sequence[Step], prior_events: Sequence[Mapping[str, str]] = ()
             ) -> Devices:
        self.robot = SimulatedDiffDrive(
            **self.protocol.device.model_dump(include=set(SimulatedDiffDrive.__dataclass_fields__))
        )
        return super().open(steps, prior_events)

    def _start_truth(self, step: Step) -> tuple[float, float, float]:
        # The start placement of a trial is drawn from the trial's start-sample stream, so
        # the end sample finds the same start whether or not the run was resumed between.
        start_step = replace(step, sample="start", sample_index=0)
        device_seq = step_seed(self.protocol.seed, start_step).spawn(2)[0]
        return self.robot.place(self.protocol.start_pose.as_tuple(),
                                np.random.default_rng(device_seq))

    def simulate(self, step: Step, device_seq: np.random.SeedSequence):
        """The robot's true pose at the sample (it stands still over the frames)."""
        start = self._start_truth(step)
        if step.sample == "start":
            truth = start
        else:
            truth = self.robot.drive(start, step.params["path"], np.random.default_rng(device_seq))
        return [truth] * step.frames, truth

    def prompt(self, step: Step) -> str:
        return diffdrive_prompt(step, self.repeats_of(step), step.params["path"])
