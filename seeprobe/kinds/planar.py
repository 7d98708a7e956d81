"""What the planar-pose experiments (the NXT robot, the youBot arm) share.

Both measure an (x, y, heading) on a map with a :mod:`planar sensor <seeprobe.devices.planar>`;
both run simulated, or manual with an operator and a real camera (:mod:`seeprobe.devices.manual`),
never on a GRBL controller.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from seeprobe.conventions import DeviceFault, Devices
from seeprobe.devices.manual import ManualSession, check_manual_config
from seeprobe.devices.planar import make_sensor
from seeprobe.protocol import ProtocolError, Step, step_seed
from seeprobe.run.experiment import Experiment
from seeprobe.store import SampleRecord

Pose = tuple[float, float, float]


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
            self.sensor = make_sensor(p.measurement, p.camera.model_dump(), self.base_dir,
                                      p.seed)
        self.manual = None
        if p.device.driver == "manual":
            try:
                self.manual = ManualSession(p.camera.model_dump(), self.base_dir, self.operator,
                                            steps)
            except ValueError as exc:
                raise DeviceFault(str(exc)) from None
        if self.renders():
            self._start_executor(steps)
        return Devices(device=p.device.model_dump(), camera=p.camera.model_dump(),
                       sensor=self.sensor.describe() if self.sensor else None,
                       manual=self.manual.describe() if self.manual else None)

    def close(self) -> None:
        if self.manual is not None:
            self.manual.close()
        for _, handles in getattr(self, "_pending", {}).values():  # look-ahead nobody reads
            for h in handles:
                h.cancel()
        self._pending = {}
        if self._executor is not None and self._owns_executor:
            self._executor.close(cancel=True)
        self._executor = None

    # -- camera mode: every frame rendered and measured as its own job ---------------------
    def renders(self) -> bool:
        """True when the frames are rendered (``measurement: camera``, simulated)."""
        return self.sensor is not None and self.protocol.measurement == "camera"

    @abstractmethod
    def simulate(self, step: Step, device_seq: np.random.SeedSequence
                 ) -> tuple[list[Pose], Pose]:
        """``(frame_poses, truth)``: where the robot truly is in each of the step's frames
        and the sample's true pose, drawn from ``device_seq`` only (pure: the look-ahead
        computes a later step's poses before the runner asks for it)."""

    def _start_executor(self, steps: Sequence[Step]) -> None:
        """The executor for rendered frames (the command line's, else a local pool of the
        CPU count), warmed up now: its workers start and build the sensor while this
        process opens the store and plans."""
        from seeprobe.devices.planar_camera import prepared_planar_sensor
        from seeprobe.execute import Context, current_or_new

        self._executor, self._owns_executor = current_or_new()
        p = self.protocol
        # the sensor holds OpenCV detectors (not picklable): used as-is here, rebuilt (and
        # its static scene drawn) once per worker
        self._context = Context.prebuilt(self.sensor, prepared_planar_sensor, p.measurement,
                                         p.camera.model_dump(), Path(self.base_dir).resolve(),
                                         p.seed)
        self._pending: dict[tuple, tuple[tuple, list[Any]]] = {}
        self._ahead = list(steps)  # the look-ahead window's order
        self._index = {s.key: i for i, s in enumerate(steps)}
        if self.manual is None:
            self._executor.warm(self._context)

    def _submit(self, poses: list[Pose], sensor_seq: np.random.SeedSequence) -> list[Any]:
        from seeprobe.devices.planar_camera import measure_frame
        from seeprobe.execute import job_seeds

        return [self._executor.submit(measure_frame, pose, context=self._context,
                                      seed=s, index=i)
                for i, (pose, s) in enumerate(zip(poses, job_seeds(sensor_seq, len(poses)),
                                                  strict=True))]

    def _prefetch(self, key: tuple) -> None:
        """Keep the workers busy across samples: submit the frames of this step and of the
        next ones until ``4 x workers`` frames are queued (an NXT sample has one frame; a
        youBot sample's last frames would otherwise leave a worker idle)."""
        if self._executor.backend == "inline" or self.manual is not None:
            return
        queued = sum(len(handles) for _, handles in self._pending.values())
        for step in self._ahead[self._index.get(key, len(self._ahead)):]:
            if queued >= 4 * self._executor.workers and step.key != key:
                break
            if step.key in self._pending:
                continue
            device_seq, sensor_seq = step_seed(self.protocol.seed, step).spawn(2)
            poses = _as_poses(self.simulate(step, device_seq)[0])
            self._pending[step.key] = ((poses, _seed_key(sensor_seq)),
                                       self._submit(poses, sensor_seq))
            queued += len(poses)

    def measure_frames(self, step: Step, poses: list[Pose],
                       sensor_seq: np.random.SeedSequence) -> list[dict[str, Any]]:
        """Render and measure one frame at each true pose on the executor
        (:mod:`seeprobe.execute`), looking ahead across samples; frame ``i`` draws from the
        ``i``-th child of ``sensor_seq`` (:func:`frame_seed`), so the frames do not depend
        on the backend, the worker count or the look-ahead. (:meth:`open` started the
        executor: the runner opens an experiment before it measures.)"""
        self._prefetch(step.key)
        poses = _as_poses(poses)
        pending = self._pending.pop(step.key, None)
        handles = (pending[1] if pending is not None
                   and pending[0] == (poses, _seed_key(sensor_seq))
                   else self._submit(poses, sensor_seq))
        results = [h.result() for h in handles]
        return [r.value if r.ok else {"status": "failed", "reason": r.error} for r in results]

    def sample_image(self, step: Step, record: SampleRecord) -> np.ndarray:
        """The camera image of a stored simulated sample (``export --images``): the map
        sheet with the robot at the sample's true pose, rendered by this run's sensor (its
        true rig, drawn from the run seed) with the seed of the sample's first frame -- for
        a robot that stands still over its frames (the NXT), that frame byte for byte."""
        pose = (record.truth["x_mm"], record.truth["y_mm"], record.truth["theta_deg"])
        sensor_seq = step_seed(self.protocol.seed, step).spawn(2)[1]  # as in measure
        return self.sensor.render_frame(pose, np.random.default_rng(frame_seed(sensor_seq, 0)))

    def write_frame_index(self, written: Sequence[tuple[SampleRecord, str]], out_dir: Path
                          ) -> dict[str, Any]:
        """``export --images``: ``camera.yaml``, ``map.yaml`` and ``frames.csv`` (image, key,
        true pose) beside the images -- what ``seeprobe track`` reads."""
        import shutil

        from seeprobe.kinds.export_images import save_frame_files

        rows = [{"image": name, "condition": r.condition, "trial": r.trial, "sample": r.sample,
                 **{f"true_{k}": r.truth[k] for k in ("x_mm", "y_mm", "theta_deg")}}
                for r, name in written]
        camera = save_frame_files(self.sensor.camera, rows, out_dir / "frames.csv")
        shutil.copyfile(self.sensor.map.path, out_dir / "map.yaml")
        return {"images": len(rows), "camera": str(camera), "map": str(out_dir / "map.yaml"),
                "index": str(out_dir / "frames.csv"),
                "next": f"seeprobe track {out_dir}/*.png --map {out_dir}/map.yaml "
                        f"--camera {camera}"}

    def repeats_of(self, step: Step) -> int:
        cond = next(c for c in self.protocol.conditions if c.name == step.condition)
        return self.protocol.repeats_of(cond)

    @abstractmethod
    def prompt(self, step: Step) -> str:
        """What the operator is asked to do for ``step`` in a manual trial."""

    def sample_extra(self, step: Step) -> dict[str, Any] | None:
        """What the kind records with each sample besides its frames (nothing by default)."""
        return None

    def measure(self, step: Step, seq: np.random.SeedSequence) -> SampleRecord:
        """A manual trial: prompt the operator and measure real frames (unless the session
        asks for the simulated model: a rehearsal). Else the simulated step: its frames
        measured at the true poses (rendered on the executor in camera mode)."""
        extra = self.sample_extra(step)
        if self.manual is not None:
            outcome, frames, info = self.manual.run(step, self.prompt(step))
            info.update(extra or {})
            if outcome == "skipped":
                return self.sample_record(step, self.manual.skipped_frames(), extra=info)
            if outcome == "measured":
                return self.sample_record(step, frames, extra=info)
        device_seq, sensor_seq = seq.spawn(2)
        poses, truth = self.simulate(step, device_seq)
        if self.renders():
            frames = self.measure_frames(step, poses, sensor_seq)
        else:  # one frame at a time from one stream: the sensor's n frames at one pose
            sensor_rng = np.random.default_rng(sensor_seq)
            frames = [f for pose in poses for f in self.sensor.measure(pose, 1, sensor_rng)]
        return self.sample_record(step, frames, extra=extra, truth=dict(
            zip(("x_mm", "y_mm", "theta_deg"), truth, strict=True)))


def _as_poses(poses: list) -> list[Pose]:
    return [tuple(float(v) for v in pose) for pose in poses]  # type: ignore[misc]


def _seed_key(seq: np.random.SeedSequence) -> tuple:
    return (seq.entropy, tuple(seq.spawn_key))


def frame_seed(sensor_seq: np.random.SeedSequence, i: int) -> np.random.SeedSequence:
    """The seed of a rendered sample's frame ``i``: the ``i``-th child of the sample's
    sensor stream (what :meth:`PlanarExperiment.measure_frames` gives job ``i``)."""
    from seeprobe.execute import job_seeds

    return job_seeds(sensor_seq, i + 1)[i]
