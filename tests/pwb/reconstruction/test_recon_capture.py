"""Capture through the light-controller protocol: settling, dark frames, an arm in view."""

from __future__ import annotations

import numpy as np
import pytest

from pwb.backends import Backend
from pwb.reconstruction.capture import capture_shadows
from pwb.types import Frame, LightState

SETTLE = 0.03
PERIOD = 1 / 30


# Test doubles (said here, as the project asks): a ramping lamp and a camera on one
# hand-driven clock, so that a test can place a switch between two exposures and a late
# controller reply exactly; the twin's own tests below run the same capture on rendered
# frames, over the serial firmware too.
class FakeLights:
    """Ramping lights on a shared clock; light ``dead`` never lights."""

    def __init__(self, clock, count=7, dead=None):
        self.count, self.clock, self.dead = count, clock, dead
        self.on, self.t_switch, self.side = None, -1.0, False

    def set_ceiling(self, k):
        self.on, self.t_switch = k, self.clock[0]

    def set_under(self, on):
        pass

    def set_side(self, on):
        self.side = on

    def state(self):
        return LightState(() if self.on is None else (self.on,))

    def level(self, t):
        if self.on is None or self.on == self.dead or t < self.t_switch:
            return 0.0
        return min(1.0, (t - self.t_switch) / SETTLE)

    def close(self):
        pass


class FakeCamera:
    """A lit desk with a dark disc; an arm shadow along the top row while ``arm(t)``."""

    name, width, height = "under", 160, 120

    def __init__(self, clock, lights, arm=lambda t: False):
        self.clock, self.lights, self.arm, self.i = clock, lights, arm, 0
        v, u = np.mgrid[0:120, 0:160]
        self.disc = (u - 80) ** 2 + (v - 60) ** 2 < 15 ** 2

    def read(self):
        t = self.i * PERIOD
        self.clock[0] = max(self.clock[0], t)
        img = np.full((120, 160), 0.5 * self.lights.level(t), np.float32)
        img[self.disc] = 0.0
        if self.arm(t):
            img[0:30, 70:80] = 0.0
        f = Frame(img, self.i, t, "under")
        self.i += 1
        return f, {"level": self.lights.level(t)}

    def close(self):
        pass


def _backend(dead=None, arm=lambda t: False):
    clock = [0.0]
    lights = FakeLights(clock, dead=dead)
    cam = FakeCamera(clock, lights, arm)
    return Backend({"under": cam}, lights), cam


def _record_levels(cam) -> list:
    """Wrap ``cam.read`` to note (frame index, true light level) of every frame read."""
    seen = []
    read = cam.read

    def spy():
        f, info = read()
        seen.append((f.index, info["level"]))
        return f, info

    cam.read = spy
    return seen


def test_every_frame_is_settled():
    backend, cam = _backend()
    seen = _record_levels(cam)
    cap = capture_shadows(backend, settle_s=SETTLE)
    assert cap.ok and sorted(cap.frames) == list(range(7))
    kept = {r.index for r in cap.reports}
    assert all(level == 1.0 for i, level in seen if i in kept)
    assert all(r.status == "ok" and r.discarded >= 1 for r in cap.reports)
    assert backend.lights.on is None  # all off afterwards
    assert cap.duration_s < 1.0  # the paper's "about one second"


def test_dark_frame_is_reported():
    backend, _ = _backend(dead=4)
    cap = capture_shadows(backend, settle_s=SETTLE)
    assert cap.ok and cap.dark_lights == [4] and cap.flags == {4: ("dark",)}


def test_arm_in_view_is_retried():
    backend, _ = _backend(arm=lambda t: t < 0.2)  # the arm leaves after 0.2 s
    cap = capture_shadows(backend, settle_s=SETTLE)
    assert cap.ok and any(r.attempts > 1 for r in cap.reports)


def test_arm_that_stays_refuses_the_capture():
    backend, _ = _backend(arm=lambda t: True)
    cap = capture_shadows(backend, settle_s=SETTLE)
    assert not cap.ok and "front edge" in cap.reason
    assert backend.lights.on is None


def test_no_lights_named_is_refused():
    backend, _ = _backend()
    with pytest.raises(ValueError, match="name at least one ceiling light"):
        capture_shadows(backend, lights=[], settle_s=SETTLE)


def test_replay_cannot_capture():
    from pwb.errors import BackendError

    with pytest.raises(BackendError, match="cannot switch lights"):
        capture_shadows(Backend({"under": None}, None), settle_s=SETTLE)


@pytest.mark.render
def test_capture_on_the_twin_settles_every_light():
    from pwb.backends import open_backend

    with open_backend("twin:scenes/scenarios/reconstruct_cone.toml", realism=True,
                      seed=0) as backend:
        infos = []
        cam = backend.cameras["under"]
        read = cam.read

        def spy():
            f, info = read()
            infos.append((f.index, info["lights"]["levels"]))
            return f, info

        cam.read = spy
        cap = capture_shadows(backend, side=True)
    assert cap.ok and len(cap.frames) == 7 and len(cap.side_frames) == 7
    kept = {r.light: r.index for r in cap.reports}
    for k, idx in kept.items():
        levels = dict(infos)[idx]
        assert levels.get(f"ceil{k:02d}") == 1.0
        assert all(v == 0 for key, v in levels.items() if key.startswith("ceil")
                   and key != f"ceil{k:02d}")


