"""Under-desk calibration: storage round trips, resolution checks, light re-measure, lens fit."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from pwb.calibration.chessboard import board_points, fit_desk_camera
from pwb.calibration.store import load_calibration
from pwb.calibration.under import (
    UnderCalibration,
    calibrate_from_frames,
    homography_from_model,
    load_under,
    remeasure_light,
    save_under,
)
from pwb.errors import ConfigError

DIST = np.array([-0.05, 0.01, 0.0, 0.0, 0.0])


def _cal(rig, dist=DIST, bg=0.03, white=0.85):
    m = rig.under_camera.model(dist=dist)
    h, w = m.height, m.width
    yy, xx = np.mgrid[0:h, 0:w]
    white_img = (white * (1 - 0.2 * ((xx - w / 2) ** 2 + (yy - h / 2) ** 2) / (w * w / 2)))
    return UnderCalibration.from_model(m, np.full((h, w), bg, np.float32),
                                       white_img.astype(np.float32), source="chessboard")


def test_round_trip_through_the_folder(rig, tmp_path):
    cal = _cal(rig)
    save_under(tmp_path / "cal", cal, rig.name)
    back = load_under(tmp_path / "cal", 320, 240)
    assert np.allclose(back.model.K, cal.model.K) and np.allclose(back.model.dist, DIST)
    assert np.allclose(back.H_desk_img, cal.H_desk_img)
    assert np.array_equal(back.background, cal.background)
    assert np.array_equal(back.white, cal.white)
    assert load_calibration(tmp_path / "cal").rig == rig.name
    pts = np.array([[0.3, -0.2], [-0.7, 0.5], [0.0, 0.0]])
    # the lookup table is sampled with 1/32-pixel weights (cv2.remap): < 0.1 mm
    assert np.allclose(back.img_to_desk(back.desk_to_img(pts)), pts, atol=1e-4)


def test_other_resolution_and_missing_section_are_refused(rig, tmp_path):
    save_under(tmp_path, _cal(rig), rig.name)
    with pytest.raises(ConfigError, match="re-run `pwb calibrate`"):
        load_under(tmp_path, 640, 480)
    with pytest.raises(ConfigError, match="pwb calibrate"):
        load_under(tmp_path / "nothing", 320, 240)


def test_homography_matches_unprojection(rig):
    m = rig.under_camera.model(dist=np.zeros(5))
    px = np.array([[10.0, 20.0], [160.0, 120.0], [300.0, 200.0]])
    H = homography_from_model(m)
    q = np.c_[px, np.ones(3)] @ H.T
    assert np.allclose(q[:, :2] / q[:, 2:], m.unproject_to_plane(px)[:, :2], atol=1e-9)


def test_light_level_is_remeasured_at_start(rig):
    cal = _cal(rig)
    frames = [cal.background * 1.3 for _ in range(3)]
    chk = remeasure_light(cal, frames)
    assert abs(chk.gain - 1.3) < 1e-3 and chk.changed
    new = chk.calibration
    assert np.allclose(new.background, cal.background * 1.3, atol=1e-5)
    assert np.allclose(new.white - new.background, 1.3 * (cal.white - cal.background),
                       atol=1e-4)
    same = remeasure_light(cal, [cal.background])
    assert not same.changed and abs(same.gain - 1) < 1e-6


def _board_image(model, x, y, yaw, ss=4):
    """Synthetic 9x6-square board of 5 cm squares lying on the glass, seen by ``model``."""
    h, w = model.height, model.width
    big = np.full((h * ss, w * ss), 0.03, np.float32)
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s], [s, c]])

    def draw(poly, val):
        pts = []
        for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
            t = np.linspace(0, 1, 8, endpoint=False)[:, None]
            pts.append(a + (b - a) * t)
        d = np.vstack(pts) @ R.T + [x, y]
        px = model.project(np.c_[d, np.zeros(len(d))])
        q = np.round(((px + 0.5) * ss - 0.5) * 16).astype(np.int32)
        cv2.fillPoly(big, [q], val, shift=4)

    sq = 0.05
    draw(np.array([[-5.5, -4], [5.5, -4], [5.5, 4], [-5.5, 4]]) * sq, 0.8)
    for i in range(9):
        for j in range(6):
            if (i + j) % 2 == 0:
                x0, y0 = (i - 4.5) * sq, (j - 3) * sq
                draw(np.array([[x0, y0], [x0 + sq, y0], [x0 + sq, y0 + sq], [x0, y0 + sq]]),
                     0.05)
    return cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA)


def test_lens_and_desk_from_boards_on_the_glass(rig):
    truth = rig.under_camera.model(dist=DIST)
    nominal = rig.under_camera.model(dist=np.zeros(5))
    poses = [(0, 0, 0)] + [(x, y, 0) for x in (-0.52, -0.26, 0, 0.26, 0.52)
                           for y in (-0.4, 0, 0.4) if (x, y) != (0, 0)] + \
        [(-0.45, -0.3, 0.5), (0.45, 0.3, -0.5), (-0.45, 0.3, -0.5), (0.45, -0.3, 0.5),
         (0.4, 0, 1.57), (-0.4, 0, 1.57)]
    imgs = [_board_image(truth, *p) for p in poses]
    fit = fit_desk_camera(imgs, nominal)
    assert fit.ok, fit.reason
    assert fit.views >= 8 and fit.rms_px < 0.2
    cal = UnderCalibration.from_model(fit.model, np.zeros((240, 320)), np.ones((240, 320)))
    g = np.stack(np.meshgrid(np.linspace(-0.7, 0.7, 15), np.linspace(-0.5, 0.5, 11)),
                 -1).reshape(-1, 2)
    err = np.hypot(*(cal.img_to_desk(truth.project(np.c_[g, np.zeros(len(g))])) - g).T)
    assert np.median(err) < 1e-3 and err.max() < 2.5e-3
    # without the origin board nothing anchors the desk frame
    bad = fit_desk_camera([np.zeros((240, 320), np.float32)] + imgs[1:], nominal)
    assert not bad.ok and "origin" in bad.reason


def test_board_points_are_centred():
    g = board_points((8, 5), 0.05)
    assert g.shape == (40, 2) and np.allclose(g.mean(0), 0)


def test_procedure_sorts_frames(rig):
    truth = rig.under_camera.model(dist=DIST)
    nominal = rig.under_camera.model(dist=np.zeros(5))
    empty = np.full((240, 320), 0.03, np.float32)
    white = []
    for x in (-0.6, -0.2, 0.2, 0.6):
        img = empty.copy()
        u = int(160 + x * 200)
        img[:, max(u - 50, 0):u + 50] = 0.85
        white.append(img)
    boards = [_board_image(truth, *p) for p in [(0, 0, 0), (-0.5, -0.38, 0), (0.5, 0.38, 0),
                                                (0.5, -0.38, 0.3), (-0.5, 0.38, -0.3)]]
    fit = calibrate_from_frames([empty, empty] + white + boards + boards[-1:], nominal)
    assert fit.ok, fit.reason
    assert fit.counts == {"empty": 2, "white": 4, "boards": 5}
    assert np.allclose(fit.calibration.background, 0.03)
    assert fit.calibration.white.max() == pytest.approx(0.85)
    assert not calibrate_from_frames([empty] + boards, nominal).ok  # no white frames


def test_a_calibrated_lens_is_held_and_only_the_desk_pose_fitted(rig):
    """A lens whose principal point is 9 px off centre, with tangential terms: with the lens
    from ``pwb calibrate-lens`` held, the boards on the glass fit the desk pose exactly;
    fitted with the nominal K (principal point at the centre) they cannot."""
    from pwb.calibration.lens import LensCalibration
    from pwb.types import CameraModel

    base = rig.under_camera.model(dist=np.zeros(5))
    K = base.K.copy()
    K[0, 2] += 9.0
    K[1, 2] -= 5.0
    dist = np.array([-0.05, 0.01, 0.002, -0.0015, 0.0])
    truth = CameraModel(K, dist, base.T_world_cam, base.width, base.height, "under")
    lens = LensCalibration(K, dist, base.width, base.height, 0.1, "k1 k2 p1 p2", True, {})
    poses = [(0, 0, 0)] + [(x, y, 0) for x in (-0.52, 0, 0.52) for y in (-0.4, 0.4)] + \
        [(-0.45, 0.0, 0.5), (0.45, 0.0, -0.5)]
    imgs = [_board_image(truth, *p) for p in poses]
    g = np.stack(np.meshgrid(np.linspace(-0.7, 0.7, 15), np.linspace(-0.5, 0.5, 11)),
                 -1).reshape(-1, 2)
    errs, centre = {}, {}
    for name, kw in (("held", {"lens": lens}), ("nominal", {})):
        fit = fit_desk_camera(imgs, base, **kw)
        assert fit.ok, fit.reason
        cal = UnderCalibration.from_model(fit.model, np.zeros((240, 320)), np.ones((240, 320)))
        errs[name] = np.hypot(*(cal.img_to_desk(truth.project(np.c_[g, np.zeros(len(g))]))
                                - g).T)
        centre[name] = np.linalg.norm(fit.model.center_world - truth.center_world)
        if name == "held":
            np.testing.assert_allclose(fit.model.K, K)
            np.testing.assert_allclose(fit.model.dist, dist)
    assert np.median(errs["held"]) < 1e-3 and errs["held"].max() < 2e-3
    # on the glass a shifted principal point hides in the desk pose; off it (the viewing
    # rays the reconstruction casts) it does not: the camera's position shows it
    assert centre["held"] < 0.005 and centre["held"] < 0.5 * centre["nominal"], centre
