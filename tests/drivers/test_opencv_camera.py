"""The hardware backend's camera: a real cv2.VideoCapture on a recorded video file."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from pwb.backends import open_backend
from pwb.conformance import check_backend
from pwb.errors import BackendError


@pytest.fixture
def video(tmp_path):
    path = tmp_path / "under.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (320, 240), False)
    assert w.isOpened()
    for i in range(12):
        img = np.zeros((240, 320), np.uint8)
        cv2.circle(img, (40 + 20 * i, 120), 15, 200, -1)
        w.write(img)
    w.release()
    return path


def test_video_file_plays_through_the_cv_backend(video):
    with open_backend(f"cv:under={video}") as b:
        assert b.lights is None
        frames = []
        while True:
            try:
                frames.append(b.cameras["under"].read()[0])
            except StopIteration:
                break
    assert len(frames) == 12
    assert frames[0].image.dtype == np.float32 and frames[0].image.shape == (240, 320)
    assert np.all(np.diff([f.timestamp for f in frames]) > 0)
    # the disc moves 20 px a frame
    cols = [np.mean(np.nonzero(f.image[120] > 0.4)[0]) for f in frames[:3]]
    assert 15 <= cols[1] - cols[0] <= 25
    assert check_backend(f"cv:under={video}", n_frames=4, seed_kwarg=False).ok


def test_missing_camera_and_bad_url_say_what_to_do():
    with pytest.raises(BackendError, match="/dev/video"):
        open_backend("cv:under=7")
    with pytest.raises(BackendError, match="cv:under=0"):
        open_backend("cv:side=1")
    with pytest.raises(BackendError, match="cv:under=0,side=1"):
        open_backend("cv:under")


# --- sources say what they are (issue 11) -------------------------------------------------

def _write_video(path, size, n=6, colour=False, fps=30.0):
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, size, colour)
    assert w.isOpened()
    for i in range(n):
        img = np.zeros((size[1], size[0], 3) if colour else (size[1], size[0]), np.uint8)
        cv2.circle(img, (size[0] // 4 + 10 * i, size[1] // 2), size[0] // 20,
                   (0, 0, 220) if colour else 200, -1)
        w.write(img)
    w.release()
    return path


def test_model_is_scaled_to_the_frames_where_exact(tmp_path, rig):
    """A 640x480 video on a 320x240 rig: the model is scaled (not the rig's 320x240)."""
    video = _write_video(tmp_path / "big.avi", (640, 480))
    nominal = rig.under_camera.model()
    with open_backend(f"cv:under={video}") as b:
        cam, m = b.cameras["under"], b.nominal_models["under"]
        assert (cam.width, cam.height) == (640, 480) == (m.width, m.height)
        assert m.K[0, 0] == pytest.approx(2 * nominal.K[0, 0])
        assert m.K[0, 2] == pytest.approx((nominal.K[0, 2] + 0.5) * 2 - 0.5)
        assert b.cameras["under"].read()[0].image.shape == (480, 640)


def test_model_of_another_aspect_is_refused_naming_both_sizes(tmp_path):
    video = _write_video(tmp_path / "wide.avi", (640, 360))
    with pytest.raises(BackendError, match=r"640x360.*320x240"):
        open_backend(f"cv:under={video}")
    # bare: no rig, no model to check
    with open_backend(f"cv:under={video},rig=none") as b:
        assert b.nominal_models == {} and b.cameras["under"].width == 640


def test_colour_video_is_converted_to_grey(tmp_path):
    from drivers.opencv_camera import OpenCVCamera

    cam = OpenCVCamera(str(_write_video(tmp_path / "c.avi", (320, 240), colour=True)), "under")
    assert cam.format.channels == 3 and cam.format.bit_depth == 8
    f, _ = cam.read()
    assert f.image.ndim == 2 and f.image.dtype == np.float32
    assert 0.1 < f.image.max() < 0.5  # pure red (BGR 0,0,220) -> grey 0.299 * 220 / 255
    cam.close()


def test_folder_of_photographs_is_a_source(tmp_path):
    """16-bit PNGs and an 8-bit one of another size: the odd one is skipped, noted."""

    for i in range(4):
        img = np.full((240, 320), 1000 * (i + 1), np.uint16)
        cv2.imwrite(str(tmp_path / f"shot{i:02d}.png"), img)
    cv2.imwrite(str(tmp_path / "stray.png"), np.zeros((100, 100), np.uint8))
    (tmp_path / "notes.txt").write_text("not an image")
    with open_backend(f"cv:under={tmp_path}") as b:
        cam = b.cameras["under"]
        assert cam.format.bit_depth == 16 and cam.kind == "images"
        assert any("stray.png" in s for s in cam.skipped)
        frames = []
        while True:
            try:
                frames.append(cam.read())
            except StopIteration:
                break
    assert len(frames) == 4
    assert frames[2][0].image[0, 0] == pytest.approx(3000 / 65535, rel=1e-6)
    assert frames[1][1]["path"].endswith("shot01.png")
    assert np.all(np.diff([f.timestamp for f, _ in frames]) > 0)
    # a glob works too, and an empty one says what to give
    with open_backend(f"cv:under={tmp_path}/shot0[01].png") as b:
        assert b.cameras["under"].read()[0].index == 0
    with pytest.raises(BackendError, match="no photographs"):
        open_backend(f"cv:under={tmp_path}/none*.png")


def test_camera_settings_are_read_back(tmp_path):
    """Controls on a real cv2.VideoCapture. There is no camera device here: on a file
    OpenCV refuses the set calls, and the read-back says so (on a V4L2 device the same
    code sets and reads exposure, gain, frame rate and size)."""
    from drivers.hardware import parse_hardware_url
    from drivers.opencv_camera import CameraControls, OpenCVCamera

    spec = parse_hardware_url("under=0,under.fps=60,under.exposure=-6,under.gain=2")
    assert spec["under.fps"] == "60"
    with pytest.raises(BackendError, match="CAM.fps"):
        parse_hardware_url("under=0,under.shutter=3")
    video = str(_write_video(tmp_path / "v.avi", (320, 240)))
    cam = OpenCVCamera(video, "under", CameraControls(fps=60.0, exposure=-6.0, gain=2.0),
                       live=True, reconnect_tries=0)
    assert set(cam.controls) == {"fps", "exposure", "gain"}
    assert not cam.controls["exposure"].supported  # a file has no exposure control
    assert cam.controls["fps"].read == pytest.approx(30.0)  # the file's own rate
    cam.close()


def test_a_live_source_that_drops_out_reconnects(tmp_path):
    """A video file played as a live stream (no camera device here): at its end the read
    fails as an unplugged camera's does; the driver reopens it and frames go on."""
    from drivers.opencv_camera import OpenCVCamera

    video = str(_write_video(tmp_path / "v.avi", (320, 240), n=3))
    cam = OpenCVCamera(video, "under", live=True, reconnect_tries=2, reconnect_wait_s=0.01)
    frames = [cam.read()[0] for _ in range(7)]
    assert cam.reconnects == 2
    assert [f.index for f in frames] == list(range(7))
    assert np.all(np.diff([f.timestamp for f in frames]) > 0)
    assert cam.timestamp_source == "host"
    cam.close()
    gone = OpenCVCamera(video, "under", live=True, reconnect_tries=1, reconnect_wait_s=0.01)
    for _ in range(3):
        gone.read()
    (tmp_path / "v.avi").unlink()  # the camera is gone for good
    with pytest.raises(BackendError, match="did not come back"):
        gone.read()
    gone.close()
