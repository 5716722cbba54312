"""Tests of the replay backend: a synthetic recording read back through the real entry point
and the real ``cv2.VideoCapture``; and the conformance checker on it and on a broken double."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pwb.backends import Backend, open_backend
from pwb.conformance import assert_conformant, check_backend
from pwb.errors import BackendError, FrameError
from pwb.recording import RecordingWriter
from pwb.types import CameraModel, Frame

H, W = 48, 64
N = 10
DT = 1 / 30
T0 = 12.0


def make_model(name: str) -> CameraModel:
    K = np.array([[50.0, 0, (W - 1) / 2], [0, 50.0, (H - 1) / 2], [0, 0, 1]])
    return CameraModel(K, np.zeros(5), np.eye(4), W, H, name)


def synthetic_image(seed: int) -> np.ndarray:
    """A gradient plus a few rectangles, float32 in [0, 1]."""
    rng = np.random.default_rng(seed)
    rows, cols = np.mgrid[0:H, 0:W]
    img = (0.1 + 0.7 * cols / (W - 1) + 0.2 * rows / (H - 1)).astype(np.float32)
    for _ in range(3):
        r0, c0 = rng.integers(0, H - 8), rng.integers(0, W - 8)
        img[r0:r0 + 8, c0:c0 + 10] = rng.uniform(0, 1)
    return np.clip(img, 0, 1)


def write_recording(out: Path, bit_depth: int = 8) -> dict[str, list[np.ndarray]]:
    """Two cameras, N frames each, truth on the under camera; returns the images written."""
    models = {"under": make_model("under"), "side": make_model("side")}
    images = {name: [synthetic_image(100 * c + k) for k in range(N)]
              for c, name in enumerate(models)}
    with RecordingWriter(out, models, bit_depth=bit_depth, exr=False, source="test:") as rec:
        for k in range(N):
            for name in models:
                info = {"k": k, "pts": np.array([k, 2 * k])} if name == "under" else {}
                rec.write(Frame(images[name][k], k, T0 + k * DT, name), info)
    return images


@pytest.fixture
def recording(tmp_path: Path) -> tuple[Path, dict[str, list[np.ndarray]]]:
    out = tmp_path / "run1"
    return out, write_recording(out)


@pytest.mark.parametrize("bit_depth", [8, 16])
def test_reads_back_what_was_written(tmp_path: Path, bit_depth: int) -> None:
    out = tmp_path / "rec"
    images = write_recording(out, bit_depth)
    tol = 0.5 / (2**bit_depth - 1) + 1e-7
    with open_backend("replay:" + str(out)) as backend:
        assert isinstance(backend, Backend)
        assert backend.lights is None
        assert set(backend.cameras) == {"under", "side"}
        assert backend.nominal_models["side"].width == W
        for name, cam in backend.cameras.items():
            assert (cam.width, cam.height) == (W, H)
            for k in range(N):
                frame, info = cam.read()
                assert frame.image.dtype == np.float32 and frame.image.shape == (H, W)
                assert np.max(np.abs(frame.image - images[name][k])) <= tol
                assert (frame.index, frame.camera) == (k, name)
                assert frame.timestamp == pytest.approx(T0 + k * DT)
                if name == "under":
                    assert info == {"k": k, "pts": [k, 2 * k]}
                else:
                    assert info == {}
            with pytest.raises(StopIteration):
                cam.read()


def test_sixteen_bit_is_not_rescaled(tmp_path: Path) -> None:
    # 1/65535 steps that an 8-bit path would flatten must survive VideoCapture
    out = tmp_path / "rec"
    models = {"under": make_model("under")}
    ramp = (np.arange(H * W, dtype=np.float32).reshape(H, W) / 65535).astype(np.float32)
    with RecordingWriter(out, models, bit_depth=16, exr=False) as rec:
        rec.write(Frame(ramp, 0, 0.0, "under"), {})
    with open_backend(f"replay:{out}") as backend:
        frame, _ = backend.cameras["under"].read()
    np.testing.assert_array_equal(np.rint(frame.image * 65535), np.arange(H * W).reshape(H, W))


def test_loop_keeps_index_and_time_increasing(recording) -> None:
    out, images = recording
    with open_backend(f"replay:{out}", loop=True) as backend:
        cam = backend.cameras["side"]
        frames = [cam.read()[0] for _ in range(2 * N + 3)]
    assert [f.index for f in frames] == list(range(2 * N + 3))
    ts = np.array([f.timestamp for f in frames])
    assert np.all(np.diff(ts) > 0)
    np.testing.assert_allclose(np.diff(ts), DT, rtol=1e-6)  # the lap adds one frame period
    np.testing.assert_array_equal(frames[N].image, frames[0].image)


def test_corrupt_middle_frame_raises_and_replay_continues(recording) -> None:
    out, images = recording
    (out / "under" / "000004.png").write_bytes(b"garbage, not a PNG")
    data = (out / "under" / "000001.png").read_bytes()
    (out / "under" / "000007.png").write_bytes(data[: len(data) // 2])  # truncated PNG
    with open_backend(f"replay:{out}") as backend:
        cam = backend.cameras["under"]
        got = []
        for k in range(N):
            if k in (4, 7):
                with pytest.raises(FrameError, match=rf"{k:06d}\.png.*index {k}"):
                    cam.read()
                continue
            frame, _ = cam.read()
            got.append(frame.index)
            assert np.max(np.abs(frame.image - images["under"][k])) <= 0.5 / 255 + 1e-7
        assert got == [0, 1, 2, 3, 5, 6, 8, 9]
        with pytest.raises(StopIteration):
            cam.read()


def test_corrupt_first_frame(recording) -> None:
    out, _ = recording
    (out / "side" / "000000.png").write_bytes(b"xx")
    with open_backend(f"replay:{out}") as backend:
        cam = backend.cameras["side"]
        with pytest.raises(FrameError, match="000000.png"):
            cam.read()
        assert cam.read()[0].index == 1


def test_missing_folder(tmp_path: Path) -> None:
    with pytest.raises(BackendError, match="does not exist"):
        open_backend(f"replay:{tmp_path / 'nope'}")


def test_not_a_recording(tmp_path: Path) -> None:
    with pytest.raises(BackendError, match=r"not a pwb recording.*pwb render SCENARIO --out"):
        open_backend(f"replay:{tmp_path}")


def test_wrong_format_and_version(recording) -> None:
    out, _ = recording
    meta = json.loads((out / "meta.json").read_text())
    (out / "meta.json").write_text(json.dumps({**meta, "version": 99}))
    with pytest.raises(BackendError, match="version: is recording version 99"):
        open_backend(f"replay:{out}")
    (out / "meta.json").write_text(json.dumps({**meta, "format": "something-else"}))
    with pytest.raises(BackendError, match="something-else"):
        open_backend(f"replay:{out}")


def _cam(meta, **change):
    meta["cameras"]["under"].update(change)
    return meta


# (id, change to meta.json, field named, problem): checked by pwb.schema.RECORDING
META_CASES = [
    ("nan-K", lambda m: _cam(m, K=[[float("nan"), 0, 1], [0, 50, 1], [0, 0, 1]]),
     "cameras.under.K", "finite"),
    ("K-shape", lambda m: _cam(m, K=[[50, 0], [0, 50]]), "cameras.under.K", "3 rows of 3"),
    ("zero-focal", lambda m: _cam(m, K=[[0, 0, 1], [0, 50, 1], [0, 0, 1]]),
     "cameras.under.K", "focal lengths"),
    ("T-not-rigid", lambda m: _cam(m, T_world_cam=[[1, 0, 0, 0]] * 4),
     "cameras.under.T_world_cam", "last row"),
    ("dist-length", lambda m: _cam(m, dist=[0, 0, 0]), "cameras.under.dist",
     "4 or 5 or 8 or 12 or 14"),
    ("bool-width", lambda m: _cam(m, width=True), "cameras.under.width", "integer"),
    ("unknown-camera-key", lambda m: _cam(m, widht=64), "cameras.under.widht",
     "did you mean `cameras.under.width`"),
    ("missing-height", lambda m: (m["cameras"]["under"].pop("height"), m)[1],
     "cameras.under.height", "is missing"),
    ("bit-depth-12", lambda m: {**m, "bit_depth": 12}, "bit_depth", "8 or 16"),
    ("no-cameras", lambda m: {**m, "cameras": {}}, "cameras", "non-empty"),
    ("rig-number", lambda m: {**m, "rig": 5}, "rig", "string"),
    ("unknown-key", lambda m: {**m, "sourse": "x"}, "sourse", "did you mean `source`"),
    ("not-an-object", lambda m: [m], "<root>", "JSON object"),
    ("camera-folder-name", lambda m: {**m, "cameras": {"../x": m["cameras"]["under"]}},
     "cameras", "folder name"),
]


@pytest.mark.parametrize("change,field,problem", [c[1:] for c in META_CASES],
                         ids=[c[0] for c in META_CASES])
def test_damaged_meta_names_file_field_and_fix(recording, change, field, problem) -> None:
    out, _ = recording
    meta = json.loads((out / "meta.json").read_text())
    (out / "meta.json").write_text(json.dumps(change(meta)))
    with pytest.raises(BackendError) as e:
        open_backend(f"replay:{out}")
    msg = str(e.value)
    assert str(out / "meta.json") in msg and f": {field}: " in msg and problem in msg, msg
    assert "Fix:" in msg


def test_meta_json_that_is_not_json(recording) -> None:
    out, _ = recording
    (out / "meta.json").write_bytes(b'{"format": "pwb-rec\xff')
    with pytest.raises(BackendError, match="meta.json: <encoding>: is not UTF-8"):
        open_backend(f"replay:{out}")
    (out / "meta.json").write_text('{"format": ')
    with pytest.raises(BackendError, match="meta.json: <syntax>: is not valid JSON.*Fix: re-rec"):
        open_backend(f"replay:{out}")


def test_a_damaged_frame_line_names_the_line_and_field(recording) -> None:
    out, _ = recording
    jsonl = out / "under" / "frames.jsonl"
    lines = jsonl.read_text().splitlines()
    bad = json.loads(lines[3])
    bad["timestamp"] = "soon"
    lines[3] = json.dumps(bad)
    jsonl.write_text("\n".join(lines) + "\n")
    with pytest.raises(BackendError, match=r"frames.jsonl:4: timestamp: must be a number"):
        open_backend(f"replay:{out}")


def test_empty_camera_folder(recording) -> None:
    out, _ = recording
    for f in (out / "side").iterdir():
        f.unlink()
    with pytest.raises(BackendError, match="'side'"):
        open_backend(f"replay:{out}")


def test_crash_truncated_last_line_is_skipped(recording) -> None:
    out, _ = recording
    jsonl = out / "under" / "frames.jsonl"
    jsonl.write_text(jsonl.read_text() + '{"index": 10, "times')
    with open_backend(f"replay:{out}") as backend:
        assert backend.cameras["under"].n_frames == N


def test_unknown_option(recording) -> None:
    out, _ = recording
    with pytest.raises(BackendError, match="loop="):
        open_backend(f"replay:{out}", speed=2)


def test_replay_is_conformant(recording) -> None:
    out, _ = recording
    report = assert_conformant(f"replay:{out}", n_frames=N, seed_kwarg=False)
    assert report.frames_read == {"under": N, "side": N}


def test_conformance_with_realtime_loop(recording) -> None:
    out, _ = recording
    assert check_backend(lambda **kw: open_backend(f"replay:{out}", loop=True, realtime=True,
                                                   **kw), n_frames=3).ok


class _BackwardsCamera:
    """Test double, defined only for this test: a camera whose timestamps go backwards."""

    name, width, height = "under", W, H

    def __init__(self) -> None:
        self.k = 0

    def read(self):
        self.k += 1
        return Frame(np.zeros((H, W), np.float32), self.k, 100.0 - self.k, self.name), {}

    def close(self) -> None:
        pass


def test_conformance_catches_decreasing_timestamps() -> None:
    def open_fn(**kw):
        return Backend({"under": _BackwardsCamera()}, None, {"under": make_model("under")})

    report = check_backend(open_fn, n_frames=3)
    assert not report.ok
    assert len(report.problems) == 1 and "timestamp" in report.problems[0]
    with pytest.raises(AssertionError, match="strictly increase"):
        assert_conformant(open_fn, n_frames=3)
