"""``seeprobe export RUN --images DIR``: a stored simulated run's camera frames as files the
offline commands read.

A simulated run's frames are a function of what the store keeps: the effective protocol
(camera, map or board, render effects), the run's seed and every sample's true pose. So the
frames are rendered again here rather than kept in the store (a server store has no folder
beside it, and a run in ``ideal`` or ``corners`` mode never rendered any):

- planar kinds (``diffdrive-runs``, ``arm-pick-place``): one image per sample of the map
  sheet with the robot at its true pose, drawn with the seed of the sample's first frame
  (:func:`seeprobe.kinds.planar.frame_seed`), so for a ``camera`` run of the NXT robot the image
  is the sample's first measured frame (an arm's frames settle towards the rest pose; its
  image shows the rest pose); plus ``camera.yaml``, ``map.yaml`` and ``frames.csv`` (image, key,
  true pose) — ``seeprobe track DIR/*.png --map DIR/map.yaml --camera DIR/camera.yaml``.
- five-axis kinds: one full image per sample of its first frame, made by the kind
  (:meth:`~seeprobe.kinds.five_axis.experiment._FiveAxisExperiment.sample_image`): the run's
  true rig (true camera, printed board, the run seed's draw) renders the board at the
  sample's true pose; the crop around the board is the crop the run measured, byte for byte,
  and the rest of the frame has its own noise; plus
  ``camera.yaml`` and ``motors.csv`` (image, the reported motor values, role) — the
  DATA_DIR of ``seeprobe calibrate-platform DIR --platform PLATFORM.yaml``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from seeprobe.conventions.errors import InputError
from seeprobe.execute import InlineExecutor, use_executor
from seeprobe.kinds import get_kind, schemas
from seeprobe.protocol import ProtocolError, load_protocol_text


class ExportImagesError(InputError, ValueError):
    """The run's frames cannot be made (a real rig's run, a moved protocol, no samples)."""


def image_name(condition: str, trial: int, sample: str) -> str:
    """The file name of one sample's frame.

    Examples
    --------
    >>> image_name("left", 3, "end")
    'left-003-end.png'
    """
    safe = "".join(ch if ch.isalnum() or ch in "._-" else "_" for ch in f"{condition}-{trial:03d}-{sample}")
    return safe + ".png"


def exports_frames(experiment_class: type) -> bool:
    """Whether a kind's experiment makes camera frames of its stored samples: it has
    ``sample_image(step, record)`` (one image) and ``write_frame_index(written, out_dir)``
    (the files beside the images, and what was written), as the planar and five-axis
    experiments do; a plugin kind gets ``export --images`` by writing the two."""
    return all(callable(getattr(experiment_class, name, None))
               for name in ("sample_image", "write_frame_index"))


def _experiment(run: Any, experiment_class: type):
    """The run's experiment rebuilt from its stored effective protocol, in ``camera`` mode
    (the same seed: the same true rig), opened, and its plan's steps by key."""
    protocol_path = run.provenance.protocol_path
    base_dir = Path(protocol_path).parent if protocol_path else Path(".")
    try:
        loaded = load_protocol_text(run.protocol_yaml, file=f"run {run.run_id} protocol",
                                    overrides=["measurement=camera"], schemas=schemas())
    except ProtocolError as exc:
        raise ExportImagesError(f"run {run.run_id}: stored protocol: {exc.problems[-1]}") from None
    model = loaded.model
    if model.device.driver != "simulated" or model.camera.driver != "synthetic":  # type: ignore[attr-defined]
        raise ExportImagesError(
            f"run {run.run_id} ran on a real rig (device {model.device.driver}, camera "  # type: ignore[attr-defined]
            f"{model.camera.driver}): its frames came from the camera, not from the store")  # type: ignore[attr-defined]
    try:
        experiment = experiment_class(model, base_dir)
        steps = experiment.plan()
        experiment.open(steps)
    except (ProtocolError, ValueError, OSError) as exc:
        text = exc.problems[-1] if isinstance(exc, ProtocolError) else str(exc)
        raise ExportImagesError(f"run {run.run_id}: cannot rebuild its camera from the stored "
                                f"protocol (relative to {base_dir}): {text}") from None
    return experiment, {s.key: s for s in steps}


def save_frame_files(camera: Any, rows: list[dict[str, Any]], index: Path) -> Path:
    """Beside the exported frames: ``camera.yaml`` (the declared camera they are measured
    with, its path returned) and their CSV ``index``, one row a frame."""
    import pandas as pd

    from seeprobe.vision.camera_model import save_camera

    path = index.parent / "camera.yaml"
    save_camera(camera, path, comment="seeprobe export --images: the simulated camera the "
                                      "frames were made with")
    pd.DataFrame(rows).to_csv(index, index=False)
    return path


def _write_images(experiment, records, steps, out_dir: Path, say) -> list[tuple[Any, str]]:
    """Each sample's image, made by the kind (``experiment.sample_image``): ``(record, file
    name)`` of each, ``say(done, total, name)`` as each is written."""
    import cv2

    written: list[tuple[Any, str]] = []
    for r in records:
        if r.key not in steps:
            raise ExportImagesError(f"sample {r.condition} #{r.trial} {r.sample} is not in "
                                    "the stored protocol's plan")
        name = image_name(r.condition, r.trial, r.sample)
        if not cv2.imwrite(str(out_dir / name), experiment.sample_image(steps[r.key], r)):
            raise OSError(f"{out_dir / name}: cannot be written")
        written.append((r, name))
        say(len(written), len(records), name)
    return written


def export_images(store: Any, run_id: str, out_dir: Path,
                  progress: Callable[[int, int, str], None] | None = None) -> dict[str, Any]:
    """Write the frames of simulated run ``run_id`` to ``out_dir`` (created; existing files
    of the same names are replaced) and return what was written.

    Raises
    ------
    ExportImagesError
        A run of a real rig, of a kind without a camera, without samples, or whose protocol's
        camera/map/platform files cannot be found from the stored protocol path.
    """
    run = store.get_run(run_id)
    experiment_class = get_kind(run.kind).experiment_class()
    if not exports_frames(experiment_class):
        raise ExportImagesError(f"run {run_id}: kind {run.kind} has no camera frames to export")
    records = [r for r in store.iter_samples(run_id) if r.truth]
    if not records:
        raise ExportImagesError(f"run {run_id}: no sample with a stored true pose")
    say = progress or (lambda i, n, name: None)
    # every kind renders here, a sample at a time: the experiment opens no worker pool
    # (it would start and warm workers that no export job uses)
    with use_executor(InlineExecutor()):
        experiment, steps = _experiment(run, experiment_class)
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
            written = _write_images(experiment, records, steps, out_dir, say)
            doc = experiment.write_frame_index(written, out_dir)
        finally:
            experiment.close()
    return {"run_id": run_id, "protocol_kind": run.kind, "folder": str(out_dir), **doc}
