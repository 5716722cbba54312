"""Tests of the ``pwb`` command line: doctor, plot-rig and error reporting."""

from __future__ import annotations

import os
import subprocess
import sys

import cv2
import pytest

from pwb import cli, doctor, env
from pwb.rigplot import FIG_SIZE_PX


@pytest.mark.render
def test_doctor_passes_and_reports_every_check():
    # A subprocess, as a user runs it: the Mitsuba probe must not touch this interpreter.
    proc = subprocess.run([sys.executable, "-m", "pwb", "doctor"], capture_output=True,
                          text=True, timeout=300, cwd=env.REPO_ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for name in doctor.CHECK_NAMES:
        assert f"[ ok ] {name}" in proc.stdout, f"{name} missing or failed:\n{proc.stdout}"
    assert f"all {len(doctor.CHECK_NAMES)} checks passed" in proc.stdout


def test_doctor_reports_a_bad_rig_with_its_fix(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[desk]\nwidth = -1\n")
    check = doctor._check_rig(bad)
    assert not check.ok
    assert "bad.toml" in check.detail and check.fix
    text = doctor.format_check(check)
    assert text.startswith("[FAIL] rig") and "fix:" in text


def test_plot_rig_writes_a_png_of_the_expected_size(tmp_path, capsys):
    out = tmp_path / "sub" / "rig.png"
    assert cli.main(["plot-rig", "--out", str(out)]) == 0
    img = cv2.imread(str(out))
    assert img is not None, "cv2 cannot read the PNG"
    assert img.shape == (FIG_SIZE_PX[1], FIG_SIZE_PX[0], 3)
    assert out.stat().st_size < 150_000
    assert str(out) in capsys.readouterr().out
    assert [p.name for p in out.parent.iterdir()] == ["rig.png"], "temporary file left behind"


def test_plot_rig_unknown_rig_exits_2_naming_the_file(tmp_path, capsys):
    missing = tmp_path / "no_such_rig.toml"
    out = tmp_path / "rig.png"
    assert cli.main(["plot-rig", "--rig", str(missing), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pwb: error: ")
    assert "no_such_rig.toml" in err
    assert "Traceback" not in err
    assert not out.exists()


def test_console_script_is_installed():
    exe = os.path.join(os.path.dirname(sys.executable), "pwb")
    if not os.path.exists(exe):
        pytest.skip("pwb console script not installed (run scripts/setup.sh)")
    proc = subprocess.run([exe, "--help"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0
    for c in cli.COMMANDS:
        assert c.name in proc.stdout
