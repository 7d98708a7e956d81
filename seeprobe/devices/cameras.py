"""Cameras behind :class:`~seeprobe.devices.base.FrameSource`: a live OpenCV capture, a folder
of recorded images, a video file.

Frames are OpenCV images (``numpy.ndarray``, BGR ``uint8``, or single-channel when recorded so).
Every source reads back what it actually got (resolution, exposure, autofocus, frame count)
into :meth:`describe`, which the runner stores as provenance: the five-axis study lists
autofocus as an error source, so a camera that refuses to turn it off says so there.
"""

from __future__ import annotations

import contextlib
import os
import re
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from seeprobe.devices.base import DeviceFault, FrameSource, MeasurementFailed

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm", ".webp")


@contextlib.contextmanager
def quiet_opencv() -> Iterator[None]:
    """Silence OpenCV's own warnings (``can't open camera by index``) while probing."""
    previous = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    try:
        yield
    finally:
        cv2.utils.logging.setLogLevel(previous)


def natural_key(name: str) -> list[Any]:
    """Sort key that puts ``img2`` before ``img10``."""
    return [int(part) if part.isdigit() else part.lower() for part in re.split(r"(\d+)", name)]


def parse_source(source: int | str | None) -> int | str:
    """A VideoCapture source: an index (``0``, ``"1"``), a device path or a URL."""
    if source is None:
        return 0
    if isinstance(source, int):
        return source
    text = str(source).strip()
    return int(text) if text.isdigit() else text


class OpenCVCamera:
    """A camera through ``cv2.VideoCapture``: index, device path (``/dev/video2``) or URL.

    Parameters
    ----------
    source : int or str
        Capture index, device path, file or stream URL (``rtsp://``, ``http://``).
    image_size : (int, int), optional
        Requested (width, height); the size actually delivered is read back.
    exposure : float, optional
        Manual exposure in the backend's units (V4L2: 100 µs steps); ``None`` leaves auto.
    autofocus : bool
        Autofocus on; default off (a refocus between samples moves the principal point).
    flush_frames : int, optional
        Frames grabbed and dropped before each capture, so that frames buffered while the
        device moved are not measured; default the backend's buffer size (at least 2) for a
        live camera, 0 for a file.
    capture_factory : callable, optional
        Builds the capture object (tests pass a fake); default ``cv2.VideoCapture``.
    """

    driver = "opencv"

    def __init__(self, source: int | str | None = 0, *, image_size: Sequence[int] | None = None,
                 exposure: float | None = None, autofocus: bool = False,
                 flush_frames: int | None = None, capture_factory: Callable[..., Any] | None = None) -> None:
        self.source = parse_source(source)
        self.requested = {"image_size": list(image_size) if image_size is not None else None,
                          "exposure": exposure, "autofocus": bool(autofocus)}
        factory = capture_factory or cv2.VideoCapture
        with quiet_opencv():
            self._cap = factory(self.source, cv2.CAP_ANY)
        if not self._cap.isOpened():
            raise DeviceFault(f"camera {self.source!r}: cannot be opened")
        # a camera (index, /dev/video*, network stream), not a file on disk
        self._live = (capture_factory is not None or isinstance(self.source, int)
                      or not Path(self.source).is_file())
        self._configure(image_size, exposure, autofocus)
        if flush_frames is None:
            buffered = int(max(self._get(cv2.CAP_PROP_BUFFERSIZE) or 0, 0))
            flush_frames = max(buffered, 2) if self._live else 0
        self.flush_frames = int(flush_frames)
        self.frames_captured = 0

    def _get(self, prop: int) -> float | None:
        value = float(self._cap.get(prop))
        return None if value == -1.0 else value  # -1: the backend does not know the property

    def _configure(self, image_size: Sequence[int] | None, exposure: float | None, autofocus: bool) -> None:
        self.warnings: list[str] = []
        if image_size is not None:
            self._cap.set(cv2.CAP_PROP_FRAME_WIDTH, float(image_size[0]))
            self._cap.set(cv2.CAP_PROP_FRAME_HEIGHT, float(image_size[1]))
        self._cap.set(cv2.CAP_PROP_AUTOFOCUS, 1.0 if autofocus else 0.0)
        if exposure is not None:
            # Manual exposure is backend-specific: V4L2 takes its menu value 1
            # (V4L2_EXPOSURE_MANUAL), DirectShow/MSMF the legacy 0.25.
            manual = 1.0 if self._backend() == "V4L2" else 0.25
            if not self._cap.set(cv2.CAP_PROP_AUTO_EXPOSURE, manual):
                self._cap.set(cv2.CAP_PROP_AUTO_EXPOSURE, 0.25 if manual == 1.0 else 1.0)
            self._cap.set(cv2.CAP_PROP_EXPOSURE, float(exposure))
        got = self.read_back()
        if image_size is not None and got["image_size"] != [int(image_size[0]), int(image_size[1])]:
            self.warnings.append(
                f"requested {image_size[0]}x{image_size[1]}, the camera delivers "
                f"{got['image_size'][0]}x{got['image_size'][1]}"
            )
        if not autofocus and got["autofocus"] not in (0.0,):
            read = got["autofocus"]
            state = "unknown to the backend" if read is None else f"read back {read:g}"
            self.warnings.append(f"autofocus could not be confirmed off ({state})")
        if exposure is not None and (got["exposure"] is None or abs(got["exposure"] - exposure) > 1e-6):
            self.warnings.append(f"exposure {exposure:g} requested, read back {got['exposure']}")

    def read_back(self) -> dict[str, Any]:
        """What the capture reports now (``None`` where the backend does not know)."""
        width, height = self._get(cv2.CAP_PROP_FRAME_WIDTH), self._get(cv2.CAP_PROP_FRAME_HEIGHT)
        return {"image_size": [int(width or 0), int(height or 0)],
                "fps": self._get(cv2.CAP_PROP_FPS), "autofocus": self._get(cv2.CAP_PROP_AUTOFOCUS),
                "auto_exposure": self._get(cv2.CAP_PROP_AUTO_EXPOSURE),
                "exposure": self._get(cv2.CAP_PROP_EXPOSURE),
                "focus": self._get(cv2.CAP_PROP_FOCUS),
                "buffer_size": self._get(cv2.CAP_PROP_BUFFERSIZE)}

    def capture(self, n_frames: int) -> list[np.ndarray]:
        """Drop the buffered frames, then read ``n_frames`` fresh ones."""
        for _ in range(self.flush_frames):
            self._cap.grab()
        before = self.frames_captured
        frames = _read_frames(self._cap, n_frames, lambda i: (
            f"camera {self.source!r}: no frame ({i + 1} of {n_frames}; {before + i} read "
            "before) - unplugged or stream ended?"))
        self.frames_captured += len(frames)
        return frames

    def close(self) -> None:
        self._cap.release()

    def _backend(self) -> str | None:
        try:
            return self._cap.getBackendName()
        except Exception:  # noqa: BLE001 - fakes and old builds lack it
            return None

    def describe(self) -> dict[str, Any]:
        return {"driver": self.driver, "source": self.source, "backend": self._backend(),
                "requested": dict(self.requested), "read_back": self.read_back(),
                "flush_frames": self.flush_frames, "frames_captured": self.frames_captured,
                "warnings": list(self.warnings)}