@pytest.mark.render
def test_burnt_out_light_over_the_serial_firmware_is_reported_and_dropped():
    """The real serial driver talks to the twin's firmware on a pty; light 4 takes its
    commands but gives no light: its frame is dark, reported, and the hull goes on without."""
    from pwb.backends import open_backend
    from pwb.reconstruction.reconstruct import reconstruct_from_frames

    with open_backend("twin:scenes/scenarios/reconstruct_cone.toml", lights="serial",
                      burnt_out=(4,), seed=0) as backend:
        assert type(backend.lights).__name__ != "TwinLights"  # the hardware driver
        cap = capture_shadows(backend)
        model, lights = backend.nominal_models["under"], backend.rig.ceiling.positions
    assert cap.ok and cap.dark_lights == [4]
    assert [r.status for r in cap.reports].count("dark") == 1
    res, _ = reconstruct_from_frames(cap.frames, model, lights, flags=cap.flags)
    assert res.ok and 4 in res.dropped and res.views_used == (0, 1, 2, 3, 5, 6)


def test_settling_counts_from_the_backend_clock():
    """A controller that switches late (its reply comes 0.1 s after the last frame read):
    frames are kept only once they are exposed ``settle`` after the switch itself."""
    clock = [0.0]
    lights = FakeLights(clock)
    cam = FakeCamera(clock, lights)
    switch = lights.set_ceiling

    def late_switch(k):
        clock[0] += 0.1  # the serial round trip, on the cameras' timebase
        switch(k)

    lights.set_ceiling = late_switch
    seen = _record_levels(cam)
    cap = capture_shadows(Backend({"under": cam}, lights, clock=lambda: clock[0]),
                          settle_s=SETTLE)
    assert cap.ok
    levels = dict(seen)
    assert all(levels[r.index] == 1.0 for r in cap.reports)


def test_clocked_capture_keeps_the_first_settled_frame_and_works_while_the_next_settles():
    """With the backend's clock the switch time is known: the first frame exposed after
    the ramp is kept (one frame a light here), and each view's work runs once the next
    light is switched on."""
    clock = [0.0]
    lights = FakeLights(clock)
    cam = FakeCamera(clock, lights)
    seen = _record_levels(cam)
    calls = []
    cap = capture_shadows(Backend({"under": cam}, lights, clock=lambda: clock[0]),
                          settle_s=SETTLE, on_frame=lambda k, img, side: calls.append(
                              (k, lights.on, side)))
    assert cap.ok and sorted(cap.frames) == list(range(7))
    levels = dict(seen)
    assert all(levels[r.index] == 1.0 for r in cap.reports)
    assert [r.discarded for r in cap.reports] == [1] + [0] * 6  # t = 0 is in the ramp
    assert cap.exposures == {"under": 8}
    assert cap.duration_s == pytest.approx(7 * PERIOD)
    # view k's work while light k + 1 settles; the last one's before the lights go off
    assert calls == [(k, min(k + 1, 6), None) for k in range(7)]
    assert set(cap.work_s) == set(range(7)) and cap.overlap_excess_s() == 0.0


def test_averaged_capture_keeps_the_mean_of_settled_frames_on_the_twin():
    """``frames_averaged = 2``: each light's frame is the mean of two settled renders (the
    render noise falls), at one more exposure a light."""
    from dataclasses import replace

    from pwb.backends import open_backend
    from pwb.config import RECONSTRUCTION

    runs = {}
    for n in (1, 2):
        with open_backend("twin:scenes/scenarios/reconstruct_cone.toml", realism=True,
                          seed=0) as backend:
            cam = backend.cameras["under"]
            read, levels = cam.read, {}

            def spy(read=read, levels=levels):
                f, info = read()
                levels[f.index] = info["lights"]["levels"]
                return f, info

            cam.read = spy
            cap = capture_shadows(backend, lights=[0, 3],
                                  cfg=replace(RECONSTRUCTION, frames_averaged=n))
        runs[n] = (cap, levels)
    (one, _), (two, levels) = runs[1], runs[2]
    assert one.ok and two.ok and sorted(two.frames) == [0, 3]
    assert two.exposures["under"] == one.exposures["under"] + 2
    for r in two.reports:  # the kept frame and the next one: both fully lit
        for idx in (r.index, r.index + 1):
            assert levels[idx].get(f"ceil{r.light:02d}") == 1.0
    # 8-bit frames averaged: half-levels appear, which no single frame has
    img = two.frames[0]
    assert img.dtype == np.float32
    assert np.any(np.abs(img * 255 - np.round(img * 255)) > 0.25)
