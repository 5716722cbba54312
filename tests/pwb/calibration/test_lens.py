"""Lens calibration on real photographs: OpenCV's sample chessboard series of a real lens.

The photographs and OpenCV's own answer come from Debian's ``opencv-doc`` package
(``/usr/share/doc/opencv-doc/examples/data/left*.jpg``, ``right*.jpg`` and
``left_intrinsics.yml``; OpenCV's licence, Apache-2.0 / BSD-3-Clause, allows their use);
``scripts/setup.sh`` installs it, nothing is fetched at run time.

How OpenCV's answer was made (reproduced to 0.01 % below): its sample program
``samples/cpp/calibration.cpp`` (the yml's fields are that program's output):
``findChessboardCorners`` (adaptive threshold, fast check, normalise), ``cornerSubPix``
with its ``-ws`` default 11 (a half-width: a 23 x 23 px window) and criteria (30, 0.1),
then ``calibrateCamera`` with ``flags: 2`` = ``CALIB_FIX_ASPECT_RATIO`` (aspect 1) plus
``FIX_K4 | FIX_K5``: free principal point, ``k1 k2 p1 p2 k3`` all fitted (today's sample
also fixes k3; the yml's k3 = 0.238 shows this one did not). RMS both ways is
``sqrt(sum |residual|^2 / corners)``.

What the issue's figures are tested as (``docs/hardware.md``, lens calibration):

- **the solver on the same corners**: pwb's fit on the corners OpenCV's procedure finds,
  every view kept: fx, fy within 0.5 %, cx, cy within 3 px, RMS within 10 % of OpenCV's;
- **pwb's own finder**: every photograph in which OpenCV finds the board used; cx, cy
  within 3 px; RMS not worse than 1.1x OpenCV's; fx, fy within 0.5 % of OpenCV's answer:
  met, **-0.49 %** (533.28 against 535.92 px), by a margin (0.04 px) well inside the focal
  length's own uncertainty (0.37 px Gauss-Newton, 0.55 px jackknife over views). Two rules
  of pwb's, neither a constant fitted to this series, brought it from -0.53 %: the
  tangential pair ``p1 p2`` tested jointly (its direction is arbitrary: here ``p1`` is
  11 sigma, ``p2`` 1; the old per-term test refused the pair), and each corner's sub-pixel
  window sized to its own spacing (lower held-out error on both series). Of the rest of
  the gap OpenCV's answer carries corners its 23 px window drags off by up to 6 px, which
  raise its focal length by 0.5 %; with the window clear of the board's edge OpenCV's own
  procedure agrees with pwb to 0.1 %. The tests below measure each step of that.
"""

from __future__ import annotations

import functools
import glob
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from pwb.calibration.corners import corner_spacing, sharpness_px
from pwb.calibration.lens import (
    LensView,
    board_object_points,
    calibrate_lens,
    fit_lens,
    load_lens,
    save_lens,
)
from pwb.calibration.lens_coverage import coverage_fraction, coverage_image
from pwb.errors import PwbError

DATA = Path("/usr/share/doc/opencv-doc/examples/data")
needs_data = pytest.mark.skipif(not (DATA / "left_intrinsics.yml").is_file(),
                                reason="opencv-doc not installed (scripts/setup.sh installs it)")
INNER = (9, 6)
SIZE = (640, 480)
#: calibration.cpp's calibrateCamera flags for the yml's ``flags: 2``.
OPENCV_FLAGS = cv2.CALIB_FIX_ASPECT_RATIO | cv2.CALIB_FIX_K4 | cv2.CALIB_FIX_K5


def _opencv_answer() -> dict:
    fs = cv2.FileStorage(str(DATA / "left_intrinsics.yml"), cv2.FILE_STORAGE_READ)
    K = fs.getNode("camera_matrix").mat()
    out = {"K": K, "rms": fs.getNode("avg_reprojection_error").real(),
           "n": int(fs.getNode("nframes").real()), "flags": int(fs.getNode("flags").real()),
           "per_view": fs.getNode("per_view_reprojection_errors").mat().ravel(),
           "dist": fs.getNode("distortion_coefficients").mat().ravel(),
           "board": (int(fs.getNode("board_width").real()),
                     int(fs.getNode("board_height").real()))}
    fs.release()
    return out