class FolderCamera:
    """Recorded images replayed in plan order: the k-th frame the plan asks for is the k-th
    image of the folder in natural name order (``img2`` before ``img10``).

    A resumed run starts at a later step: :meth:`seek` to the number of frames of the plan
    steps before it (see :func:`frames_before`).
    """

    driver = "folder"

    def __init__(self, folder: str | os.PathLike[str], pattern: str = "*") -> None:
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise ValueError(f"camera.source: {self.folder} is not a folder of images")
        self.files = sorted(
            (p for p in self.folder.glob(pattern) if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file()),
            key=lambda p: natural_key(p.name),
        )
        if not self.files:
            raise ValueError(f"camera.source: {self.folder} holds no images ({', '.join(IMAGE_SUFFIXES)})")
        self.position = 0
        self.last_files: list[Path] = []

    def seek(self, frame_index: int) -> None:
        """Continue with the image of this index (0-based)."""
        if not 0 <= frame_index <= len(self.files):
            raise DeviceFault(
                f"image folder {self.folder}: no image {frame_index} ({len(self.files)} images)"
            )
        self.position = int(frame_index)

    def capture(self, n_frames: int) -> list[np.ndarray]:
        """The next ``n_frames`` images; an unreadable one fails this sample only."""
        end = self.position + int(n_frames)
        if end > len(self.files):
            raise DeviceFault(
                f"image folder {self.folder}: {len(self.files)} images, the plan asks for image "
                f"{end} (recorded for another plan?)"
            )
        files = self.files[self.position:end]
        self.position = end
        self.last_files = files
        frames = []
        for path in files:
            image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
            if image is None:
                raise MeasurementFailed(f"{path}: cannot be read as an image")
            frames.append(image)
        return frames

    def close(self) -> None:
        pass

    def describe(self) -> dict[str, Any]:
        return {"driver": self.driver, "folder": str(self.folder), "images": len(self.files),
                "first": self.files[0].name, "last": self.files[-1].name}


