"""The 2D stage on synthetic images: border segments, origins, fingertips, several arms."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from pwb.pointing.border import analyze_border, refine_tip
from pwb.pointing.shadow_view import analyze_shadow, shadow_change, shadow_reference
from pwb.pointing.side_view import analyze_side, first_crossing

H, W = 240, 320


def _arm_image(segments, *, ss: int = 8, width: float = 12.0) -> np.ndarray:
    """(H, W) float32 coverage in [0, 1] of thick lines, anti-aliased by supersampling."""
    big = np.zeros((H * ss, W * ss), np.uint8)
    for (u0, v0), (u1, v1) in segments:
        p0 = (int((u0 + 0.5) * ss), int((v0 + 0.5) * ss))
        p1 = (int((u1 + 0.5) * ss), int((v1 + 0.5) * ss))
        cv2.line(big, p0, p1, 255, int(width * ss), lineType=cv2.LINE_8)
    small = cv2.resize(big.astype(np.float32) / 255, (W, H), interpolation=cv2.INTER_AREA)
    return small


def _shadow_frame(cover, lit=0.6):
    bg = np.full((H, W), lit, np.float32) * np.linspace(1.0, 0.7, W, dtype=np.float32)
    return bg * (1 - cover), bg


def test_shadow_origin_and_tip_subpixel():
    # a vertical arm from above the top row down to v = 150: the cap is round (cv2 line)
    cover = _arm_image([((100.3, -20), (100.3, 150.0))], width=12)
    frame, bg = _shadow_frame(cover)
    res = analyze_shadow(frame, shadow_reference(bg))
    assert res.reason == "" and len(res.arms) == 1
    arm = res.arms[0]
    assert arm.origin_img[1] == 0.0
    assert arm.origin_img[0] == pytest.approx(100.3, abs=0.2)
    assert arm.segment_img[1, 0] - arm.segment_img[0, 0] == pytest.approx(12.0, abs=0.6)
    # the round cap of radius 6 ends at v = 156
    assert arm.tip_img[1] == pytest.approx(156.0, abs=0.6)
    assert arm.tip_img[0] == pytest.approx(100.3, abs=0.3)


def test_input_images_are_not_modified():
    cover = _arm_image([((60, -10), (200, 120))])
    frame, bg = _shadow_frame(cover)
    f0, b0 = frame.copy(), bg.copy()
    analyze_shadow(frame, shadow_reference(bg))
    np.testing.assert_array_equal(frame, f0)
    np.testing.assert_array_equal(bg, b0)


def test_region_off_the_border_is_not_an_arm():
    cover = _arm_image([((150, 60), (200, 120))])  # an object: touches no border
    frame, bg = _shadow_frame(cover)
    res = analyze_shadow(frame, shadow_reference(bg))
    assert res.arms == () and res.reason == "not_at_border" and res.untouched == 1


def test_empty_desk_has_no_arm():
    frame, bg = _shadow_frame(np.zeros((H, W), np.float32))
    assert analyze_shadow(frame, shadow_reference(bg)).reason == "no_arm"


def test_two_separate_arms_are_both_found_left_to_right():
    cover = np.maximum(_arm_image([((250, -10), (220, 140))]), _arm_image([((60, -10), (90, 120))]))
    frame, bg = _shadow_frame(cover)
    res = analyze_shadow(frame, shadow_reference(bg))
    assert len(res.arms) == 2
    assert res.arms[0].origin_img[0] < res.arms[1].origin_img[0]


def test_one_region_touching_twice_is_merged_arms():
    cover = np.maximum(_arm_image([((60, -10), (150, 150))]),
                       _arm_image([((240, -10), (150, 150))]))
    frame, bg = _shadow_frame(cover)
    res = analyze_shadow(frame, shadow_reference(bg))
    assert res.arms == () and res.merged == 1 and res.reason == "merged_arms"


def test_side_view_left_border_and_bridged_finger():
    cover = _arm_image([((-20, 120.4), (180, 130))], width=14)
    finger = _arm_image([((186, 130.2), (215, 131))], width=4)  # parted by a 2 px gap
    frame = 0.5 * np.maximum(cover, finger)
    res = analyze_side(frame, np.zeros_like(frame))
    assert len(res.arms) == 1
    arm = res.arms[0]
    assert arm.origin_img[0] == 0.0
    assert arm.origin_img[1] == pytest.approx(120.4 + 20 * 9.6 / 200, abs=0.3)
    assert arm.tip_img[0] == pytest.approx(217.0, abs=0.8)


def test_first_crossing_is_the_middle_of_the_run():
    cover = _arm_image([((-20, 100.0), (300, 100.0))], width=10)
    change = np.clip(cover, 0, 1).astype(np.float32)
    line = np.stack([np.full(200, 150.0), np.linspace(20, 200, 200)], axis=1)
    idx = first_crossing(change, line, 0.5)
    v = np.interp(idx, np.arange(200), line[:, 1])
    assert v == pytest.approx(100.0, abs=0.2)
    assert first_crossing(change, line[:50], 0.5) is None  # misses the arm


def test_refine_tip_and_change_bounds():
    cover = _arm_image([((100, -20), (100, 100.0))], width=8)
    frame, bg = _shadow_frame(cover)
    c = shadow_change(frame, shadow_reference(bg))
    tip = refine_tip(c, np.array([100.0, 0.0]), np.array([100.0, 103.0]), 0.5)
    assert tip[1] == pytest.approx(104.0, abs=0.5)
    with pytest.raises(ValueError, match="border"):
        analyze_border(c, (c > 0.5).view(np.uint8), "bottom", level=0.5, min_area_px=1,
                       min_segment_px=1)


def test_reused_change_buffer_gives_the_same_analysis():
    from pwb.pointing.change_buffer import ChangeBuffer

    buf_u, buf_s = ChangeBuffer(), ChangeBuffer()
    scenes = [[((100.3, -20), (100.3, 150.0))], [((250, -10), (220, 140))],
              [((60, -10), (90, 120)), ((250, -10), (220, 140))], []]
    for segs in scenes:  # boxes that grow, move and vanish from frame to frame
        cover = (np.max([_arm_image([s]) for s in segs], axis=0) if segs
                 else np.zeros((H, W), np.float32))
        frame, bg = _shadow_frame(cover)
        inv = shadow_reference(bg)
        a, b = analyze_shadow(frame, inv), analyze_shadow(frame, inv, buffer=buf_u)
        np.testing.assert_array_equal(a.change, b.change)
        assert [x.tip_img.tolist() for x in a.arms] == [x.tip_img.tolist() for x in b.arms]
        side = np.ascontiguousarray(0.5 * cover.T[:, :W])  # the arms enter from the left
        dark = np.zeros_like(side)
        a, b = analyze_side(side, dark), analyze_side(side, dark, buffer=buf_s)
        np.testing.assert_array_equal(a.change, b.change)
        assert [x.tip_img.tolist() for x in a.arms] == [x.tip_img.tolist() for x in b.arms]
