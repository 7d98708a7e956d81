"""Camera sources: the capture path on a video written by cv2.VideoWriter, image folders
replayed in plan order, the read-back of resolution/exposure/autofocus."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest

from seeprobe.devices.base import DeviceFault, FrameSource, MeasurementFailed
from seeprobe.devices.cameras import (
    FolderCamera,
    OpenCVCamera,
    VideoFileCamera,
    frames_before,
    make_frame_source,
    natural_key,
)

LEVELS = [10 + 20 * i for i in range(12)]  # frame i is a flat image of grey level LEVELS[i]


@pytest.fixture
def video(tmp_path: Path) -> Path:
    path = tmp_path / "capture.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (64, 48))
    assert writer.isOpened()
    for level in LEVELS:
        frame = np.full((48, 64, 3), level, np.uint8)
        cv2.putText(frame, str(level), (2, 30), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1)
        writer.write(frame)
    writer.release()
    return path


def level_of(frame: np.ndarray) -> int:
    return int(np.median(frame))


def test_video_file_camera_reads_frames_in_order_and_seeks(video):
    cam = VideoFileCamera(video)
    assert isinstance(cam, FrameSource)
    assert [level_of(f) for f in cam.capture(3)] == pytest.approx(LEVELS[:3], abs=3)
    assert [level_of(f) for f in cam.capture(2)] == pytest.approx(LEVELS[3:5], abs=3)
    cam.seek(9)
    assert [level_of(f) for f in cam.capture(3)] == pytest.approx(LEVELS[9:], abs=3)
    d = cam.describe()
    assert d["frames"] == 12 and d["image_size"] == [64, 48] and d["codec"] == "MJPG"
    with pytest.raises(DeviceFault, match="ended after 12 frames"):
        cam.capture(1)
    cam.close()


def test_opencv_camera_capture_path_on_a_video_file(video):
    cam = OpenCVCamera(str(video), image_size=(1920, 1080))
    frames = cam.capture(4)
    assert [f.shape for f in frames] == [(48, 64, 3)] * 4
    assert [level_of(f) for f in frames] == pytest.approx(LEVELS[:4], abs=3)
    d = cam.describe()
    assert d["read_back"]["image_size"] == [64, 48] and d["flush_frames"] == 0
    assert any("requested 1920x1080, the camera delivers 64x48" in w for w in d["warnings"])
    assert d["frames_captured"] == 4
    cam.capture(8)
    with pytest.raises(DeviceFault, match="no frame"):
        cam.capture(1)


def test_a_camera_that_does_not_open_is_a_device_fault(tmp_path):
    with pytest.raises(DeviceFault, match="cannot be opened"):
        OpenCVCamera(str(tmp_path / "no-such-camera"))


@dataclass
class FakeCapture:
    """A V4L2-like capture: it honours resolution and exposure, refuses autofocus off."""

    honours_autofocus: bool = False
    props: dict | None = None
    grabs: int = 0
    reads: int = 0

    def __post_init__(self):
        self.props = {cv2.CAP_PROP_FRAME_WIDTH: 640.0, cv2.CAP_PROP_FRAME_HEIGHT: 480.0,
                      cv2.CAP_PROP_AUTOFOCUS: 1.0, cv2.CAP_PROP_AUTO_EXPOSURE: 3.0,
                      cv2.CAP_PROP_EXPOSURE: 156.0, cv2.CAP_PROP_BUFFERSIZE: 4.0,
                      cv2.CAP_PROP_FPS: 30.0}

    def isOpened(self):  # noqa: N802 - OpenCV's name
        return True

    def set(self, prop, value):
        if prop == cv2.CAP_PROP_AUTOFOCUS and not self.honours_autofocus:
            return False
        if prop == cv2.CAP_PROP_FRAME_WIDTH:
            value = min(value, 1280.0)
        if prop == cv2.CAP_PROP_FRAME_HEIGHT:
            value = min(value, 720.0)
        self.props[prop] = value
        return True

    def get(self, prop):
        return self.props.get(prop, -1.0)

    def grab(self):
        self.grabs += 1
        return True

    def read(self):
        self.reads += 1
        w, h = int(self.props[cv2.CAP_PROP_FRAME_WIDTH]), int(self.props[cv2.CAP_PROP_FRAME_HEIGHT])
        return True, np.full((h, w, 3), self.grabs + self.reads, np.uint8)

    def release(self):
        pass

    backend: str = "V4L2"

    def getBackendName(self):  # noqa: N802
        return self.backend


def test_settings_are_applied_and_read_back_into_provenance():
    fake = FakeCapture(honours_autofocus=True)
    cam = OpenCVCamera(0, image_size=(1280, 720), exposure=50.0, autofocus=False,
                       capture_factory=lambda *a: fake)
    d = cam.describe()
    assert d["read_back"]["image_size"] == [1280, 720]
    assert d["read_back"]["autofocus"] == 0.0
    assert d["read_back"]["auto_exposure"] == 1.0 and d["read_back"]["exposure"] == 50.0
    assert d["warnings"] == [] and d["backend"] == "V4L2"
    dshow = FakeCapture(honours_autofocus=True, backend="DSHOW")
    OpenCVCamera(0, exposure=-6.0, capture_factory=lambda *a: dshow)
    assert dshow.props[cv2.CAP_PROP_AUTO_EXPOSURE] == 0.25


def test_a_camera_refusing_autofocus_off_or_a_size_says_so():
    fake = FakeCapture(honours_autofocus=False)
    cam = OpenCVCamera(0, image_size=(1920, 1080), capture_factory=lambda *a: fake)
    warnings = cam.describe()["warnings"]
    assert any("autofocus could not be confirmed off (read back 1)" in w for w in warnings)
    assert any("delivers 1280x720" in w for w in warnings)


def test_live_capture_drops_buffered_frames_before_each_sample():
    fake = FakeCapture()
    cam = OpenCVCamera(0, capture_factory=lambda *a: fake)
    assert cam.flush_frames == 4  # the backend's buffer
    cam.capture(2)
    assert (fake.grabs, fake.reads) == (4, 2)
    cam.capture(1)
    assert (fake.grabs, fake.reads) == (8, 3)


def write_images(folder: Path, names: list[str]) -> None:
    folder.mkdir()
    for i, name in enumerate(names):
        cv2.imwrite(str(folder / name), np.full((8, 8), 10 * (i + 1), np.uint8))


def test_folder_camera_replays_in_natural_order_and_seeks(tmp_path):
    folder = tmp_path / "recorded"
    names = ["img1.png", "img2.png", "img10.png", "img11.png"]  # written in natural order
    write_images(folder, names)
    (folder / "notes.txt").write_text("not an image")
    cam = FolderCamera(folder)
    assert [p.name for p in cam.files] == names
    assert [int(f.mean()) for f in cam.capture(2)] == [10, 20]
    assert [p.name for p in cam.last_files] == ["img1.png", "img2.png"]
    cam.seek(3)
    assert [int(f.mean()) for f in cam.capture(1)] == [40]
    with pytest.raises(DeviceFault, match="4 images, the plan asks for image 5"):
        cam.capture(1)
    assert cam.describe()["images"] == 4


def test_folder_camera_unreadable_image_fails_the_sample_only(tmp_path):
    folder = tmp_path / "bad"
    write_images(folder, ["a1.png"])
    (folder / "a2.png").write_bytes(b"not a png")
    cam = FolderCamera(folder)
    cam.capture(1)
    with pytest.raises(MeasurementFailed, match="a2.png: cannot be read"):
        cam.capture(1)


def test_folder_camera_on_the_real_webcam_views(webcam_dir):
    cam = FolderCamera(webcam_dir)
    assert len(cam.files) == 19 and cam.files[0].name == "left01.jpg"
    (frame,) = cam.capture(1)
    assert frame.shape[:2] == (480, 640)


def test_natural_key():
    assert sorted(["b10", "b9", "a100"], key=natural_key) == ["a100", "b9", "b10"]


def test_frames_before_counts_the_plan_frames():
    @dataclass
    class S:
        key: tuple
        frames: int

    steps = [S(("a", 1, "s"), 3), S(("a", 2, "s"), 3), S(("b", 1, "s"), 5)]
    assert [frames_before(steps, s) for s in steps] == [0, 3, 6]


def test_make_frame_source(tmp_path, video):
    folder = tmp_path / "imgs"
    write_images(folder, ["x1.png", "x2.png"])
    assert isinstance(make_frame_source({"driver": "folder", "source": "imgs"}, tmp_path), FolderCamera)
    assert isinstance(make_frame_source({"driver": "video", "source": video.name}, video.parent),
                      VideoFileCamera)
    cam = make_frame_source({"driver": "opencv", "source": video.name, "image_size": [64, 48],
                             "autofocus": False}, video.parent)
    assert isinstance(cam, OpenCVCamera) and len(cam.capture(1)) == 1
    with pytest.raises(ValueError, match="camera.source: required"):
        make_frame_source({"driver": "folder"}, tmp_path)
    with pytest.raises(ValueError, match="is not a folder"):
        make_frame_source({"driver": "folder", "source": "nope"}, tmp_path)
    with pytest.raises(ValueError, match="synthetic"):
        make_frame_source({"driver": "synthetic"}, tmp_path)
