"""Experiments of the five-axis platform (seeds/000): calibration, repeatability, distances.

The plan is pure (Bluesky's ``plans.count`` / ``plan_stubs.mv``): :meth:`plan_steps` reads the
protocol and the :class:`Rig` files and returns steps that carry their moves (approaching each
target from one side, so that backlash always sits the same way) and where they sit in the
run; it builds no device and keeps no state. :meth:`~_FiveAxisExperiment.open` builds the
world, controller and sensor once; :meth:`~_FiveAxisExperiment.measure` sends a step's moves,
reads the encoders back, and measures ``T_cam_target`` with the
protocol's sensor. The synthetic camera renders the simulated world — the platform with the
hidden true Φ (and unmodelled errors) — at the axes' true positions for the simulated driver,
and at the positions the controller reports for a hardware driver.

Image mode is the expensive part: with the simulated driver each step's outcome is a pure
function of its own seed, so the experiment looks a few steps ahead and has worker processes
render and measure those images while the run goes on (``optics.workers``).

Stored per sample: encoder values ``x_mm … c_deg``; the measured pose ``t_x_mm … rz_deg``
(rotation vector of ``R_cam_target``) with ``u_*`` from the PnP Jacobian and
``reprojection_rms_px``; nominal = commanded motor values and the nominal model's pose;
truth (simulated) = true axis positions and true pose; extra ``cov`` = 6×6 covariance of
``[t (mm), δ (rad)]``.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from seeprobe.conventions import POSE_COLUMNS, Devices, InputError, pose_values
from seeprobe.devices.base import DeviceFault
from seeprobe.devices.five_axis import (
    AXES,
    INTRINSICS,
    PlatformWorld,
    SimulatedFiveAxis,
    draw_camera_error,
)
from seeprobe.devices.five_axis_sensor import (
    CornerPoseSensor,
    IdealPoseSensor,
    ImagePoseSensor,
)
from seeprobe.kinds.five_axis.inputs import board_of, camera_of, fixed_names, read_motors_csv
from seeprobe.kinematics import (
    MOTOR_COLUMNS,
    IdentificationError,
    PlanningError,
    check_pose_set,
    forward,
    free_mask,
    limit_violations,
    plan_circle,
    plan_focus_poses,
    plan_identification,
)
from seeprobe.kinematics.platform_file import Platform, PlatformFileError, load_platform
from seeprobe.protocol import ProtocolError, Step, step_seed
from seeprobe.run.experiment import Experiment
from seeprobe.store import SampleRecord


# -- image mode on the executor ------------------------------------------------------------
def _measure_step(sensor: Any, T_true: np.ndarray, T_prior: np.ndarray,
                  seeds: list[np.random.SeedSequence]) -> list[dict]:
    """One step's frames (an executor job, ``sensor`` its context; or measured in place)."""
    return [sensor.measure(T_true, T_prior, np.random.default_rng(s)) for s in seeds]


def _step_executor(workers: int) -> tuple[Any, bool]:
    """``(executor, owned)``: the one the command line opened, else ``optics.workers``
    local processes; ``(None, False)`` when that is this process (steps measured as they
    come, no look-ahead)."""
    from seeprobe.execute import current_or_new

    executor, owned = current_or_new(max(workers, 1))
    if executor.backend == "inline":
        return None, False
    return executor, owned


def _q_array(q: Mapping[str, float]) -> np.ndarray:
    return np.array([float(q[k]) for k in AXES])


def _q_dict(q: np.ndarray) -> dict[str, float]:
    return {k: float(v) for k, v in zip(AXES, q, strict=True)}


def _motor_values(q: Mapping[str, float]) -> dict[str, float]:
    return {col: float(q[k]) for col, k in zip(MOTOR_COLUMNS, AXES, strict=True)}


def mean_pose(frames: list[dict]) -> np.ndarray:
    """Mean pose of ok frames: arithmetic mean of t, chordal mean of the rotations."""
    t = np.mean([[f["t_x_mm"], f["t_y_mm"], f["t_z_mm"]] for f in frames], axis=0)
    rots = Rotation.from_rotvec([[f["rx_deg"], f["ry_deg"], f["rz_deg"]] for f in frames],
                                degrees=True)
    T = np.eye(4)
    T[:3, :3] = rots.mean().as_matrix()
    T[:3, 3] = t
    return T


