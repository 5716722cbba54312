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
