"""What the planar-pose experiments (the NXT robot, the youBot arm) share.

Both measure an (x, y, heading) on a map with a :mod:`planar sensor <seeprobe.devices.planar>`;
both run simulated, or manual with an operator and a real camera (:mod:`seeprobe.devices.manual`),
never on a GRBL controller.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from seeprobe.conventions import DeviceFault, Devices
from seeprobe.devices.manual import ManualSession, check_manual_config
from seeprobe.devices.planar import make_sensor
from seeprobe.protocol import ProtocolError, Step
from seeprobe.run.experiment import Experiment
from seeprobe.store import SampleRecord


class PlanarExperiment(Experiment):
    """Sensor, manual session and device checks of a planar-pose experiment."""

    manual: ManualSession | None = None
    _executor: Any = None
    _owns_executor = False

    def check_device(self) -> None:
        """Refuse drivers this kind cannot use, before any motion (exit 2)."""
        p = self.protocol
        if p.device.driver == "grbl":
            raise ProtocolError(
                [f"device.driver: grbl drives machine axes; {p.kind} takes simulated or manual"]
            )
        if p.device.driver == "manual":
            problems = check_manual_config(p.camera.model_dump(), self.base_dir)
            if problems:
                raise ProtocolError(problems)

    def open(self, steps: Sequence[Step], prior_events: Sequence[Mapping[str, str]] = ()
             ) -> Devices:
        p = self.protocol
        # A simulated pose needs a simulated sensor; a manual trial with a real camera has none
        # (its frames come from the camera), one with the synthetic camera is a rehearsal.
        self.sensor = None
        if p.device.driver != "manual" or p.camera.driver == "synthetic":
            self.sensor = make_sensor(p.measurement, p.camera.model_dump(), self.base_dir)
        self.manual = None
        if p.device.driver == "manual":
            try:
                self.manual = ManualSession(p.camera.model_dump(), self.base_dir, self.operator,
                                            steps)
            except ValueError as exc:
                raise DeviceFault(str(exc)) from None
        return Devices(device=p.device.model_dump(), camera=p.camera.model_dump(),
                       sensor=self.sensor.describe() if self.sensor else None,
                       manual=self.manual.describe() if self.manual else None)

    def close(self) -> None:
        if self.manual is not None:
            self.manual.close()
        if self._executor is not None and self._owns_executor:
            self._executor.close(cancel=True)
        self._executor = None

    # -- camera mode: every frame rendered and measured as its own job ---------------------
    def renders(self) -> bool:
        """True when the frames are rendered (``measurement: camera``, simulated)."""
        return self.sensor is not None and self.protocol.measurement == "camera"

    def measure_frames(self, poses: list[tuple[float, float, float]],
                       sensor_seq: np.random.SeedSequence) -> list[dict[str, Any]]:
        """Render and measure one frame at each true pose, in parallel on the executor the
        command line opened (:mod:`seeprobe.execute`); frame ``i`` draws from the
        ``i``-th child of ``sensor_seq`` (:func:`frame_seed`), so the frames do not depend
        on the backend or the worker count."""
        from seeprobe.execute import Context, current_or_new

        if self._executor is None:
            self._executor, self._owns_executor = current_or_new()
            # the sensor holds OpenCV detectors (not picklable): local workers forked from
            # here inherit it with its scene drawn, a Dask worker builds its own, once a run
            p = self.protocol
            self.sensor.prepare()
            self._context = Context.prebuilt(self.sensor, make_sensor, p.measurement,
                                             p.camera.model_dump(),
                                             Path(self.base_dir).resolve())
        results = self._executor.map(_measure_frame, [(tuple(pose),) for pose in poses],
                                     context=self._context, seed=sensor_seq)
        return [r.value if r.ok else {"status": "failed", "reason": r.error} for r in results]

    def repeats_of(self, step: Step) -> int:
        cond = next(c for c in self.protocol.conditions if c.name == step.condition)
        return self.protocol.repeats_of(cond)

    def measure_manually(self, step: Step, prompt: str,
                         extra: dict[str, Any] | None = None) -> SampleRecord | None:
        """Prompt the operator and measure real frames; ``None`` when there is no operator
        session or the session asks for the simulated model (a rehearsal)."""
        if self.manual is None:
            return None
        outcome, frames, info = self.manual.run(step, prompt)
        info.update(extra or {})
        if outcome == "skipped":
            return self.sample_record(step, self.manual.skipped_frames(), extra=info)
        if outcome == "measured":
            return self.sample_record(step, frames, extra=info)
        return None


def _measure_frame(sensor: Any, pose: tuple[float, float, float],
                   seed: np.random.SeedSequence) -> dict[str, Any]:
    """One rendered frame's measurement (an executor job; ``sensor`` is the context)."""
    return sensor.measure(pose, 1, np.random.default_rng(seed))[0]


def frame_seed(sensor_seq: np.random.SeedSequence, i: int) -> np.random.SeedSequence:
    """The seed of a rendered sample's frame ``i``: the ``i``-th child of the sample's
    sensor stream (what :meth:`PlanarExperiment.measure_frames` gives job ``i``)."""
    from seeprobe.execute import job_seeds

    return job_seeds(sensor_seq, i + 1)[i]