@dataclass(frozen=True)
class Rig:
    """What the protocol's files declare of the rig (platform, checkerboard, camera file,
    focus point): read from files, never connected; the plan and the devices both start here.
    """

    platform: Platform
    board: Any  # CheckerboardSpec
    camera: Any  # CameraModel (the camera file: what the measurement believes)
    focus: np.ndarray

    @property
    def geometry(self):
        return self.platform.geometry

    @property
    def phi_model(self):
        return self.platform.phi


def load_rig(p: Any, base_dir: Path) -> Rig:
    """The protocol's rig; ``ProtocolError`` for a driver this kind cannot use or a bad file."""
    from seeprobe.vision.camera_model import CameraModel, load_camera

    if p.device.driver == "manual":
        raise ProtocolError(["device.driver: manual is not supported by the five-axis kinds "
                             "(use simulated or grbl)"])
    if p.camera.driver != "synthetic" and p.measurement == "camera":
        raise ProtocolError([
            f"camera.driver: {p.camera.driver} is not supported in five-axis runs; record "
            "images with motors.csv and use 'seeprobe calibrate-platform DATA_DIR'"
        ])
    try:
        platform = load_platform(base_dir / p.platform)
    except PlatformFileError as exc:
        raise ProtocolError([f"platform: {exc}"]) from None
    try:
        board = board_of(platform)
        if p.camera.calibration:
            camera = load_camera(base_dir / p.camera.calibration)
        elif platform.camera is not None:
            camera = camera_of(platform)
        else:
            camera = CameraModel.from_focal(p.camera.focal_px, tuple(p.camera.image_size),
                                            p.camera.dist_coeffs)
    except InputError as exc:
        raise ProtocolError([f"platform: {exc}"]) from None
    except (ValueError, KeyError) as exc:
        raise ProtocolError([f"camera: {exc}"]) from None
    if camera.image_size is None:
        raise ProtocolError(["camera: the camera file has no image_size"])
    focus = (np.array(p.focus_point_mm, float) if p.focus_point_mm is not None
             else platform.focus_point_mm)
    return Rig(platform, board, camera, focus)


# -- plan stubs: pure functions of the protocol and the rig --------------------------------
def only_moved(q: np.ndarray, moved: Sequence[str] = AXES) -> dict[str, float]:
    """The move to ``q`` naming only the ``moved`` axes (a 3-axis machine never hears of A, C).

    Examples
    --------
    >>> only_moved(np.array([1.0, 2.0, 3.0, 4.0, 5.0]), ("x", "z"))
    {'x': 1.0, 'z': 3.0}
    """
    return {k: v for k, v in _q_dict(q).items() if k in moved}


def approach(q: np.ndarray, device: Any, moved: Sequence[str] = AXES,
             direction: Mapping[str, float] | None = None) -> tuple[dict[str, float], ...]:
    """The moves reaching ``q`` from one side (backlash always sits the same way): a
    pre-position ``approach_mm`` / ``approach_deg`` below it (above where ``direction`` says
    ``-1``), then ``q``."""
    amount = np.array([device.approach_mm] * 3 + [device.approach_deg] * 2)
    pre = q - np.array([float((direction or {}).get(k, 1.0)) for k in AXES]) * amount
    if np.allclose(pre, q):
        return (only_moved(q, moved),)
    return (only_moved(pre, moved), only_moved(q, moved))


def pose_step(rig: Rig, frames: int, condition: str, ci: int, trial: int, sample: str,
              si: int, q: np.ndarray, moves: Sequence[Mapping[str, float]],
              **params: Any) -> Step:
    """The step measuring at motor values ``q`` after ``moves``; nominal = the motor values
    and the nominal model's pose."""
    nominal = _motor_values(_q_dict(q))
    nominal.update(pose_values(forward(q, rig.geometry, rig.phi_model)[0]))
    return Step(condition=condition, condition_index=ci, trial=trial, sample=sample,
                sample_index=si, frames=frames, nominal=nominal,
                moves=tuple(dict(m) for m in moves), params={"q": q.tolist(), **params})


