"""The interaction state machine: each transition, the dwell times, the button, the capture."""

from __future__ import annotations

import logging
from dataclasses import replace

import pytest

from pwb.config import MODES
from pwb.modes import DeskRect, Mode, ModeMachine, Observation, place_button
from pwb.types import LightState

DT = 0.05  # 20 frames per second, the paper's upper rate
OBJ = DeskRect(-0.05, -0.05, 0.05, 0.05)  # a 10 cm object at the desk centre


def run(mm: ModeMachine, t0: float, t1: float, **obs) -> list:
    """Feed the same observation every frame from t0 to t1 (inclusive); the commands."""
    n = round((t1 - t0) / DT)
    return [mm.update(Observation(t0 + k * DT, **obs)) for k in range(n + 1)]


def to_object(mm: ModeMachine) -> float:
    """Drive a fresh machine into OBJECT mode; the time it switched."""
    run(mm, 0.0, MODES.object_dwell_s, detached_shadow=True)
    assert mm.mode is Mode.OBJECT
    return mm.transitions[-1].t


def test_starts_in_gesture_mode_with_the_gesture_light_and_the_side_light():
    mm = ModeMachine(n_ceiling=7, gesture_light=3)
    cmd = mm.update(Observation(0.0, arm_touching_border=True))
    assert cmd.mode is Mode.GESTURE and cmd.track_arm
    assert cmd.lights == LightState(ceiling=(3,), under=False, side=True)
    assert not mm.update(Observation(0.05)).track_arm


def test_a_detached_shadow_held_for_the_dwell_switches_to_object_mode():
    mm = ModeMachine()
    cmds = run(mm, 0.0, 0.45, detached_shadow=True)
    assert all(c.mode is Mode.GESTURE for c in cmds)          # 0.45 s < 0.5 s
    cmd = mm.update(Observation(0.5, detached_shadow=True))
    assert cmd.mode is Mode.OBJECT
    assert cmd.lights == LightState(ceiling=(), under=True, side=False)
    (tr,) = mm.transitions
    assert (tr.t, tr.from_mode, tr.to_mode) == (0.5, Mode.GESTURE, Mode.OBJECT)
    assert "no border" in tr.reason


def test_an_interrupted_detached_shadow_restarts_the_dwell():
    mm = ModeMachine()
    run(mm, 0.0, 0.4, detached_shadow=True)
    mm.update(Observation(0.45, detached_shadow=False))      # one frame without it
    run(mm, 0.5, 0.95, detached_shadow=True)                 # 0.45 s again: not yet
    assert mm.mode is Mode.GESTURE
    mm.update(Observation(1.0, detached_shadow=True))
    assert mm.mode is Mode.OBJECT


def test_object_mode_returns_to_gesture_when_no_object_for_the_dwell():
    mm = ModeMachine()
    t = to_object(mm)
    # the under-lights settle, the tracker sees nothing yet, then the object: no switch
    run(mm, t + DT, t + 0.5, objects_present=0)
    run(mm, t + 0.55, t + 3.0, objects_present=1)
    assert mm.mode is Mode.OBJECT
    run(mm, t + 3.05, t + 3.05 + 0.95, objects_present=0)
    assert mm.mode is Mode.OBJECT                            # 0.95 s < 1.0 s
    mm.update(Observation(t + 4.05, objects_present=0))
    assert mm.mode is Mode.GESTURE
    assert mm.transitions[-1].reason.startswith("no object for 1.00 s")


def test_a_new_object_gets_a_button_beside_it():
    mm = ModeMachine()
    t = to_object(mm)
    cmd = mm.update(Observation(t + DT, objects_present=1, new_object=OBJ))
    b = cmd.button
    s, g = MODES.button_size_m, MODES.button_gap_m
    assert (b.x0, b.x1) == pytest.approx((OBJ.x1 + g, OBJ.x1 + g + s))   # to the user's right
    assert b.center[1] == pytest.approx(OBJ.center[1])
    assert mm.update(Observation(t + 2 * DT, objects_present=1)).button == b   # it stays


def test_the_button_stays_on_the_desk():
    kw = dict(desk_width_m=1.6, desk_depth_m=1.2)
    right_edge = place_button(DeskRect(0.65, 0.5, 0.75, 0.58), **kw)
    assert right_edge.x1 < 0.65                               # no room right: left of it
    assert right_edge.y1 <= 0.6 - MODES.button_margin_m + 1e-12   # not past the far edge
    wide = place_button(DeskRect(-0.78, -0.1, 0.78, 0.1), **kw)   # no room either side
    assert -0.8 <= wide.x0 and wide.x1 <= 0.8 - MODES.button_margin_m + 1e-12


