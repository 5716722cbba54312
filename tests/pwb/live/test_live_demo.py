"""End to end: `pwb run` on the twin's demo, `pwb listen` receiving over loopback UDP.

Two real processes and a real UDP port on 127.0.0.1. The events are checked against the
scenario's ground truth (read here, in the test, never by the pipeline): objects appear,
move and disappear when they should, the cursor follows the hand, the mesh is announced.
"""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pwb.output.tuio import tuio_to_desk

pytestmark = [pytest.mark.render, pytest.mark.slow]
DEMO = Path("scenes/scenarios/demo.toml")


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def demo(tmp_path_factory, live_calibration):
    tmp = tmp_path_factory.mktemp("live")
    port = _free_port()
    listener = subprocess.Popen([sys.executable, "-m", "pwb", "listen", "--port", str(port),
                                 "--json", "--duration", "900"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(1.0)  # let it bind
    run = subprocess.run([sys.executable, "-m", "pwb", "run", "--calibration",
                          str(live_calibration), "--out", str(tmp / "out"),
                          "--target", f"127.0.0.1:{port}", "--quiet"],
                         capture_output=True, text=True, timeout=900)
    time.sleep(0.5)
    listener.send_signal(signal.SIGINT)
    out, err = listener.communicate(timeout=30)
    assert run.returncode == 0, run.stderr[-3000:]
    events = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    report = json.loads((tmp / "out" / "session_report.json").read_text())
    lib = json.loads((live_calibration / "objects.json").read_text())
    ids = lib.get("class_ids") or {n: i for i, n in enumerate(sorted(lib["objects"]))}
    classes = [n for n, _ in sorted(ids.items(), key=lambda kv: kv[1])]  # index = class id
    return {"events": events, "report": report, "classes": classes,
            "stdout": run.stdout}


def _desk(values):
    return np.array(tuio_to_desk(values["x"], values["y"]))


def _track(events, profile, class_id):
    sids = {e["s_id"] for e in events if e["profile"] == profile and e["kind"] == "add"
            and e["values"].get("class_id") == class_id}
    assert len(sids) == 1, f"expected one session of class {class_id}, got {sids}"
    (sid,) = sids
    return [(i, e) for i, e in enumerate(events) if e["profile"] == profile and e["s_id"] == sid]


def test_modes_follow_the_scenario(demo):
    path = [(t["from"], t["to"]) for t in demo["report"]["transitions"]]
    assert path == [("gesture", "object"), ("object", "capture"), ("capture", "object"),
                    ("object", "gesture")]
    t = [tr["t"] for tr in demo["report"]["transitions"]]
    assert 3.0 < t[0] < 4.0          # the cone is placed at 3.0, 0.5 s dwell
    assert 4.4 < t[1] < 5.6          # the hand rests on the button from 4.4
    assert 9.0 < t[3] < 10.6         # the last object leaves at 9.0, 1.0 s dwell
    assert "session report" in demo["stdout"]


def test_objects_appear_move_and_disappear(demo):
    ev, classes = demo["events"], demo["classes"]
    cone = _track(ev, "2Dobj", classes.index("cone"))
    block = _track(ev, "2Dobj", classes.index("l_block"))
    for track, start, end in [(cone, (0.25, -0.20), (0.15, 0.05)),
                              (block, (-0.30, 0.10), (-0.20, 0.20))]:
        kinds = [e["kind"] for _, e in track]
        assert kinds[0] == "add" and kinds[-1] == "remove" and "update" in kinds
        first = _desk(track[0][1]["values"])
        last = _desk(track[-1][1]["values"])
        assert np.linalg.norm(first - start) < 0.01, first
        assert np.linalg.norm(last - end) < 0.02, last
    # the block is placed after the cone and taken away first
    assert cone[0][0] < block[0][0] and block[-1][0] < cone[-1][0]


def test_cursor_follows_the_hand(demo):
    from twin.arm import arm_keypoints
    from twin.scenario import load_scenario

    sc = load_scenario(DEMO)
    truth = []
    for t in np.arange(0.0, sc.duration, 0.01):
        arm = sc.state_at(t).arms["right"]
        if arm is None:
            continue
        kp = arm_keypoints(arm)
        d = kp["fingertip"] - kp["shoulder"]
        if d[2] < -1e-3:
            truth.append((kp["shoulder"] + d * (-kp["shoulder"][2] / d[2]))[:2])
    truth = np.array(truth)
    cursors = [e for e in demo["events"] if e["profile"] == "2Dcur" and e["kind"] != "remove"]
    assert len(cursors) >= 30
    err = np.array([np.min(np.linalg.norm(truth - _desk(e["values"]), axis=1))
                    for e in cursors])
    assert np.median(err) < 0.03 and np.percentile(err, 90) < 0.10, np.percentile(err, [50, 90])
    rays = [e for e in demo["events"] if e["profile"] == "p3d"]
    assert rays, "no /tuio2/p3d pointing rays"


def test_the_reconstructed_mesh_is_announced(demo):
    import trimesh

    meshes = [e for e in demo["events"] if e["profile"] == "mesh"]
    assert len(meshes) == 1
    path = Path(meshes[0]["values"]["path"])
    assert path.suffix == ".glb" and path.is_file()
    mesh = trimesh.load(path, force="mesh")
    centre = mesh.bounds.mean(axis=0)
    assert np.linalg.norm(centre[:2] - [0.25, -0.20]) < 0.02
    assert 0.25 < mesh.bounds[1, 2] < 0.36  # the cone is 0.30 m tall; the hull bounds it