def finish_plan(steps: Sequence[Step], rig: Rig) -> list[Step]:
    """The steps with where each sits in the run (``params["progress"]``, 0..1: what the
    slow thermal drift follows), after checking every move against the travel limits."""
    problems = []
    for step in steps:
        for move in step.moves:
            q = _q_array({**_q_dict(np.asarray(step.params["q"])), **move})
            for msg in limit_violations(q, rig.geometry.limits):
                problems.append(f"{step.label}: {msg.split(': ', 1)[1]}")
    if problems:
        more = f" (and {len(problems) - 5} more)" if len(problems) > 5 else ""
        raise ProtocolError([f"poses outside the travel limits: {'; '.join(problems[:5])}"
                             f"{more}"])
    last = max(len(steps) - 1, 1)
    return [replace(s, params={**s.params, "progress": i / last}) for i, s in enumerate(steps)]


def moved_axes(steps: Sequence[Step]) -> tuple[str, ...]:
    """The axes the plan's moves name, in ``AXES`` order: the ones the controller must have.

    Examples
    --------
    >>> moved_axes([Step("X", 0, 1, "s00", 0, moves=({"x": 1.0, "y": 0.0},))])
    ('x', 'y')
    """
    named = {k for step in steps for move in step.moves for k in move}
    return tuple(k for k in AXES if k in named)


