"""Manual, operator-prompted trials measured from real frames (``device.driver: manual``).

The operator moves the robot (the NXT is started by its button, the youBot by its own
controller) and presses Enter; the camera (``opencv``, ``folder`` or ``video``) captures the
sample's frames and the ArUco map tracker measures each. With ``camera.driver: synthetic``
there are no real frames: the experiment keeps its simulated measurement, and the prompts
make a rehearsal of the session.

Recorded sources replay in plan order: before each capture the source is positioned at the
frames the plan takes before this step, so a resumed, skipped or redone sample reads the
images recorded for it.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from seeprobe.devices.base import FrameSource
from seeprobe.devices.cameras import frames_before, make_frame_source

#: the camera driver whose frames the experiment renders; every other one (opencv, folder,
#: video, a plugin's) delivers real frames
RENDERED_DRIVER = "synthetic"

SKIPPED_REASON = "skipped by the operator"


def frame_values(result: Any) -> dict[str, Any]:
    """A tracker result as a frame row: ``status``, ``reason`` and the unit-suffixed values."""
    d = result.to_dict()
    ok = bool(d.get("ok"))
    return {"status": "ok" if ok else "failed", "reason": None if ok else d.get("error"),
            **{k: float(d[k]) if ok and d.get(k) is not None else None
               for k in ("x_mm", "y_mm", "theta_deg", "u_x_mm", "u_y_mm", "u_theta_deg")}}


def check_manual_config(
    camera_section: Mapping[str, Any], base_dir: str | os.PathLike[str]
) -> list[str]:
    """Problems (``field: message`` lines) of a manual run's camera section, found before any
    device is opened: a map is needed, a recorded source must exist."""
    driver = camera_section.get("driver", "synthetic")
    if driver == RENDERED_DRIVER:
        return []
    base = Path(base_dir)
    problems = []
    if not camera_section.get("map"):
        problems.append("camera.map: required to measure manual trials (MAP.yaml of the markers)")
    elif not (base / str(camera_section["map"])).is_file():
        problems.append(f"camera.map: {base / str(camera_section['map'])} does not exist")
    if camera_section.get("calibration") and not (base / str(camera_section["calibration"])).is_file():
        problems.append(f"camera.calibration: {base / str(camera_section['calibration'])} does not exist")
    source = camera_section.get("source")
    if driver in ("folder", "video"):
        if source is None or str(source).strip() == "":
            problems.append(f"camera.source: required for camera.driver {driver}")
        else:
            path = base / Path(str(source)).expanduser()  # an absolute path stays
            if driver == "folder" and not path.is_dir():
                problems.append(f"camera.source: {path} is not a folder of images")
            if driver == "video" and not path.is_file():
                problems.append(f"camera.source: {path} is not a video file")
    return problems


class ManualSession:
    """What an experiment holds for ``device.driver: manual``: prompts every sample, and
    measures it from real frames when the camera captures (its frame source and the ArUco
    map tracker), else leaves the measurement to the experiment's simulated model (a
    rehearsal of the session).

    ``run(step, prompt)`` returns ``(outcome, frames, extra)`` with outcome ``"measured"``
    (``frames`` are tracker rows), ``"skipped"`` (store the sample as failed with
    :data:`SKIPPED_REASON`) or ``"simulate"`` (the operator said go; measure as simulated).

    Parameters
    ----------
    camera_section : the protocol's ``camera`` (``driver`` opencv, folder, video or a
        plugin's, ``source``, ``map`` and optional ``calibration``, relative to ``base_dir``),
        checked by
        :func:`check_manual_config`.
    operator : :class:`seeprobe.devices.operator.Operator`
    steps : the run's plan (for replaying recorded frames in plan order)

    Raises
    ------
    ValueError
        Bad input: no operator; a map, camera or source that cannot be read.
    """

    def __init__(self, camera_section: Mapping[str, Any], base_dir: str | os.PathLike[str],
                 operator: Any, steps: Sequence[Any] | None = None) -> None:
        if operator is None:
            raise ValueError("device.driver manual: needs an operator (seeprobe run asks on the "
                             "terminal; --yes reads the answers from standard input)")
        self.operator = operator
        self.steps = list(steps) if steps is not None else None
        self.frames: FrameSource | None = None
        if camera_section.get("driver", RENDERED_DRIVER) != RENDERED_DRIVER:
            from seeprobe.vision.aruco_map import MapTracker, load_map
            from seeprobe.vision.camera_model import load_camera

            base = Path(base_dir)
            calibration = camera_section.get("calibration")
            self.tracker = MapTracker(load_map(base / str(camera_section["map"])),
                                      load_camera(base / str(calibration)) if calibration else None)
            self.frames = make_frame_source(camera_section, base)

    def run(self, step: Any, prompt: str) -> tuple[str, list[dict[str, Any]] | None, dict[str, Any]]:
        """Prompt, then (when the camera captures) capture ``step.frames`` frames and track
        them; ``extra`` holds the operator's answers and the image names."""
        answers = []
        while True:
            answers.append(self.operator.ask(prompt))
            if answers[-1] == "redo":
                continue  # the operator restages the trial; ask again
            if answers[-1] == "skip" or self.frames is None:
                outcome = "skipped" if answers[-1] == "skip" else "simulate"
                return outcome, None, {"operator": answers}
            rows, names = self._capture(step)
            ok = [r for r in rows if r["status"] == "ok"]
            if ok:
                x = np.mean([r["x_mm"] for r in ok])
                y = np.mean([r["y_mm"] for r in ok])
                self.operator.tell(f"    measured x = {x:.1f} mm, y = {y:.1f} mm "
                                   f"({len(ok)}/{len(rows)} frames)")
            else:
                self.operator.tell(f"    not measured: {rows[0]['reason']}")
                if getattr(self.operator, "interactive", False):
                    retry = self.operator.ask("the markers were not measured: r = redo (asked again), "
                                              "Enter = keep the sample as failed, s = skip it")
                    answers.append(retry)
                    if retry == "redo":
                        continue
                    if retry == "skip":
                        return "skipped", None, {"operator": answers}
            extra: dict[str, Any] = {"operator": answers}
            if names:
                extra["images"] = names
            return "measured", rows, extra

    def _capture(self, step: Any) -> tuple[list[dict[str, Any]], list[str]]:
        if self.steps is not None and hasattr(self.frames, "seek"):
            self.frames.seek(frames_before(self.steps, step))
        images = self.frames.capture(int(step.frames))
        names = [p.name for p in getattr(self.frames, "last_files", [])][: len(images)]
        label = getattr(step, "label", None) or str(getattr(step, "key", ""))
        rows = []
        for i, image in enumerate(images):
            name = names[i] if i < len(names) else f"{label}#{i}"  # a live camera has no files
            rows.append(frame_values(self.tracker.track(image, name)))
        return rows, names

    @staticmethod
    def skipped_frames() -> list[dict[str, Any]]:
        """The frame row of a skipped sample (so the stored reason says why)."""
        return [{"status": "failed", "reason": SKIPPED_REASON}]

    def describe(self) -> dict[str, Any]:
        doc: dict[str, Any] = {"driver": "manual", "operator": type(self.operator).__name__}
        if self.frames is None:
            return doc | {"camera": "synthetic (rehearsal: measurements simulated)"}
        map_path = getattr(self.tracker.map, "path", None)
        return doc | {"camera": self.frames.describe(),
                      "tracker": {"map": str(map_path) if map_path else None,
                                  "calibrated": self.tracker.camera is not None}}

    def close(self) -> None:
        if self.frames is not None:
            self.frames.close()


def diffdrive_prompt(step: Any, repeats: int, path: str) -> str:
    """The NXT study's operator instruction for a ``start`` or ``end`` sample."""
    head = f"{step.condition} trial {step.trial}/{repeats}"
    if step.sample == "start":
        return f"{head}: place the robot on the start template, press Enter when it is in place"
    return (f"{head}: start the robot with its button ({path} program), "
            "press Enter when it has stopped")


def arm_prompt(step: Any, repeats: int, mass_g: float | None) -> str:
    """The youBot study's operator instruction: the arm places a block, then the frames."""
    block = f"the {mass_g:g} g block" if mass_g is not None else "the block"
    where = ", ".join(f"{k} {v:g}" for k, v in step.nominal.items())
    return (f"{step.condition} trial {step.trial}/{repeats}: let the youBot place {block} "
            f"({where}), press Enter when the arm has stopped")