def _photos(side: str = "left") -> list[Path]:
    return sorted(Path(p) for p in glob.glob(str(DATA / f"{side}*.jpg")))


@functools.cache
def _grey(name: str) -> np.ndarray:
    return cv2.imread(str(DATA / name), cv2.IMREAD_GRAYSCALE)


@functools.cache
def _opencv_corners(side: str = "left", ws: int = 11) -> dict[str, np.ndarray]:
    """calibration.cpp's corners (see the module header) with ``-ws=ws``, by file name,
    for the photographs in which it finds the board."""
    out = {}
    for p in _photos(side):
        g = _grey(p.name)
        ok, c = cv2.findChessboardCorners(g, INNER, flags=cv2.CALIB_CB_ADAPTIVE_THRESH
                                          | cv2.CALIB_CB_FAST_CHECK
                                          | cv2.CALIB_CB_NORMALIZE_IMAGE)
        if ok:
            crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 0.1)
            out[p.name] = cv2.cornerSubPix(g, c, (ws, ws), (-1, -1), crit).reshape(-1, 2)
    return out


def _opencv_fit(corners: dict[str, np.ndarray] | list[np.ndarray], flags=OPENCV_FLAGS):
    """calibration.cpp's calibrateCamera: (rms, K, dist, per-view rms)."""
    pts = list(corners.values()) if isinstance(corners, dict) else list(corners)
    obj = board_object_points(INNER, 0.025)
    rms, K, dist, _r, _t, _si, _se, pve = cv2.calibrateCameraExtended(
        [obj] * len(pts), [np.asarray(p, np.float32).reshape(-1, 1, 2) for p in pts], SIZE,
        np.eye(3), np.zeros(5), flags=flags)
    return rms, K, dist.ravel(), pve.ravel()