class _FiveAxisExperiment(Experiment):
    """What the five-axis kinds share: the rig, the simulated world, controller and sensor,
    and the measurement of a step. A kind writes :meth:`plan_steps`, a pure function of the
    protocol and the :class:`Rig` (:func:`pose_step`, :func:`approach`)."""

    def plan(self) -> list[Step]:
        rig = load_rig(self.protocol, self.base_dir)
        return finish_plan(self.plan_steps(rig), rig)

    @abstractmethod
    def plan_steps(self, rig: Rig) -> list[Step]:
        """The kind's steps in run order, each with its moves (pure: reads the protocol)."""

    # -- devices --------------------------------------------------------------------------
    def _controller_params(self) -> dict[str, Any]:
        """The simulated controller's noise, repeatability and backlash as declared."""
        fields = set(SimulatedFiveAxis.__dataclass_fields__)
        return {**self.protocol.device.model_dump(include=fields),
                "limits": dict(self.rig.geometry.limits)}

    def open(self, steps: Sequence[Step], prior_events: Sequence[Mapping[str, str]] = ()
             ) -> Devices:
        p = self.protocol
        self.rig = rig = load_rig(p, self.base_dir)
        self.world = PlatformWorld.from_seed(rig.geometry, p.seed, p.device.unmodelled_errors,
                                             p.device.rig_errors.model_dump())
        ce = p.camera.calibration_error  # the camera file minus the true camera
        self.camera_error = (draw_camera_error(p.seed, ce.std, ce.offsets, rig.camera)
                             if p.device.unmodelled_errors else dict.fromkeys(INTRINSICS, 0.0))
        self.true_camera = rig.camera.shifted({k: -v for k, v in self.camera_error.items()})
        self.simulated = p.device.driver == "simulated"
        #: the axes the plan moves; the others are never sent, so a machine without them
        #: (a 3-axis XYZ controller) can run it. Checked against the controller at connect.
        self.moved_axes = moved_axes(steps)
        self._ahead = list(steps)  # the look-ahead window's order
        self._index = {s.key: i for i, s in enumerate(steps)}
        if self.simulated:
            self.controller = SimulatedFiveAxis(**self._controller_params())
        else:
            from seeprobe.conventions.plugins import get_driver

            try:  # grbl, or a plugin's driver (entry point seeprobe.devices)
                self.controller = get_driver("device", p.device.driver).create(
                    p.device.model_dump())
            except ValueError as exc:
                raise DeviceFault(str(exc)) from None
        self._events: list[tuple[str, str]] = []
        if self.simulated:
            self.controller.connect()
        else:
            self._connect_hardware(prior_events)
        u = self.world.unmodelled
        if p.measurement == "ideal":
            self.sensor = IdealPoseSensor()
        elif p.measurement == "corners":
            true_obj = (None if u is None else
                        u.target_points(rig.board.object_points(), rig.board.centre_mm))
            self.sensor = CornerPoseSensor(rig.camera, rig.board, p.optics.corner_noise_px,
                                           true_camera=self.true_camera,
                                           true_object_points=true_obj)
        else:
            from seeprobe.vision.boards import CheckerboardSpec

            focus_mm = p.optics.focus_distance_mm or float(rig.focus[2])
            printed = None if u is None else CheckerboardSpec(
                rig.board.cols, rig.board.rows,
                rig.board.pitch_mm * (1.0 + 1e-6 * u.target_scale_ppm))
            self.sensor = ImagePoseSensor(rig.camera, rig.board, noise_sigma=p.camera.noise_sigma,
                                          blur_sigma_px=p.camera.blur_sigma_px,
                                          focus_distance_mm=focus_mm,
                                          aperture_mm=p.optics.aperture_mm,
                                          roi_margin_px=p.optics.roi_margin_px,
                                          true_camera=self.true_camera, true_board=printed)
        self._executor = None
        self._futures: dict[tuple, tuple[np.ndarray, Any]] = {}
        if p.measurement == "camera" and self.simulated:
            from seeprobe.execute import Context

            self._executor, self._owns_executor = _step_executor(p.optics.workers)
            self._sensor_context = Context.of(self.sensor)
        simulation = None
        if self.simulated or p.camera.driver == "synthetic":
            simulation = {**self.world.describe(),
                          "camera_error": {"file_minus_true": self.camera_error,
                                           "true_camera": self.true_camera.to_dict()}}
            if p.measurement == "camera" and u is not None and u.target_flatness_um:
                simulation["notes"] = ["image mode renders the target flat (its print scale "
                                       "is rendered, its bow only in corners mode)"]
        return Devices(device=self.controller.describe(), sensor=self.sensor.describe(),
                       platform=str(rig.platform.path), platform_doc=self._platform_doc(),
                       focus_point_mm=rig.focus.tolist(), board=rig.board.spec(),
                       simulation=simulation)

    def _connect_hardware(self, prior_events: Sequence[Mapping[str, str]]) -> None:
        """Connect (and home), refusing -- as bad input, before anything is recorded -- a
        controller that lacks an axis the protocol moves, and a resume after an alarm that
        may have lost the position, unless the protocol homes or the operator confirms."""
        from seeprobe.devices.grbl import EVENT_POSITION_CONFIRMED, PositionUnknown

        d = self.protocol.device
        lost = _position_lost(prior_events)
        if lost and not d.homing and not d.confirm_position:
            raise ValueError(
                f"device.homing: the run stopped after '{lost}', so the machine position may be "
                "lost; resume with --set device.homing=true (homes first) or, once the position "
                "is checked, --set device.confirm_position=true"
            )
        try:
            self.controller.connect()
        except PositionUnknown as exc:
            raise ValueError(f"device.homing: {exc}") from None
        missing = self.controller.missing_axes(self.moved_axes)
        if missing:
            have = "".join(self.controller.axes).upper()
            raise ValueError(
                f"device: the controller on {self.controller.port} has axes {have}; this "
                f"protocol moves {''.join(self.moved_axes).upper()}, missing {', '.join(missing)}"
            )
        if d.homing:
            self.controller.home()
        elif lost:
            self._events.append((EVENT_POSITION_CONFIRMED, f"resumed after '{lost}' on the "
                                 "operator's confirmation of the machine position"))

    def take_events(self) -> list[tuple[str, str]]:
        events, self._events = getattr(self, "_events", []), []
        take = getattr(getattr(self, "controller", None), "take_events", None)
        return events + (take() if take else [])

    def _platform_doc(self) -> dict[str, Any]:
        """The platform file as used (camera inline), so the analysis works from any folder."""
        doc = {k: v for k, v in self.rig.platform.raw.items() if k != "camera"}
        doc["camera"] = self.rig.camera.to_dict()
        return doc

    def close(self) -> None:
        executor = getattr(self, "_executor", None)
        if executor is not None:
            for _, handle in self._futures.values():  # look-ahead nobody will read
                handle.cancel()
            self._futures.clear()
            if self._owns_executor:
                executor.close(cancel=True)
            self._executor = None
        ctrl = getattr(self, "controller", None)
        if ctrl is not None:
            ctrl.close()

    # -- measuring ------------------------------------------------------------------------
    def _simulate(self, step: Step, device_seq: np.random.SeedSequence,
                  ) -> tuple[dict[str, float], dict[str, float]]:
        """What the simulated controller will report and where it will truly be (pure)."""
        sim = SimulatedFiveAxis(**self._controller_params())
        sim.connect()
        sim.reseed(np.random.default_rng(device_seq))
        reported: dict[str, float] = {}
        for move in step.moves:
            reported = sim.move_to(move)
        return reported, sim.true_position()

    def _prefetch(self, key: tuple) -> None:
        """Submit image measurements of this and the next few steps to the workers."""
        if self._executor is None:
            return
        start = self._index[key]
        for step in self._ahead[start : start + 4 * self._executor.workers]:
            if step.key in self._futures:
                continue
            device_seq, sensor_seq = step_seed(self.protocol.seed, step).spawn(2)
            reported, true = self._simulate(step, device_seq)
            T_true, T_prior = self._poses(step, reported, true)
            seeds = sensor_seq.spawn(step.frames)
            handle = self._executor.submit(_measure_step, T_true, T_prior, seeds,
                                           context=self._sensor_context)
            self._futures[step.key] = (T_true, handle)

    def measure(self, step: Step, seq: np.random.SeedSequence) -> SampleRecord:
        self._prefetch(step.key)
        device_seq, sensor_seq = seq.spawn(2)
        if self.simulated:
            self.controller.reseed(np.random.default_rng(device_seq))
        reported: dict[str, float] = {}
        for move in step.moves:
            reported = self.controller.move_to(move)
        # an axis the protocol does not move and the machine lacks sits at its planned value
        planned = _q_dict(np.asarray(step.params["q"]))
        reported = {**{k: planned[k] for k in AXES if k not in self.moved_axes}, **reported}
        missing = [k for k in AXES if k not in reported]
        if missing:
            raise DeviceFault(
                f"{self.controller.describe().get('driver', 'controller')}: reports no "
                f"{', '.join(missing).upper()} position; the five-axis kinds need X Y Z A C"
            )
        true = self.controller.true_position() if self.simulated else dict(reported)
        T_true, T_prior = self._poses(step, reported, true)
        seeds = sensor_seq.spawn(step.frames)
        pending = self._futures.pop(step.key, None)
        done = (pending[1].result() if pending is not None
                and np.allclose(pending[0], T_true, atol=1e-12) else None)
        if done is not None and done.ok:
            frames = done.value
        else:  # not prefetched, moved since, or the job failed: measure (or raise) here
            frames = _measure_step(self.sensor, T_true, T_prior, seeds)
        return self._record(step, reported, true, T_true, frames)

    def _poses(self, step: Step, reported: Mapping[str, float], true: Mapping[str, float]
               ) -> tuple[np.ndarray, np.ndarray]:
        """``(T_true, T_prior)``: the board's true pose in the camera (the simulated world
        at the true axes) and the prior the reported axes give (the declared model)."""
        T_true = self.world.T_cam_target(true, step.params["progress"])[0]
        T_prior = forward(_q_array(reported), self.rig.geometry, self.rig.phi_model)[0]
        return T_true, T_prior

    def sample_image(self, step: Step, record: SampleRecord) -> np.ndarray:
        """The full camera image of a stored simulated sample's first frame (``export
        --images``): the crop the run rendered and measured, byte for byte (the same true
        rig, pose and frame seed), in a full frame (:meth:`ImagePoseSensor.full_frame`)."""
        reported = {k: record.values[c] for c, k in zip(MOTOR_COLUMNS, AXES, strict=True)}
        true = {k: record.truth[c] for c, k in zip(MOTOR_COLUMNS, AXES, strict=True)}
        T_true, T_prior = self._poses(step, reported, true)
        frame_seq = step_seed(self.protocol.seed, step).spawn(2)[1].spawn(step.frames)[0]
        # the outside of the crop: a child of the frame's seed, a stream the run never drew
        return self.sensor.full_frame(T_true, T_prior, np.random.default_rng(frame_seq),
                                      np.random.default_rng(frame_seq.spawn(1)[0]))

    def write_frame_index(self, written: Sequence[tuple[SampleRecord, str]], out_dir: Path
                          ) -> dict[str, Any]:
        """``export --images``: ``camera.yaml`` and ``motors.csv`` (image, the reported motor
        values, role) beside the images -- the DATA_DIR of ``seeprobe calibrate-platform``."""
        from seeprobe.kinds.export_images import save_frame_files

        rows = [{"image": name, **{c: r.values[c] for c in MOTOR_COLUMNS},
                 "role": r.condition if r.condition == "identification" else "validation"}
                for r, name in written]
        camera = save_frame_files(self.sensor.camera, rows, out_dir / "motors.csv")
        platform = self.rig.platform.path
        return {"images": len(rows), "camera": str(camera), "motors": str(out_dir / "motors.csv"),
                "platform": str(platform),
                "next": f"seeprobe calibrate-platform {out_dir} --platform {platform}"}

    def _record(self, step: Step, reported: dict, true: dict, T_true: np.ndarray,
                frames: list[dict]) -> SampleRecord:
        ok = [f for f in frames if f.get("status") == "ok"]
        stored_frames = [{k: v for k, v in f.items() if k != "cov"} for f in frames]
        truth = {**_motor_values(true), **pose_values(T_true)}
        extra: dict[str, Any] = {}
        if len(ok) < len(frames):
            extra["frames_failed"] = len(frames) - len(ok)
        base = dict(condition=step.condition, condition_index=step.condition_index,
                    trial=step.trial, sample=step.sample, sample_index=step.sample_index,
                    nominal=dict(step.nominal), truth=truth, frames=stored_frames)
        if not ok:
            reason = next((f.get("reason") for f in frames if f.get("reason")), "no frame")
            return SampleRecord(status="failed", reason=reason,
                                values=_motor_values(reported), extra=extra or None, **base)
        T = mean_pose(ok)
        cov = np.mean([np.asarray(f["cov"]) for f in ok], axis=0) / len(ok)
        values = {**_motor_values(reported), **pose_values(T)}
        u = np.sqrt(np.diag(cov))
        values.update({f"u_{c}": v for c, v in zip(POSE_COLUMNS, [*u[:3], *np.degrees(u[3:])],
                                                     strict=True)})
        values["reprojection_rms_px"] = float(np.mean([f["reprojection_rms_px"] for f in ok]))
        # systematic parts (camera calibration) are common to the frames: RMS, not / sqrt(n)
        values.update({k: float(np.sqrt(np.mean([f[k] ** 2 for f in ok])))
                       for k in ok[0] if k.startswith("us_")})
        values.update(self._derived(step, T))
        extra["cov"] = cov.tolist()
        corners = [f["corners_px"] for f in ok if f.get("corners_px") is not None]
        if len(corners) == len(ok):  # the mean corners and their per-coordinate σ: refinement
            from seeprobe.devices.five_axis_sensor import per_coordinate_sigma

            extra["corners_px"] = np.mean(corners, axis=0).tolist()
            n = len(corners[0])
            extra["corner_sigma_px"] = float(np.sqrt(np.mean(
                [per_coordinate_sigma(f["reprojection_rms_px"], n) ** 2 for f in ok]) / len(ok)))
        return SampleRecord(status="ok", values={k: float(v) for k, v in values.items()},
                            extra=extra, **base)

    def _derived(self, step: Step, T: np.ndarray) -> dict[str, float]:
        """Kind-specific values computed from the measured pose (none by default)."""
        return {}


