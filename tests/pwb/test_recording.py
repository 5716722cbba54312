"""Tests of pwb.recording: round trips through PNG (8/16-bit) and EXR, atomic writes, JSON."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from pwb.errors import FrameError
from pwb.recording import META, RecordingWriter, quantize, read_image_file, to_jsonable, write_png
from pwb.types import CameraModel, Frame, LightState

H, W = 48, 64


def make_model(name: str, width: int = W, height: int = H) -> CameraModel:
    K = np.array([[50.0, 0, (width - 1) / 2], [0, 50.0, (height - 1) / 2], [0, 0, 1]])
    return CameraModel(K, np.zeros(5), np.eye(4), width, height, name)


def synthetic_image(seed: int, height: int = H, width: int = W) -> np.ndarray:
    """A gradient with a few bright and dark rectangles, float32 in [0, 1]."""
    rng = np.random.default_rng(seed)
    rows, cols = np.mgrid[0:height, 0:width]
    img = (0.2 + 0.6 * cols / (width - 1) + 0.1 * rows / (height - 1)).astype(np.float32)
    for _ in range(3):
        r0, c0 = rng.integers(0, height - 8), rng.integers(0, width - 8)
        img[r0:r0 + 8, c0:c0 + 10] = rng.uniform(0, 1)
    img[0, 0], img[-1, -1] = 0.0, 1.0
    # values between quantisation steps exercise the rounding
    img += rng.uniform(-1e-3, 1e-3, img.shape).astype(np.float32)
    return np.clip(img, 0, 1)


@pytest.fixture
def models() -> dict[str, CameraModel]:
    return {"under": make_model("under")}


@pytest.mark.parametrize("bit_depth, tol", [(8, 0.5 / 255), (16, 0.5 / 65535)])
def test_round_trip_png_and_exr(tmp_path: Path, models, bit_depth: int, tol: float) -> None:
    images = [synthetic_image(k) for k in range(3)]
    with RecordingWriter(tmp_path / "rec", models, bit_depth=bit_depth, exr=True,
                         source="test:", rig="scenes/rigs/reference.toml") as rec:
        for k, img in enumerate(images):
            rec.write(Frame(img, 100 + k, 0.5 + k / 30, "under"), {})
    cam_dir = tmp_path / "rec" / "under"
    for k, img in enumerate(images):
        png = read_image_file(cam_dir / f"{k:06d}.png")
        assert png.dtype == np.float32 and png.shape == (H, W)
        assert np.max(np.abs(png - img)) <= tol + 1e-7  # float32 division rounding
        exr = read_image_file(cam_dir / f"{k:06d}.exr")
        assert exr.dtype == np.float32
        np.testing.assert_array_equal(exr, img)

    meta = json.loads((tmp_path / "rec" / META).read_text())
    assert meta["format"] == "pwb-recording" and meta["version"] == 1
    assert meta["bit_depth"] == bit_depth and meta["source"] == "test:"
    assert meta["rig"] == "scenes/rigs/reference.toml"
    assert CameraModel.from_dict(meta["cameras"]["under"]).width == W
    lines = [json.loads(x) for x in (cam_dir / "frames.jsonl").read_text().splitlines()]
    assert [x["index"] for x in lines] == [0, 1, 2]
    assert [x["source_index"] for x in lines] == [100, 101, 102]
    assert [x["file"] for x in lines] == ["000000.png", "000001.png", "000002.png"]
    assert lines[1]["timestamp"] == pytest.approx(0.5 + 1 / 30)


def test_png_quantisation_is_rounding(tmp_path: Path) -> None:
    img = np.array([[0.0, 0.4 / 255, 0.6 / 255, 1.0]], np.float32)
    assert quantize(img, 8).tolist() == [[0, 0, 1, 255]]
    write_png(tmp_path / "q.png", img, 16)
    assert np.allclose(read_image_file(tmp_path / "q.png"), np.rint(img * 65535) / 65535)


def test_no_tmp_files_and_truth_written(tmp_path: Path, models) -> None:
    out = tmp_path / "rec"
    with RecordingWriter(out, models) as rec:
        rec.write(Frame(synthetic_image(0), 0, 0.0, "under"), {"lights": LightState((2,))})
        rec.write(Frame(synthetic_image(1), 1, 0.1, "under"), {})
    assert not list(out.rglob("*.tmp"))
    truth = json.loads((out / "truth" / "under_000000.json").read_text())
    assert truth == {"lights": {"ceiling": [2], "under": False, "side": False}}
    assert not (out / "truth" / "under_000001.json").exists()  # empty info: no file


def test_existing_recording_refused_without_overwrite(tmp_path: Path, models) -> None:
    out = tmp_path / "rec"
    with RecordingWriter(out, models) as rec:
        for k in range(3):
            rec.write(Frame(synthetic_image(k), k, float(k), "under"), {})
    with pytest.raises(FileExistsError, match="overwrite=True"):
        RecordingWriter(out, models)
    with RecordingWriter(out, models, overwrite=True) as rec:
        rec.write(Frame(synthetic_image(9), 0, 0.0, "under"), {})
    assert len((out / "under" / "frames.jsonl").read_text().splitlines()) == 1
    assert not (out / "under" / "000002.png").exists()  # old frames are gone


def test_folder_with_other_camera_dir_refused(tmp_path: Path, models) -> None:
    (tmp_path / "under").mkdir()
    with pytest.raises(FileExistsError, match="not a pwb recording"):
        RecordingWriter(tmp_path, models)


def test_write_checks_frames(tmp_path: Path, models) -> None:
    with RecordingWriter(tmp_path / "rec", models) as rec:
        with pytest.raises(FrameError, match="'side'"):
            rec.write(Frame(synthetic_image(0), 0, 0.0, "side"), {})
        with pytest.raises(FrameError, match="shape"):
            rec.write(Frame(np.zeros((H, W + 1), np.float32), 0, 0.0, "under"), {})
        rec.write(Frame(synthetic_image(0), 0, 1.0, "under"), {})
        with pytest.raises(FrameError, match="increase"):
            rec.write(Frame(synthetic_image(1), 1, 1.0, "under"), {})
        assert rec.counts == {"under": 1}
    with pytest.raises(ValueError, match="8 or 16"):
        RecordingWriter(tmp_path / "other", models, bit_depth=12)


@dataclass(frozen=True)
class _Inner:
    where: np.ndarray
    label: str


def test_to_jsonable_nested() -> None:
    data = {
        "pts": np.arange(6, dtype=np.float32).reshape(3, 2),
        "n": np.int64(3),
        "ok": np.bool_(True),
        "pair": (np.float64(0.5), 2),
        "inner": _Inner(np.array([1, 2]), "x"),
        "nested": {np.int32(4): [np.uint8(7), {"deep": np.zeros(2)}]},
        "path": Path("a/b"),
        "tags": {"b", "a"},
    }
    out = to_jsonable(data)
    assert json.loads(json.dumps(out)) == {
        "pts": [[0.0, 1.0], [2.0, 3.0], [4.0, 5.0]],
        "n": 3, "ok": True, "pair": [0.5, 2],
        "inner": {"where": [1, 2], "label": "x"},
        "nested": {"4": [7, {"deep": [0.0, 0.0]}]},
        "path": "a/b", "tags": ["a", "b"],
    }
    assert type(out["n"]) is int and type(out["ok"]) is bool
    with pytest.raises(TypeError, match=r"value\['bad'\]"):
        to_jsonable({"bad": object()})


@pytest.mark.parametrize("content", [b"not a png at all", b""])
def test_corrupt_png_raises_frame_error_naming_file(tmp_path: Path, content: bytes) -> None:
    bad = tmp_path / "000003.png"
    bad.write_bytes(content)
    with pytest.raises(FrameError, match="000003.png"):
        read_image_file(bad)


def test_truncated_png_and_bad_exr(tmp_path: Path) -> None:
    write_png(tmp_path / "ok.png", synthetic_image(0))
    data = (tmp_path / "ok.png").read_bytes()
    (tmp_path / "cut.png").write_bytes(data[: len(data) // 2])
    with pytest.raises(FrameError, match="cut.png"):
        read_image_file(tmp_path / "cut.png")
    (tmp_path / "bad.exr").write_bytes(b"nope")
    with pytest.raises(FrameError, match="bad.exr"):
        read_image_file(tmp_path / "bad.exr")
    with pytest.raises(FrameError, match="missing.png"):
        read_image_file(tmp_path / "missing.png")
