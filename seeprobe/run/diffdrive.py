"""``diffdrive-runs``: start and end pose of a robot driven along each declared path."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from seeprobe.devices.base import DeviceFault
from seeprobe.devices.diffdrive import SimulatedDiffDrive
from seeprobe.devices.manual import ManualSession, check_manual_config, diffdrive_prompt
from seeprobe.devices.planar import make_sensor
from seeprobe.protocol import ProtocolError, Step, expand, step_seed
from seeprobe.run.experiment import Experiment, register
from seeprobe.store import SampleRecord


@register("diffdrive-runs")
class DiffDriveExperiment(Experiment):
    """Each trial places the robot on the start template (sample ``start``), drives one
    path and lets it stop (sample ``end``); the camera measures each sample's pose."""

    def plan(self) -> list[Step]:
        p = self.protocol
        if p.device.driver == "grbl":
            raise ProtocolError(
                ["device.driver: grbl drives machine axes; diffdrive-runs takes simulated or manual"]
            )
        if p.device.driver == "manual":
            problems = check_manual_config(p.camera.model_dump(), self.base_dir)
            if problems:
                raise ProtocolError(problems)
        self.robot = SimulatedDiffDrive(
            **p.device.model_dump(include=set(SimulatedDiffDrive.__dataclass_fields__))
        )
        start = (p.start_pose.x_mm, p.start_pose.y_mm, p.start_pose.theta_deg)
        paths = {c.name: c.path_name() for c in p.conditions}
        steps = []
        for step in expand(p):
            pose = start if step.sample == "start" else self.robot.nominal_end(start, paths[step.condition])
            nominal = {"x_mm": pose[0], "y_mm": pose[1], "theta_deg": pose[2]}
            nominal.update(step.nominal if step.sample == "end" else {})
            steps.append(replace(step, nominal=nominal, params={"path": paths[step.condition]}))
        self.steps = steps
        return steps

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
        return {
            "device": p.device.model_dump(),
            "camera": p.camera.model_dump(),
            "sensor": self.sensor.describe(),
            **({"manual": self.manual.describe()} if self.manual else {}),
        }

    def close(self) -> None:
        if getattr(self, "manual", None) is not None:
            self.manual.close()

    def _start_truth(self, step: Step) -> tuple[float, float, float]:
        # The start placement of a trial is drawn from the trial's start-sample stream, so
        # the end sample finds the same start whether or not the run was resumed between.
        start_step = replace(step, sample="start", sample_index=0)
        device_seq = step_seed(self.protocol.seed, start_step).spawn(2)[0]
        nominal = (self.protocol.start_pose.x_mm, self.protocol.start_pose.y_mm,
                   self.protocol.start_pose.theta_deg)
        return self.robot.place(nominal, np.random.default_rng(device_seq))

    def measure(self, step: Step, seq: np.random.SeedSequence) -> SampleRecord:
        if getattr(self, "manual", None) is not None:
            repeats = self.protocol.repeats_of(
                next(c for c in self.protocol.conditions if c.name == step.condition))
            outcome, frames, extra = self.manual.run(
                step, diffdrive_prompt(step, repeats, step.params["path"]))
            if outcome == "skipped":
                return self.sample_record(step, self.manual.skipped_frames(), extra=extra)
            if outcome == "measured":
                return self.sample_record(step, frames, extra=extra)
        device_seq, sensor_seq = seq.spawn(2)
        start = self._start_truth(step)
        if step.sample == "start":
            truth = start
        else:
            truth = self.robot.drive(start, step.params["path"], np.random.default_rng(device_seq))
        frames = self.sensor.measure(truth, step.frames, np.random.default_rng(sensor_seq))
        truth_d = {"x_mm": truth[0], "y_mm": truth[1], "theta_deg": truth[2]}
        return self.sample_record(step, frames, truth=truth_d)