class FiveAxisCalibration(_FiveAxisExperiment):
    """Identification poses (Eq. 13–14) then the 200-pose validation circle (Section 5)."""

    def plan_steps(self, rig: Rig) -> list[Step]:
        p = self.protocol
        ident = p.identification
        g = rig.geometry
        try:
            free = free_mask(fixed=fixed_names(ident.fix))
        except KeyError as exc:
            raise ProtocolError([f"identification.fix: {exc.args[0]}"]) from None
        lim = g.limits
        d = p.device
        a_lo, a_hi = ident.a_range_deg or lim.get("a_deg", (-30.0, 30.0))
        c_lo, c_hi = ident.c_range_deg or lim.get("c_deg", (-180.0, 180.0))
        if not ident.a_range_deg and "a_deg" in lim:
            a_lo += d.approach_deg  # room for the approach from below
        if not ident.c_range_deg and "c_deg" in lim:
            c_lo += d.approach_deg
        rng = np.random.default_rng(np.random.SeedSequence([p.seed, 0x1DE]))
        try:
            if ident.poses_file:
                Q = read_motors_csv(self.base_dir / ident.poses_file, need_image=False)[1]
                check_pose_set(Q, g, free)
            else:
                Q = plan_identification(
                    g, ident.poses, focus_point_cam_mm=rig.focus, a_range_deg=(a_lo, a_hi),
                    c_range_deg=(c_lo, c_hi), rng=rng, optimise_o1=ident.optimise_o1, free=free,
                ).Q
            circle = plan_circle(
                g, p.validation.poses, focus_point_cam_mm=rig.focus,
                center_point_target_mm=rig.board.centre_mm,
                tilt_amplitude_deg=p.validation.tilt_amplitude_deg,
                a_start_deg=p.validation.a_start_deg, c_start_deg=p.validation.c_start_deg,
            ).Q if p.validation.poses > 0 else np.zeros((0, 5))
        except (PlanningError, IdentificationError) as exc:
            raise ProtocolError([f"identification.poses: {exc}"]) from None
        except InputError as exc:
            raise ProtocolError([f"identification.poses_file: {exc}"]) from None
        except ValueError as exc:
            raise ProtocolError([f"identification: {exc}"]) from None
        circle = _wrap_c(circle, g.limits.get("c_deg", (-np.inf, np.inf)), d.approach_deg)
        parts = (("identification", "pose", Q), ("validation", "circle", circle))
        return [pose_step(rig, p.frames, name, ci, 1, f"{label}-{i + 1:03d}", i, q, approach(q, d))
                for ci, (name, label, poses) in enumerate(parts) for i, q in enumerate(poses)]