def test_hand_over_the_button_for_the_dwell_starts_a_capture_then_back_to_object():
    mm = ModeMachine(n_ceiling=7)
    t = to_object(mm)
    mm.update(Observation(t + DT, objects_present=1, new_object=OBJ))
    t += 2 * DT
    run(mm, t, t + 0.2, objects_present=1, hand_over_button=True)   # a sweep past: no
    run(mm, t + 0.25, t + 0.3, objects_present=1)
    assert mm.mode is Mode.OBJECT
    t += 0.35
    cmds = run(mm, t, t + MODES.button_dwell_s, objects_present=1, hand_over_button=True)
    cmd = cmds[-1]
    assert cmd.mode is Mode.CAPTURE and cmd.capture_lights == tuple(range(7))
    assert cmd.lights == LightState()                        # the capture drives the lights
    assert "virtual button" in mm.transitions[-1].reason
    t += MODES.button_dwell_s
    run(mm, t + DT, t + 1.0)                                  # capturing ...
    assert mm.mode is Mode.CAPTURE
    cmd = mm.update(Observation(t + 1.05, capture_done=True, objects_present=1))
    assert cmd.mode is Mode.OBJECT and cmd.button is None    # reconstructed: button gone
    assert [(tr.from_mode, tr.to_mode) for tr in mm.transitions] == [
        (Mode.GESTURE, Mode.OBJECT), (Mode.OBJECT, Mode.CAPTURE), (Mode.CAPTURE, Mode.OBJECT)]


def test_no_capture_without_a_button_and_no_button_without_objects():
    mm = ModeMachine()
    t = to_object(mm)
    run(mm, t + DT, t + 1.0, objects_present=1, hand_over_button=True)
    assert mm.mode is Mode.OBJECT and not mm.transitions[1:]
    mm.update(Observation(t + 1.05, objects_present=1, new_object=OBJ))
    assert mm.update(Observation(t + 1.1, objects_present=0)).button is None


def test_a_capture_that_never_finishes_times_out():
    mm = ModeMachine(settings=replace(MODES, capture_timeout_s=2.0))
    t = to_object(mm)
    mm.update(Observation(t + DT, objects_present=1, new_object=OBJ))
    run(mm, t + 0.1, t + 0.6, objects_present=1, hand_over_button=True)
    assert mm.mode is Mode.CAPTURE
    t_cap = mm.transitions[-1].t
    run(mm, t_cap + DT, t_cap + 1.95)
    assert mm.mode is Mode.CAPTURE
    cmd = mm.update(Observation(t_cap + 2.0))
    assert cmd.mode is Mode.OBJECT and cmd.button is not None   # kept for another try
    assert "gave up" in mm.transitions[-1].reason


def test_every_transition_is_logged_with_its_reason(caplog):
    with caplog.at_level(logging.INFO, logger="pwb.modes"):
        mm = ModeMachine()
        t = to_object(mm)
        run(mm, t + DT, t + 1.1, objects_present=0)
    lines = [r.getMessage() for r in caplog.records if "mode " in r.getMessage()]
    assert len(lines) == len(mm.transitions) == 2
    assert "gesture -> object" in lines[0] and "no border" in lines[0]
    assert "object -> gesture" in lines[1] and "taken away" in lines[1]


def test_observations_in_other_modes_are_ignored_and_time_must_not_go_back():
    mm = ModeMachine()
    run(mm, 0.0, 2.0, objects_present=3, new_object=OBJ, hand_over_button=True,
        capture_done=True)                                   # gesture mode cannot see those
    assert mm.mode is Mode.GESTURE and mm.button is None and not mm.transitions
    with pytest.raises(ValueError, match="went back"):
        mm.update(Observation(1.0))
    with pytest.raises(ValueError, match="gesture_light"):
        ModeMachine(n_ceiling=7, gesture_light=7)


def test_from_rig(rig):
    mm = ModeMachine.from_rig(rig)
    assert mm.n_ceiling == len(rig.ceiling.positions)
    assert mm.update(Observation(0.0)).lights.ceiling == (rig.ceiling.gesture_light,)