def _clear_window(corners: dict[str, np.ndarray]) -> int:
    """A cornerSubPix half-width clear of the board's edge for the whole series: a third of
    the smallest corner spacing imaged (pwb's rule, :mod:`pwb.calibration.corners`)."""
    return int(min(corner_spacing(c, INNER) for c in corners.values()) // 3)


def _views(corners: dict[str, np.ndarray]) -> list[LensView]:
    return [LensView(k, np.asarray(c, float), sharpness_px(_grey(k), INNER, c))
            for k, c in corners.items()]


@pytest.fixture(scope="module")
def lens():
    files = _photos()
    return calibrate_lens([cv2.imread(str(f)) for f in files], INNER, 0.025,
                          labels=[f.name for f in files])


@needs_data
def test_opencvs_answer_is_its_sample_procedure():
    """left_intrinsics.yml is calibration.cpp's output, reproduced from the photographs."""
    ref = _opencv_answer()
    assert ref["board"] == INNER  # the board is counted in inner corners, as OpenCV does
    assert ref["flags"] == cv2.CALIB_FIX_ASPECT_RATIO
    corners = _opencv_corners()
    assert len(corners) == ref["n"] == 13
    rms, K, dist, per_view = _opencv_fit(corners)
    assert K[0, 0] == pytest.approx(ref["K"][0, 0], rel=1e-4)
    assert abs(K[0, 2] - ref["K"][0, 2]) < 0.1 and abs(K[1, 2] - ref["K"][1, 2]) < 0.1
    np.testing.assert_allclose(dist, ref["dist"], atol=2e-3)  # k3 fitted (0.238)
    assert rms == pytest.approx(ref["rms"], rel=0.01)
    np.testing.assert_allclose(per_view, ref["per_view"], atol=5e-3)


@needs_data
def test_pwb_solver_on_opencvs_corners_matches_its_answer():
    """The solver compared on the same corners: every view kept, pwb's own model choice."""
    ref = _opencv_answer()
    lens = fit_lens(_views(_opencv_corners()), INNER, 0.025, SIZE, reject_outliers=False)
    assert lens.views_used == 13
    assert lens.K[0, 0] == pytest.approx(ref["K"][0, 0], rel=0.005), "fx"
    assert lens.K[1, 1] == pytest.approx(ref["K"][1, 1], rel=0.005), "fy"
    assert abs(lens.K[0, 2] - ref["K"][0, 2]) < 3.0 and abs(lens.K[1, 2] - ref["K"][1, 2]) < 3.0
    assert lens.rms_px == pytest.approx(ref["rms"], rel=0.10)
    # with outlier rejection (the default), the view whose corners OpenCV's window dragged
    # most (left02, 1.18 px against a median of 0.19 px) is the one refused
    robust = fit_lens(_views(_opencv_corners()), INNER, 0.025, SIZE)
    refused = {v.label: v.reason for v in robust.views if not v.used}
    assert list(refused) == ["left02.jpg"] and "outlier" in refused["left02.jpg"]


@needs_data
def test_real_lens_with_pwbs_finder(lens):
    """pwb end to end (its finder, its model choice): the figures that hold."""
    ref = _opencv_answer()
    K = lens.K
    assert abs(K[0, 2] - ref["K"][0, 2]) < 3.0 and abs(K[1, 2] - ref["K"][1, 2]) < 3.0
    assert lens.principal_point_free  # 22 px off the image centre: found, not assumed
    assert lens.rms_px <= 1.10 * ref["rms"]  # 0.18 px against OpenCV's 0.39 px
    # every photograph in which OpenCV finds the board is used
    used = {v.label for v in lens.views if v.used}
    assert set(_opencv_corners()) <= used and len(used) == 13
    assert lens.views_offered == len(_photos())  # left.jpg (another size) offered, refused
    assert coverage_fraction(lens) > 0.5
    # fx, fy within 0.5 % of OpenCV's own procedure with its window clear of the board's
    # edge (-ws 7 here): the same photographs, OpenCV's finder and solver
    ws = _clear_window(_opencv_corners())
    _rms, K_cv, *_ = _opencv_fit(_opencv_corners(ws=ws))
    assert K[0, 0] == pytest.approx(K_cv[0, 0], rel=0.005), "fx"
    assert K[1, 1] == pytest.approx(K_cv[1, 1], rel=0.005), "fy"
    assert abs(K[0, 2] - K_cv[0, 2]) < 3.0 and abs(K[1, 2] - K_cv[1, 2]) < 3.0


@needs_data
def test_real_lens_focal_length_within_half_a_percent_of_opencvs_answer(lens):
    """Issue 11's fx, fy figure against the shipped answer (-0.49 %, see the module header:
    the margin is inside the focal length's own uncertainty, so this is a close pass)."""
    ref = _opencv_answer()
    assert lens.K[0, 0] == pytest.approx(ref["K"][0, 0], rel=0.005), "fx"
    assert lens.K[1, 1] == pytest.approx(ref["K"][1, 1], rel=0.005), "fy"
    # the data's choices: the decentring (p1 p2, jointly determined) kept, k3 not, square
    # pixels (fx - fy = -0.08 +- 0.10 px)
    assert lens.model == "k1 k2 p1 p2"
    assert any(n.startswith("square pixels") for n in lens.notes)


def test_tangential_pair_is_tested_jointly_whatever_its_direction():
    """A decentring along an image axis (p2 = 0) is as determined as the same decentring
    at 45 degrees; testing each component alone would refuse the first."""
    from pwb.calibration.lens_stats import joint_sigmas

    cov = np.diag([1e-4, 1.2e-4]) ** 2
    along_x = joint_sigmas([1.1e-3, 0.0], cov)
    c, s_ = np.cos(np.pi / 4), np.sin(np.pi / 4)
    R = np.array([[c, -s_], [s_, c]])
    turned = joint_sigmas(R @ [1.1e-3, 0.0], R @ cov @ R.T)
    assert along_x == pytest.approx(turned, rel=1e-9) and along_x > 9.0
    assert joint_sigmas([2e-4], [[1e-8]]) == pytest.approx(2.0)  # one term: |v| / sd
    assert joint_sigmas([0.0, 0.0], cov) == pytest.approx(0.0, abs=1e-9)


@needs_data
def test_opencvs_window_drags_the_corners_its_answer_carries(lens):
    """Why pwb's fx is 0.49 % under OpenCV's answer: corners, not the solver or the model.

    Where OpenCV's and pwb's corners differ by over 0.5 px, each is checked against a model
    fitted without its view (pwb's corners of the other 12 views, OpenCV's flags) and the
    view's pose from the corners both agree on: OpenCV's are off, pwb's are not. Placing
    those corners right in OpenCV's own corner set, or narrowing its window, brings
    OpenCV's fit to pwb's focal length.
    """
    ref = _opencv_answer()
    theirs = _opencv_corners()
    mine = {v.label: v.corners_img for v in lens.views if v.used}
    obj = board_object_points(INNER, 0.025)
    err_theirs, err_mine, views_off, fixed = [], [], set(), {}
    for name, c in theirs.items():
        d = np.linalg.norm(c - mine[name], axis=1)
        fixed[name] = np.where((d > 0.5)[:, None], mine[name], c)
        if d.max() <= 0.5:
            continue
        views_off.add(name)
        _rms, K, dist, _pv = _opencv_fit([mine[k] for k in theirs if k != name])
        ok, rv, tv = cv2.solvePnP(obj[d <= 0.5], mine[name][d <= 0.5], K, dist)
        proj = cv2.projectPoints(obj, rv, tv, K, dist)[0].reshape(-1, 2)
        err_theirs += list(np.linalg.norm(c - proj, axis=1)[d > 0.5])
        err_mine += list(np.linalg.norm(mine[name] - proj, axis=1)[d > 0.5])
    assert "left02.jpg" in views_off and len(err_theirs) >= 10  # 15 corners in 4 views
    assert np.mean(err_theirs) > 1.5 and max(err_theirs) > 5.0  # 2.4 px mean, 6.2 max
    assert np.mean(err_mine) < 0.4  # 0.2 px
    # OpenCV's own fit with those corners placed right: pwb's focal length, half the rms
    rms, K, *_ = _opencv_fit(fixed)
    assert K[0, 0] == pytest.approx(lens.K[0, 0], rel=0.001)
    assert K[0, 0] < (1 - 0.004) * ref["K"][0, 0] and rms < 0.6 * ref["rms"]
    # OpenCV's procedure with windows clear of the board's edge: the same focal length
    for ws in (5, 7, 9):
        _rms, K, *_ = _opencv_fit(_opencv_corners(ws=ws))
        assert K[0, 0] == pytest.approx(lens.K[0, 0], rel=0.0015), f"-ws={ws}"


@needs_data
def test_second_real_series_right_camera():
    """Generality: OpenCV's right-camera series (no answer shipped for it alone). pwb uses
    every view OpenCV finds the board in and agrees with OpenCV's procedure run with its
    window clear of the board's edge; OpenCV's default window lands 0.8 % higher there too."""
    files = _photos("right")
    lens = calibrate_lens([cv2.imread(str(f)) for f in files], INNER, 0.025,
                          labels=[f.name for f in files])
    theirs = _opencv_corners("right")
    assert len(theirs) == 13 and set(theirs) <= {v.label for v in lens.views if v.used}
    ws = _clear_window(theirs)
    rms_11, K_11, *_ = _opencv_fit(theirs)
    _rms, K_cv, *_ = _opencv_fit(_opencv_corners("right", ws=ws))
    K = lens.K
    assert K[0, 0] == pytest.approx(K_cv[0, 0], rel=0.005), "fx"
    assert K[1, 1] == pytest.approx(K_cv[1, 1], rel=0.005), "fy"
    assert abs(K[0, 2] - K_cv[0, 2]) < 3.0 and abs(K[1, 2] - K_cv[1, 2]) < 3.0
    assert lens.rms_px <= 1.10 * rms_11
    assert K_11[0, 0] > 1.005 * K_cv[0, 0]  # the 23 px window's bias on this series
    # fx - fy = +0.36 px is 3.7 Gauss-Newton sigmas from 0 but 1.1 jackknife sigmas (the
    # views' spread): pwb holds the pixels square; p1 p2 and k3 do not pay for themselves
    assert lens.model == "k1 k2"
    assert any(n.startswith("square pixels") for n in lens.notes)
    from pwb.calibration.lens_model import LENS_MODELS, calibrate
    from pwb.calibration.lens_stats import intrinsic_covariance

    obj, pts = board_object_points(INNER, 0.025), [v.corners_img for v in lens.views if v.used]
    free = calibrate(obj, pts, SIZE, LENS_MODELS[0][1])
    names, cov = intrinsic_covariance(obj, pts, free.K, free.dist, free.rvecs, free.tvecs,
                                      free.flags)
    i, j = names.index("fx"), names.index("fy")
    sd_gn = np.sqrt(cov[i, i] + cov[j, j] - 2 * cov[i, j])
    assert abs(free.K[0, 0] - free.K[1, 1]) > 3 * sd_gn  # Gauss-Newton alone would free it


@needs_data
def test_blurred_and_other_size_views_are_rejected_with_the_reason():
    files = [f for f in _photos() if f.name != "left.jpg"][:8]
    imgs = [cv2.imread(str(f), cv2.IMREAD_GRAYSCALE) for f in files]
    imgs.append(cv2.GaussianBlur(imgs[0], (0, 0), 3.0))
    imgs.append(cv2.resize(imgs[1], (320, 240)))
    lens = calibrate_lens(imgs, INNER, 0.025, labels=[f.name for f in files] + ["blur", "small"])
    by = {v.label: v for v in lens.views}
    assert not by["blur"].used and "blurred" in by["blur"].reason
    assert not by["small"].used and "size" in by["small"].reason
    assert all(by[f.name].used for f in files)


@needs_data
def test_views_that_cannot_fix_the_lens_are_refused():
    files = [f for f in _photos() if f.name != "left.jpg"][:3]
    with pytest.raises(PwbError, match="need 4"):
        calibrate_lens([cv2.imread(str(f)) for f in files], INNER, 0.025)
    # fronto-parallel synthetic views: the focal length is not observable
    K = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    obj = board_object_points(INNER, 0.025)
    views = []
    for dx in (-0.05, 0.0, 0.05, 0.02, -0.03):
        pix, _ = cv2.projectPoints(obj, np.zeros(3), np.array([dx - 0.1, -0.06, 0.5]), K,
                                   None)
        views.append(pix.reshape(-1, 2))
    from pwb.calibration.lens import LensView, fit_lens

    with pytest.raises(PwbError, match="tilt the board"):
        fit_lens([LensView(str(i), v, 2.5) for i, v in enumerate(views)], INNER, 0.025,
                 (640, 480))


@needs_data
def test_lens_round_trips_through_the_folder_and_scales(lens, tmp_path):
    save_lens(tmp_path, "side", lens, rig="reference")
    back = load_lens(tmp_path, "side")
    np.testing.assert_allclose(back.K, lens.K)
    np.testing.assert_allclose(back.dist, lens.dist)
    half = load_lens(tmp_path, "side", 320, 240)
    assert half.K[0, 0] == pytest.approx(lens.K[0, 0] / 2)
    assert half.K[0, 2] == pytest.approx((lens.K[0, 2] + 0.5) / 2 - 0.5)
    with pytest.raises(PwbError, match="aspect"):
        load_lens(tmp_path, "side", 640, 360)
    assert load_lens(tmp_path, "under") is None
    pic = coverage_image(lens)
    assert pic.shape == (480, 640, 3) and pic.dtype == np.uint8


@needs_data
def test_calibrate_lens_command_on_a_folder_writes_json_and_section(tmp_path, capsys):
    from pwb.cli import main

    folder = tmp_path / "shots"
    folder.mkdir()
    for f in _photos():
        (folder / f.name).write_bytes(f.read_bytes())
    out, js, cov = tmp_path / "cal", tmp_path / "lens.json", tmp_path / "cov.png"
    rc = main(["calibrate-lens", str(folder), "--board", "9x6", "--square", "0.025",
               "--camera", "side", "--out", str(out), "--json", str(js),
               "--coverage", str(cov)])
    assert rc == 0
    d = json.loads(js.read_text())
    assert {"fx", "fy", "cx", "cy", "dist", "rms_px", "views_used", "views_offered"} <= set(d)
    assert d["views_used"] == 13 and len(d["dist"]) == 5
    assert cv2.imread(str(cov)).shape == (480, 640, 3)
    assert load_lens(out, "side").K[0, 0] == pytest.approx(d["fx"])
    text = capsys.readouterr().out
    assert "13 of 13 views" in text
    # --help says the board is counted in inner corners
    with pytest.raises(SystemExit):
        main(["calibrate-lens", "--help"])
    assert "INNER corners" in capsys.readouterr().out


@needs_data
def test_calibrate_lens_from_a_video_file(tmp_path):
    """A real video (MJPG, written with cv2.VideoWriter) played through cv2.VideoCapture;
    each photograph held for 3 frames: the duplicates are skipped."""
    from pwb.calibration.sessions import calibrate_lens_session

    path = tmp_path / "board.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (640, 480), True)
    assert w.isOpened()
    files = [f for f in _photos() if f.name != "left.jpg"]
    for f in files:
        img = cv2.imread(str(f))
        for _ in range(3):
            w.write(img)
    w.release()
    done = calibrate_lens_session(str(path), tmp_path / "cal", camera="under", inner=INNER,
                                  square=0.025)
    assert done.frames_read == 3 * len(files)
    assert done.lens.views_used >= 12  # MJPG re-compression; one view per photograph
    assert done.lens.views_offered <= len(files) + 1
    ref = _opencv_answer()
    assert done.lens.K[0, 0] == pytest.approx(ref["K"][0, 0], rel=0.01)


@needs_data
def test_side_session_keeps_the_lens_when_the_pose_fails_and_reuses_it(tmp_path):
    """``cv:`` with folders of photographs as both cameras (real cv2 reads): the side
    camera sees the real lens's series, the under-desk camera an empty desk, so no board
    on the glass is seen by both. The fitted lens is kept in the folder, and the next
    session takes it up instead of fitting it again."""
    from pwb.calibration.sessions import calibrate_side_session

    side = tmp_path / "side"
    side.mkdir()
    for f in _photos():
        if f.name != "left.jpg":
            (side / f.name).write_bytes(f.read_bytes())
    under = tmp_path / "under"
    under.mkdir()
    for i in range(13):
        cv2.imwrite(str(under / f"u{i:02d}.png"), np.full((240, 320), 20, np.uint8))
    url = f"cv:under={under},side={side}"  # the rig's 320x240 side model scales to 640x480
    out = tmp_path / "cal"
    with pytest.raises(PwbError, match="lens fitted from the tilted views was kept"):
        calibrate_side_session(url, out, squares=(10, 7), square=0.025)
    kept = load_lens(out, "side")
    assert kept.views_used == 13 and kept.width == 640
    assert abs(kept.K[0, 2] - 342.3) < 3.0
    with pytest.raises(PwbError, match="no board on the glass") as e:
        calibrate_side_session(url, out, squares=(10, 7), square=0.025)
    assert "was kept" not in str(e.value)  # reused, not fitted again