def _wrap_c(Q: np.ndarray, c_limits_deg: tuple[float, float], approach_deg: float) -> np.ndarray:
    """C by whole turns into the limits, leaving room for the approach from below."""
    lo, hi = c_limits_deg[0] + approach_deg, c_limits_deg[1]
    Q = Q.copy()
    for k in (360.0, -360.0):
        c = Q[:, 4]
        Q[~((lo <= c) & (c <= hi)) & (lo <= c + k) & (c + k <= hi), 4] += k
    return Q


class FiveAxisRepeats(_FiveAxisExperiment):
    """ISO 9283-style pose repeatability (cycles over P1…) and ISO 230-2 bidirectional runs."""

    def plan_steps(self, rig: Rig) -> list[Step]:
        p = self.protocol
        if p.conditions:
            poses = [(c.name, np.array([c.nominal[k] for k in MOTOR_COLUMNS])) for c in p.conditions]
        else:
            a = [0.0, 15.0, -15.0, 15.0, -15.0]
            c = [0.0, 45.0, 135.0, -135.0, -45.0]
            Q = plan_focus_poses(a, c, rig.geometry, rig.focus)
            poses = [(f"P{i + 1}", q) for i, q in enumerate(Q)]
        # ISO 9283: each cycle visits P1 … Pn in turn, every pose approached from one side
        steps = [pose_step(rig, p.frames, name, ci, cycle, "pose", 0, q, approach(q, p.device))
                 for cycle in range(1, p.repeats + 1) for ci, (name, q) in enumerate(poses)]
        if p.bidirectional is not None:
            steps += self._bidirectional(rig, len(poses))
        return steps

    def _targets(self) -> np.ndarray:
        b = self.protocol.bidirectional
        if b.targets_mm:
            return np.array(sorted(b.targets_mm), float)
        # ISO 230-2: irregular spacing so that periodic errors are not sampled in phase
        rng = np.random.default_rng(np.random.SeedSequence([self.protocol.seed, 0x2302]))
        base = np.linspace(-30.0, 30.0, 8)
        jitter = rng.uniform(-0.3, 0.3, base.size) * (base[1] - base[0])
        jitter[[0, -1]] = 0.0
        return np.round(base + jitter, 3)

    def _bidirectional(self, rig: Rig, ci: int) -> list[Step]:
        b = self.protocol.bidirectional
        j = "xyz".index(b.axis)
        # the board's centre at the focus point, so that it stays in view over the travel
        q0 = plan_focus_poses([0.0], [0.0], rig.geometry, rig.focus,
                              point_target_mm=rig.board.centre_mm)[0]
        targets = self._targets()
        steps = []
        order = ([(i, +1) for i in range(targets.size)]
                 + [(i, -1) for i in reversed(range(targets.size))])
        for run in range(1, b.runs + 1):
            for si, (i, direction) in enumerate(order):
                q = q0.copy()
                q[j] = targets[i]
                sign = "+" if direction > 0 else "-"
                moves = list(approach(q, self.protocol.device, direction={b.axis: float(direction)}))
                if len(moves) == 2:  # the test axis overruns by overrun_mm, the others approach
                    moves[0] = {**moves[0], b.axis: float(targets[i] - direction * b.overrun_mm)}
                steps.append(pose_step(rig, self.protocol.frames, f"{b.axis}-axis", ci, run,
                                       f"t{i + 1:02d}{sign}", si, q, moves, axis=b.axis,
                                       direction=direction, target_mm=float(targets[i])))
        return steps

    def _derived(self, step: Step, T: np.ndarray) -> dict[str, float]:
        if "target_mm" not in step.params:
            return {}
        q = np.array(step.params["q"])
        pos = _axis_position(T, q, "xyz".index(step.params["axis"]), self.rig.geometry,
                             self.rig.phi_model)
        return {"position_mm": pos, "deviation_um": (pos - step.params["target_mm"]) * 1e3}