class VideoFileCamera:
    """Frames of a recorded video file, in order (``seek`` for a resumed run)."""

    driver = "video"

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise ValueError(f"camera.source: {self.path} is not a video file")
        with quiet_opencv():
            self._cap = cv2.VideoCapture(str(self.path))
        if not self._cap.isOpened():
            raise ValueError(f"camera.source: {self.path} cannot be read as a video")
        self.frame_count = int(self._cap.get(cv2.CAP_PROP_FRAME_COUNT))
        self.position = 0

    def seek(self, frame_index: int) -> None:
        if frame_index != self.position:
            self._cap.set(cv2.CAP_PROP_POS_FRAMES, float(frame_index))
            self.position = int(frame_index)

    def capture(self, n_frames: int) -> list[np.ndarray]:
        start = self.position
        frames = _read_frames(self._cap, n_frames, lambda i: (
            f"video {self.path}: ended after {start + i} frames, the plan asks for more"))
        self.position += len(frames)
        return frames

    def close(self) -> None:
        self._cap.release()

    def describe(self) -> dict[str, Any]:
        fourcc = int(self._cap.get(cv2.CAP_PROP_FOURCC))
        return {
            "driver": self.driver,
            "path": str(self.path),
            "frames": self.frame_count,
            "fps": float(self._cap.get(cv2.CAP_PROP_FPS)),
            "image_size": [int(self._cap.get(cv2.CAP_PROP_FRAME_WIDTH)),
                           int(self._cap.get(cv2.CAP_PROP_FRAME_HEIGHT))],
            "codec": "".join(chr((fourcc >> (8 * i)) & 0xFF) for i in range(4)).strip("\x00") or None,
        }


def frames_before(steps: Sequence[Any], step: Any) -> int:
    """Frames the plan takes before ``step`` (``Step`` objects with ``key`` and ``frames``):
    where a recorded source must :meth:`seek` to when a resumed run starts at ``step``."""
    total = 0
    for s in steps:
        if s.key == step.key:
            return total
        total += int(s.frames)
    raise ValueError(f"step {step.key} is not in the plan")


def make_frame_source(
    camera_section: Mapping[str, Any], base_dir: str | os.PathLike[str] = "."
) -> FrameSource:
    """The frame source a protocol's ``camera`` section declares.

    ``opencv``: ``source`` index/path/URL (default 0) with ``image_size``, ``exposure``,
    ``autofocus``; ``folder``/``video``: ``source`` relative to ``base_dir`` (the protocol's
    folder). ``synthetic`` frames are rendered by the experiment from the device's reported
    positions, so there is no source to make here.

    Raises
    ------
    ValueError
        Bad input (exit 2): a missing or unusable ``source``, or ``driver: synthetic``.
    DeviceFault
        A live camera that does not open (exit 1).
    """
    section = dict(camera_section)
    driver = section.get("driver", "synthetic")
    source = section.get("source")
    if driver == "opencv":
        if isinstance(source, str) and not source.strip().isdigit() and "://" not in source:
            path = Path(base_dir) / source  # a relative file is the protocol folder's
            if not Path(source).is_absolute() and path.exists():
                source = str(path)
        return OpenCVCamera(
            source,
            image_size=section.get("image_size"),
            exposure=section.get("exposure"),
            autofocus=bool(section.get("autofocus", False)),
        )
    if driver in ("folder", "video"):
        if source is None or str(source).strip() == "":
            what = "folder of images" if driver == "folder" else "video file"
            raise ValueError(f"camera.source: required for driver {driver!r} (a {what})")
        path = Path(base_dir) / Path(str(source)).expanduser()  # an absolute path stays
        return FolderCamera(path) if driver == "folder" else VideoFileCamera(path)
    if driver == "synthetic":
        raise ValueError("camera.driver synthetic: frames are rendered by the experiment, not captured")
    from seeprobe.conventions.plugins import get_driver

    try:  # a plugin's camera (entry point seeprobe.devices)
        plugin = get_driver("camera", driver)
    except LookupError as exc:
        raise ValueError(f"camera.driver: {exc}") from None
    return plugin.create(section, base_dir)


def _read_frames(cap: Any, n_frames: int, why: Callable[[int], str]) -> list[np.ndarray]:
    """``n_frames`` frames from an OpenCV capture; ``DeviceFault(why(i))`` when frame ``i``
    does not come."""
    frames = []
    for i in range(int(n_frames)):
        ok, frame = cap.read()
        if not ok or frame is None:
            raise DeviceFault(why(i))
        frames.append(frame)
    return frames
