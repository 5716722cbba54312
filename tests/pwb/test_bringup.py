"""Bring-up on the twin (``pwb doctor --backend``): a rig whose lamps on channels 2 and 5
are exchanged, lamp 4 burnt out and every lamp slower (150 ms) than the rig file guesses
(30 ms) must be found out from the frames alone, and the capture must then wait the
measured time. Real Mitsuba renders at 160x120."""

from __future__ import annotations

import io

import numpy as np
import pytest

from pwb.backends import open_backend
from pwb.bringup import bring_up, load_light_timing, save_light_timing, use_light_timing
from pwb.config import RECONSTRUCTION
from pwb.reconstruction.capture import capture_shadows, settle_wait_s

pytestmark = pytest.mark.render
URL = "twin:scenes/scenarios/bringup.toml"
MISWIRED = "tests/data/rigs/miswired.toml"
SMALL = (160, 120)


def test_a_miswired_rig_with_a_dead_lamp_and_slow_lamps(tmp_path):
    with open_backend(URL, resolution=SMALL, loop=True, render_rig=MISWIRED,
                      burnt_out=(4,)) as backend:
        rep = bring_up(backend)
        by = {c.name: c for c in rep.checks}
        assert by["camera-under"].ok and by["camera-side"].ok
        assert rep.burnt_out == [4] and not by["lamp-4"].ok and "no light" in by["lamp-4"].detail
        swapped = {k: j for k, j in rep.wiring.items() if k != j}
        assert swapped == {2: 5, 5: 2}
        assert not by["lamp-2"].ok and "as lamp 5" in by["lamp-2"].detail
        assert "channel 2 -> lamp 5" in by["wiring"].detail and not by["wiring"].ok
        assert all(by[f"lamp-{k}"].ok for k in (0, 1, 3, 6))
        assert by["exposure"].ok and by["under-lights"].ok
        t = rep.timing
        period = backend.frame_period
        assert abs(t.settle_s - 0.15) < period / 2  # measured, not the rig's 0.03
        assert t.latency_s < period

        # the capture waits the measured settle time: every kept frame is at full output
        save_light_timing(tmp_path, t)
        assert load_light_timing(tmp_path) == t
        guess = settle_wait_s(backend)
        use_light_timing(backend, tmp_path)
        assert settle_wait_s(backend) == pytest.approx(t.settle_s + RECONSTRUCTION.settle_margin_s)
        assert settle_wait_s(backend) > guess
        cap = capture_shadows(backend, lights=[0, 1])
        assert cap.ok
        for k in (0, 1):
            backend.lights.set_ceiling(k)
            for _ in range(12):  # long after the ramp
                full, _ = backend.cameras["under"].read()
            assert np.mean(cap.frames[k]) > 0.98 * np.mean(full.image)
        level_1 = np.mean(full.image)
        backend.settle_s = None  # with the rig's 30 ms guess, the frame is taken mid-ramp
        backend.lights.set_ceiling(None)
        for _ in range(12):
            backend.cameras["under"].read()
        cap = capture_shadows(backend, lights=[1])
        assert np.mean(cap.frames[1]) < 0.9 * level_1


def test_doctor_passes_a_good_rig_and_saves_its_timing(tmp_path):
    from pwb import doctor

    out = io.StringIO()
    rc = doctor.bring_up_main(URL, tmp_path, out=out, resolution=SMALL)
    text = out.getvalue()
    assert rc == 0, text
    assert "all 14 bring-up steps passed" in text and "saved the light timing" in text
    t = load_light_timing(tmp_path)
    assert 0 < t.settle_s <= t.resolution_s * 1.01  # 30 ms ramps: within the first frame


def test_doctor_names_an_unopenable_backend():
    from pwb import doctor

    out = io.StringIO()
    assert doctor.bring_up_main("cv:under=/nonexistent.avi", None, out=out) == 1
    assert "[FAIL] open" in out.getvalue()