def _axis_position(T_measured: np.ndarray, q: np.ndarray, j: int, geometry, phi) -> float:
    """Axis position from vision: the commanded value plus how far the measured target origin
    sits from where the model puts it, along the image of the axis' motion.

    The camera only translates with X, Y, Z, so the target origin in the camera frame (the
    well-measured part of the pose) moves by ``−R_camᵀ·d_axis`` per mm of axis travel.
    """
    t_nom = forward(q, geometry, phi)[0][:3, 3]
    q1 = q.copy()
    q1[j] += 1.0
    d = t_nom - forward(q1, geometry, phi)[0][:3, 3]  # camera +1 mm: origin moves by −d
    d /= np.linalg.norm(d)
    return float(q[j] + d @ (t_nom - T_measured[:3, 3]))


class SingleAxisDistance(_FiveAxisExperiment):
    """X, Y, Z each moved ``steps`` times by ``step_mm`` (Fig. 6): d_a, d_m, d_e per step."""

    def plan_steps(self, rig: Rig) -> list[Step]:
        p = self.protocol
        dc = p.distance
        a = p.start.get("a_deg", 0.0)
        c = p.start.get("c_deg", 0.0)
        q0 = plan_focus_poses([a], [c], rig.geometry, rig.focus)[0]
        for k, col in enumerate(MOTOR_COLUMNS[:3]):
            if col in p.start:
                q0[k] = p.start[col]
        # X Y Z only, unless the start pose turns the table: a 3-axis machine runs it
        moved = ("x", "y", "z") + tuple(k for k, v in (("a", a), ("c", c)) if v != 0)
        direction = 1.0 if dc.step_mm > 0 else -1.0
        steps = []
        for ci, axis in enumerate(dc.axes):
            j = "xyz".index(axis)
            for trial in range(1, p.repeats + 1):
                for i in range(dc.steps + 1):
                    q = q0.copy()
                    q[j] += i * dc.step_mm
                    steps.append(pose_step(rig, p.frames, axis.upper(), ci, trial, f"s{i:02d}",
                                           i, q, approach(q, p.device, moved, {axis: direction})))
        return steps


def _position_lost(events: Sequence[Mapping[str, str]]) -> str | None:
    """The last position-losing event of a run not followed by homing or a confirmation
    (its message without the port), else ``None``."""
    from seeprobe.devices.grbl import EVENT_HOMED, EVENT_POSITION_CONFIRMED, EVENT_POSITION_LOST

    lost = None
    for event in events:
        if event["kind"] == EVENT_POSITION_LOST:
            lost = event["message"].split(": ", 1)[-1]
        elif event["kind"] in (EVENT_HOMED, EVENT_POSITION_CONFIRMED):
            lost = None
    return lost

