"""Learning from photographs of the under-lit desk (``pwb learn NAME --image``), and objects
with thin features and many-fold symmetry: a ten-pointed star with spikes 1-2 px wide.

The photographs are drawn through the calibrated camera model (anti-aliased 8x, sensor
noise; :mod:`synth_objects`), written as PNG files and read back by the command. The star
is recognised in poses drawn with seeds other than the ones it was learned from (and
than the ones the acceptance was tuned on, seed 1 in development).
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from synth_objects import calibration, disc, f_shape, frame, place, rect

from pwb.calibration.under import save_under
from pwb.errors import ConfigError, PwbError
from pwb.tracking.library import ObjectLibrary
from pwb.tracking.recognition import decide, rank, wrap
from pwb.tracking.tracker import ObjectTracker
from pwb.types import Frame

LEARN_POSES = [(0.0, 0.0, 0.0), (0.25, 0.15, 1.2), (-0.3, -0.2, 2.5)]


def star(points: int = 10, r_core: float = 0.03, r_tip: float = 0.09,
         half_base: float = 0.004) -> np.ndarray:
    """A star: a 3 cm core with ``points`` spikes 8 mm wide at the base tapering to a point
    at 9 cm; at 5 mm pixels the spikes are 1-2 px wide over most of their length."""
    pts = []
    for k in range(points):
        a, da, b = 2 * np.pi * k / points, np.pi / points, half_base / r_core
        pts += [[r_core * np.cos(a - da), r_core * np.sin(a - da)],
                [r_core * np.cos(a - b), r_core * np.sin(a - b)],
                [r_tip * np.cos(a), r_tip * np.sin(a)],
                [r_core * np.cos(a + b), r_core * np.sin(a + b)]]
    return np.array(pts)


def _photo(path, img, bits=8):
    scale = 255 if bits == 8 else 65535
    cv2.imwrite(str(path), np.round(np.clip(img, 0, 1) * scale).astype(
        np.uint8 if bits == 8 else np.uint16))
    return path


@pytest.fixture(scope="module")
def learned(tmp_path_factory):
    """A calibration folder and a library learned from photographs, through the CLI."""
    from pwb.cli import main

    root = tmp_path_factory.mktemp("learn")
    cal = calibration()
    save_under(root / "cal", cal, "reference")
    rng = np.random.default_rng(3)
    shapes = {"star": star(), "F": f_shape(), "bar": rect(0.12, 0.05), "puck": disc(0.05)}
    for name, poly in shapes.items():
        files = [_photo(root / f"{name}{i}.png", frame(cal, [place(poly, *p)], rng=rng),
                        bits=16 if i == 1 else 8) for i, p in enumerate(LEARN_POSES)]
        if name == "star":  # a photograph with two objects is skipped, with the reason
            files.append(_photo(root / "two.png", frame(cal, [place(poly, -0.4, 0.3, 0),
                                                               place(poly, 0.4, 0.3, 0)])))
        assert main(["learn", name, "--image", *map(str, files),
                     "--calibration", str(root / "cal")]) == 0
    return cal, ObjectLibrary.load(root / "cal" / "objects.json"), root


def test_star_is_learned_with_its_tenfold_symmetry(learned, capsys):
    _, lib, _ = learned
    star_model = lib.models["star"]
    assert star_model.fold == 10
    assert len(star_model.templates) == 3  # the two-object photograph was left out
    assert lib.models["bar"].fold == 2 and lib.models["puck"].fold == 0
    assert lib.models["F"].fold == 1


def test_star_is_recognised_in_unseen_poses_with_its_angle(learned):
    cal, lib, _ = learned
    probe = ObjectTracker(cal, lib)
    rng = np.random.default_rng(11)
    names, errs = [], []
    for _ in range(24):
        x, y, yaw = rng.uniform(-0.55, 0.55), rng.uniform(-0.35, 0.35), rng.uniform(0, 7)
        _, shapes = probe.shapes(frame(cal, [place(star(), x, y, yaw)], rng=rng))
        m = decide(rank(shapes[0], lib))
        names.append(m.name)
        if m.name == "star":
            errs.append(abs(np.degrees(wrap(m.angle - yaw, 2 * np.pi / 10))))
    assert names.count("star") >= 22, names  # issue 11: learned and recognised
    assert np.median(errs) < 0.5 and max(errs) < 2.0


def test_other_shapes_stay_themselves_or_unknown(learned):
    """The star's wider acceptance does not swallow other spiky or round shapes."""
    cal, lib, _ = learned
    probe = ObjectTracker(cal, lib)
    rng = np.random.default_rng(12)
    for poly, want in [(star(8), None), (star(12), None), (star(10, half_base=0.008), None),
                       (disc(0.09), None), (f_shape(), "F"), (rect(0.12, 0.05), "bar"),
                       (disc(0.05), "puck")]:
        got = []
        for _ in range(6):
            x, y, yaw = rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 0.3), rng.uniform(0, 7)
            _, shapes = probe.shapes(frame(cal, [place(poly, x, y, yaw)], rng=rng))
            got.append(decide(rank(shapes[0], lib)).name)
        if want is None:
            assert "star" not in got, got
        else:
            assert got.count(want) >= 5, (want, got)


def test_a_turning_star_is_tracked_as_the_star(learned):
    cal, lib, _ = learned
    tr = ObjectTracker(cal, lib)
    rng = np.random.default_rng(13)
    out = None
    for i in range(40):
        yaw = 0.3 + 0.02 * i
        out = tr.update(Frame(frame(cal, [place(star(), 0.1, -0.05, yaw)], rng=rng), i,
                              i / 30, "under"))
    (obj,) = out.tracks
    assert obj.name == "star"
    assert abs(np.degrees(wrap(obj.angle - (0.3 + 0.02 * 39), 2 * np.pi / 10))) < 1.0


def test_learning_from_images_refuses_bad_input(learned, tmp_path):
    from pwb.tracking.learning import learn_from_images

    cal, _, root = learned
    with pytest.raises(PwbError, match="no such file"):
        learn_from_images("x", [tmp_path / "missing.png"], calibration=root / "cal")
    small = _photo(tmp_path / "small.png", np.zeros((120, 160)))
    with pytest.raises(ConfigError, match="160x120"):
        learn_from_images("x", [small], calibration=root / "cal")
    empty = _photo(tmp_path / "empty.png", frame(cal, []))
    with pytest.raises(PwbError, match="0 objects seen"):
        learn_from_images("x", [empty], calibration=root / "cal",
                          library_path=tmp_path / "lib.json")
