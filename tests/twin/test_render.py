"""`pwb render` writes a recording that the replay backend plays back unchanged."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from pwb.backends import open_backend
from pwb.conformance import check_backend
from pwb.errors import ConfigError

pytestmark = pytest.mark.render


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    out = tmp_path_factory.mktemp("rec") / "tiny"
    r = subprocess.run([sys.executable, "-m", "pwb", "render", "tests/data/tiny.toml",
                        "--out", str(out), "--bit-depth", "16", "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert str(out) in r.stdout
    return out


def test_render_writes_png_exr_and_truth(recording):
    meta = json.loads((recording / "meta.json").read_text())
    assert set(meta["cameras"]) == {"under", "side"}
    pngs = sorted((recording / "under").glob("*.png"))
    exrs = sorted((recording / "under").glob("*.exr"))
    assert len(pngs) == len(exrs) == 10  # 0.3 s at 30 fps, both ends included
    truth = json.loads((recording / "truth" / "under_000000.json").read_text())
    assert truth["kind"] == "shadow" and truth["arms"]
    assert not list(recording.rglob("*.tmp"))


def _frames(backend, cam):
    while True:
        try:
            yield backend.cameras[cam].read()
        except StopIteration:
            return


def _interleaved(backend):
    """Both cameras read in turn, as the recorder does (the twin's cameras free-run)."""
    out = {"under": [], "side": []}
    live = set(out)
    while live:
        for cam in sorted(live):
            try:
                out[cam].append(backend.cameras[cam].read())
            except StopIteration:
                live.discard(cam)
    return out


def test_replay_gives_back_the_twin_frames(recording):
    with open_backend("twin:tests/data/tiny.toml") as twin, \
            open_backend(f"replay:{recording}") as replay:
        ref = _interleaved(twin)
        for cam in ("under", "side"):
            back = list(_frames(replay, cam))
            assert len(back) == len(ref[cam]) >= 9
            for (a, ta), (b, tb) in zip(ref[cam], back, strict=True):
                assert a.index == b.index and a.timestamp == pytest.approx(b.timestamp)
                assert np.abs(a.image - b.image).max() <= 0.5 / 65535 + 1e-7
                assert tb["kind"] == ta["kind"]
    assert check_backend(f"replay:{recording}", n_frames=4, seed_kwarg=False).ok


def test_object_through_the_glass_or_off_the_desk_is_refused(tmp_path):
    from twin.scenario import load_scenario
    from twin.world import TwinWorld

    base = open("tests/data/tiny.toml").read().replace(
        'rig = "../../scenes/rigs/reference.toml"',
        'rig = "' + str((__import__("pathlib").Path("scenes/rigs/reference.toml")).resolve()) + '"')
    for place, what in [("{ x = 0.2, y = 0.1, yaw = 0, z = -0.05 }", "glass"),
                        ("{ x = 0.75, y = 0.1, yaw = 0 }", "desk")]:
        p = tmp_path / "bad.toml"
        p.write_text(base.replace("{ x = 0.2, y = 0.1, yaw = 0 }", place))
        with pytest.raises(ConfigError) as e:
            TwinWorld(load_scenario(p))
        msg = str(e.value)
        assert "bad.toml" in msg and "events[" in msg and what in msg and "Fix:" in msg
