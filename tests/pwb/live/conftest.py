"""A calibration folder for the live tests, made once per session on the twin (~90 s)."""

from __future__ import annotations

import subprocess
import sys

import pytest


@pytest.fixture(scope="session")
def live_calibration(tmp_path_factory):
    cal = tmp_path_factory.mktemp("live_cal") / "cal"
    for args in (["calibrate", "--out", str(cal)], ["calibrate-side", "--out", str(cal)],
                 ["learn", "cone", "--calibration", str(cal)],
                 ["learn", "l_block", "--calibration", str(cal)]):
        r = subprocess.run([sys.executable, "-m", "pwb", *args], capture_output=True, text=True,
                           timeout=600)
        assert r.returncode == 0, r.stderr[-2000:]
    return cal
