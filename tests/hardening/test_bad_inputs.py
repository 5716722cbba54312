"""Every bad input of issue 12, through the public commands: a clear error, never a traceback.

Each case runs ``pwb.cli.main`` in-process on a small broken file (real files, real
parsers; nothing rendered) and asserts: a non-zero exit, one ``pwb: error:`` line that
names the file and the field and says what to do, and no ``internal error`` (main's catch
of an unexpected exception: a traceback hidden is still a bug). Cases that need a running
process (signals, the listener on a socket) are in ``test_processes.py``.
"""

from __future__ import annotations

import io
import json
import re
import struct
from pathlib import Path

import numpy as np
import pytest

from pwb import cli

ROOT = Path(__file__).resolve().parents[2]
REF_RIG = (ROOT / "scenes" / "rigs" / "reference.toml").read_text()
TINY = (ROOT / "tests" / "data" / "tiny.toml").read_text()


def run_cli(argv, capsys) -> tuple[int, str]:
    try:
        rc = cli.main([str(a) for a in argv])
    except SystemExit as e:  # argparse refusing an option value
        rc = e.code
    err = capsys.readouterr().err
    return rc, err


def assert_clear_error(rc, err, *names):
    assert rc not in (0, None), err
    assert "Traceback" not in err and "internal error" not in err, err
    assert "error:" in err, err
    for n in names:
        assert str(n) in err, f"{n!r} not named in: {err}"


# ------------------------------------------------------------------------------------ rigs

def _rig(tmp_path, old, new, *, raw: bytes | None = None) -> Path:
    p = tmp_path / "bad_rig.toml"
    if raw is not None:
        p.write_bytes(raw)
    else:
        assert old in REF_RIG, old
        p.write_text(REF_RIG.replace(old, new, 1))
    return p


RIG_CASES = [
    # (id, old, new, field named)
    ("nan-camera-position", "position = [0.0, 0.0, -1.0]", "position = [0.0, nan, -1.0]",
     "[under_camera].position"),
    ("inf-camera-position", "position = [0.0, 0.0, -1.0]", "position = [0.0, 0.0, -inf]",
     "[under_camera].position"),
    ("nan-distortion", "distortion = [0.0, 0.0, 0.0, 0.0, 0.0]   # k1",
     "distortion = [nan, 0.0, 0.0, 0.0, 0.0]   # k1", "[under_camera].distortion"),
    ("nan-lamp-positions", "positions = [[-0.25, 0.05, -0.95]", "positions = [[nan, 0.05, -0.95]",
     "[under_lights].positions"),
    ("bool-coordinate", "target = [0.0, 0.0, 0.0]", "target = [true, 0.0, 0.0]",
     "[under_camera].target"),
    ("fractional-gesture-light", "gesture_light = 0 ", "gesture_light = 0.5 ",
     "[ceiling_lights].gesture_light"),
    ("fractional-bit-depth", "bit_depth = 8", "bit_depth = 7.9", "[sensor].bit_depth"),
    ("huge-resolution", "resolution = [320, 240]        #", "resolution = [100000, 100000] #",
     "[under_camera].resolution"),
    ("unknown-key", "backscatter = 0.03", "backscater = 0.03", "[desk].backscater"),
    ("unknown-table", "[sensor]", "[sensr]", "[sensr]"),
    ("nan-fov", "fov_x = 56.0", "fov_x = nan", "[side_camera].fov_x"),
    ("string-number", "intensity = 1.8", 'intensity = "bright"', "[under_lights].intensity"),
]


@pytest.mark.parametrize("old,new,field", [c[1:] for c in RIG_CASES],
                         ids=[c[0] for c in RIG_CASES])
def test_bad_rig_is_a_clear_error(tmp_path, capsys, old, new, field):
    p = _rig(tmp_path, old, new)
    rc, err = run_cli(["plot-rig", "--rig", p, "--out", tmp_path / "r.png"], capsys)
    assert_clear_error(rc, err, p, field, "Fix:")


def test_unknown_key_suggests_the_nearest(tmp_path, capsys):
    p = _rig(tmp_path, "backscatter = 0.03", "backscater = 0.03")
    rc, err = run_cli(["plot-rig", "--rig", p, "--out", tmp_path / "r.png"], capsys)
    assert_clear_error(rc, err, "did you mean `[desk].backscatter`")


@pytest.mark.parametrize("raw", [b"name = \"x\xff\xfe\"\n", b"\x89PNG\r\n\x1a\n" + bytes(64),
                                 b"a = " + b"[" * 5000 + b"]" * 5000 + b"\n"],
                         ids=["non-utf8", "binary", "deep-arrays"])
def test_unreadable_rig_file(tmp_path, capsys, raw):
    p = _rig(tmp_path, "", "", raw=raw)
    rc, err = run_cli(["plot-rig", "--rig", p, "--out", tmp_path / "r.png"], capsys)
    assert_clear_error(rc, err, p)


# -------------------------------------------------------------------------------- scenarios

def _scenario(tmp_path, old, new) -> Path:
    text = TINY.replace('rig = "../../scenes/rigs/reference.toml"',
                        f'rig = "{ROOT / "scenes" / "rigs" / "reference.toml"}"')
    assert old in text, old
    p = tmp_path / "bad_scenario.toml"
    p.write_text(text.replace(old, new, 1))
    return p


SCENARIO_CASES = [
    ("negative-fps", "seed = 7", "seed = 7\nfps = -30", "fps"),
    ("nan-duration", "duration = 0.3", "duration = nan", "duration"),
    ("inf-duration", "duration = 0.3", "duration = inf", "duration"),
    ("string-duration", "duration = 0.3", 'duration = "0.3"', "duration"),
    ("float-light-list", "lights = { ceiling = 0, side = true }",
     "lights = { ceiling = 0.5, side = true }", "lights.ceiling"),
    ("rig-number", 'rig = "', 'rig = 5\nold_rig = "', "rig"),
    ("objects-number", "[[objects]]\nid = \"cone1\"\nmesh = \"cone\"", "objects = 5",
     "objects"),
    ("ceiling-99", "lights = { ceiling = 0, side = true }", "lights = { ceiling = 99 }",
     "ceiling"),
    ("nan-position", "place = { x = 0.2, y = 0.1, yaw = 0 }",
     "place = { x = nan, y = 0.1, yaw = 0 }", "place.x"),
    ("nan-time", "t = 0.15\nobject", "t = nan\nobject", ".t"),
    ("realism-string", "realism = true", 'realism = "no"', "realism"),
    ("unknown-event-key", "remove = true", "remve = true", "remve"),
    ("nan-shoulder", "shoulder = [0.1, -0.75, 0.45]", "shoulder = [0.1, nan, 0.45]",
     "shoulder"),
    ("missing-mesh-file", 'mesh = "cone"', 'mesh = "nowhere.ply"', "mesh"),
]


@pytest.mark.parametrize("old,new,field", [c[1:] for c in SCENARIO_CASES],
                         ids=[c[0] for c in SCENARIO_CASES])
def test_bad_scenario_is_a_clear_error(tmp_path, capsys, old, new, field):
    p = _scenario(tmp_path, old, new)
    rc, err = run_cli(["render", p, "--out", tmp_path / "rec", "--quiet"], capsys)
    assert_clear_error(rc, err, p, field)
    assert not (tmp_path / "rec" / "meta.json").exists()  # refused before anything ran


def test_non_utf8_scenario(tmp_path, capsys):
    p = tmp_path / "s.toml"
    p.write_bytes(b"name = \"\xe9t\xe9\"\nduration = 1.0\n")
    rc, err = run_cli(["render", p, "--out", tmp_path / "rec", "--quiet"], capsys)
    assert_clear_error(rc, err, p, "UTF-8")


# ----------------------------------------------------------------------- calibration folder

def _calibration(folder: Path) -> Path:
    """A well-formed calibration folder (nominal models, flat images): not a real
    calibration's values, but every file and field where the loader looks for it."""
    from pwb.calibration.store import Calibration, Section, save_calibration
    from pwb.rig import load_rig
    from pwb.tracking.library import ObjectLibrary, ObjectModel

    rig = load_rig(ROOT / "scenes" / "rigs" / "reference.toml")
    um, sm = rig.under_camera.model(), rig.side_camera.model()
    img = np.full((um.height, um.width), 0.5, np.float32)
    cal = Calibration(str(rig.path), {
        "under": Section({"model": um.to_dict(), "homography": np.eye(3).tolist()},
                         {"background": img, "white": img}),
        "side": Section({"model": sm.to_dict()}),
        "lights": Section({"positions": rig.ceiling.positions.tolist()},
                          {"positions": rig.ceiling.positions.astype(np.float64)})})
    save_calibration(folder, cal)
    m = ObjectModel("cone", np.ones((1, 72)), 0.01, 0.0, np.zeros(2), 0, -1, 0j)
    ObjectLibrary({"cone": m}).save(folder / "objects.json")
    return folder


def _npz_bytes(**arrays) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _damage(folder: Path, case: str) -> tuple[Path, str]:
    meta = folder / "calibration.json"
    if case == "truncated-npz":
        raw = (folder / "under.npz").read_bytes()
        (folder / "under.npz").write_bytes(raw[: len(raw) // 3])
        return folder / "under.npz", "damaged"
    if case == "foreign-npz":
        (folder / "under.npz").write_bytes(_npz_bytes(something=np.zeros(3)))
        return folder / "under.npz", "background"
    if case == "not-npz":
        (folder / "under.npz").write_text("hello")
        return folder / "under.npz", "damaged"
    if case == "non-dict-json":
        meta.write_text("[1, 2, 3]")
        return meta, "JSON object"
    if case == "bad-json":
        meta.write_text("{\"format\": ")
        return meta, "not valid JSON"
    d = json.loads(meta.read_text())
    if case == "nan-K":
        d["sections"]["under"]["data"]["model"]["K"][0][0] = float("nan")
        meta.write_text(json.dumps(d))
        return meta, "sections.under.data.model"
    if case == "wrong-K-shape":
        d["sections"]["under"]["data"]["model"]["K"] = [[1.0, 0.0], [0.0, 1.0]]
        meta.write_text(json.dumps(d))
        return meta, "sections.under.data.model"
    if case == "wrong-homography":
        d["sections"]["under"]["data"]["homography"] = [1, 2, 3]
        meta.write_text(json.dumps(d))
        return meta, "homography"
    if case == "sections-list":
        d["sections"] = ["under"]
        meta.write_text(json.dumps(d))
        return meta, "sections"
    if case == "wrong-image-shape":
        (folder / "under.npz").write_bytes(_npz_bytes(background=np.zeros((5, 7), np.float32),
                                                      white=np.zeros((5, 7), np.float32)))
        return folder, "background"
    if case == "objects-damaged":
        (folder / "objects.json").write_text('{"format": "pwb-objects", "version": 1, '
                                             '"objects": {"cone": {"templates": 3}}}')
        return folder / "objects.json", "objects.cone"
    if case == "objects-non-dict":
        (folder / "objects.json").write_text("7")
        return folder / "objects.json", "JSON object"
    raise AssertionError(case)


CAL_CASES = ["truncated-npz", "foreign-npz", "not-npz", "non-dict-json", "bad-json", "nan-K",
             "wrong-K-shape", "wrong-homography", "sections-list", "wrong-image-shape",
             "objects-damaged", "objects-non-dict"]


@pytest.mark.parametrize("case", CAL_CASES)
def test_damaged_calibration_says_recalibrate(tmp_path, capsys, case):
    from pwb.tracking.library import ObjectLibrary

    folder = _calibration(tmp_path / "cal")
    ObjectLibrary.load(folder / "objects.json")  # the intact folder loads
    where, field = _damage(folder, case)
    # the live tracker's start-up path: the calibration index, the arrays, the library
    from pwb.calibration.under import load_under

    rc, err = None, ""
    try:
        load_under(folder, 320, 240)
        ObjectLibrary.load(folder / "objects.json")
    except Exception as e:  # noqa: BLE001 - asserted to be a PwbError below
        from pwb.errors import PwbError

        assert isinstance(e, PwbError), repr(e)
        rc, err = 2, f"pwb: error: {e}"
    assert_clear_error(rc, err, where, field)
    assert "pwb calibrate" in err or "pwb learn" in err


# ----------------------------------------------------------------------------------- meshes

def _mesh_file(tmp_path: Path, case: str) -> Path:
    import trimesh

    if case == "text":
        p = tmp_path / "m.ply"
        p.write_text("this is not a mesh\n")
    elif case == "empty":
        p = tmp_path / "m.stl"
        p.write_bytes(b"")
    elif case == "truncated":
        raw = (ROOT / "scenes" / "objects" / "cone.ply").read_bytes()
        p = tmp_path / "m.ply"
        p.write_bytes(raw[: len(raw) // 2])
    elif case == "garbage-glb":
        p = tmp_path / "m.glb"
        p.write_bytes(b"glTF" + struct.pack("<II", 2, 999) + bytes(range(256)) * 4)
    elif case == "garbage-stl":
        p = tmp_path / "m.stl"
        p.write_bytes(bytes(range(256)) * 8)
    elif case == "face-index-out-of-range":
        p = tmp_path / "m.obj"
        p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    elif case == "degenerate-only":
        p = tmp_path / "m.obj"
        p.write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")
    elif case == "open":
        box = trimesh.creation.box((0.1, 0.1, 0.1))
        box.update_faces(np.arange(len(box.faces)) > 1)
        p = tmp_path / "m.ply"
        box.export(p)
    elif case == "one-triangle":
        p = tmp_path / "m.obj"
        p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    elif case == "nan-vertex":
        p = tmp_path / "m.obj"
        p.write_text("v 0 0 0\nv nan 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\nf 1 4 2\n"
                     "f 2 4 3\n")
    else:
        raise AssertionError(case)
    return p


MESH_CASES = ["text", "empty", "truncated", "garbage-glb", "garbage-stl",
              "face-index-out-of-range", "degenerate-only", "open", "one-triangle",
              "nan-vertex"]


@pytest.mark.parametrize("case", MESH_CASES)
def test_bad_mesh_is_a_clear_error(tmp_path, capsys, case):
    p = _mesh_file(tmp_path, case)
    rc, err = run_cli(["evaluate", p, ROOT / "scenes" / "objects" / "cone.ply",
                       "--samples", "200"], capsys)
    assert_clear_error(rc, err, p, "Fix:")


@pytest.mark.parametrize("argv,what", [
    (["evaluate", "A", "B", "--samples", "0"], "--samples"),
    (["evaluate", "A", "B", "--diameter", "nan"], "--diameter"),
    (["listen", "--port", "70000"], "--port"),
    (["listen", "--duration", "-1"], "--duration"),
    (["run", "--max-frames", "0"], "--max-frames"),
    (["run", "--max-datagram", "10"], "--max-datagram"),
    (["run", "--target", "localhost:99999", "--out", "{tmp}/o"], "99999"),
    (["run", "--target", "[::1", "--out", "{tmp}/o"], "IPv6"),
    (["render", "--seed", "-1"], "--seed"),
    (["render", "--frames", "0"], "--frames"),
    (["reconstruct", "--tol-mm", "nan"], "--tol-mm"),
    (["learn", "cone", "--seed", "x"], "--seed"),
])
def test_bad_option_values(tmp_path, capsys, argv, what):
    rc, err = run_cli([a.replace("{tmp}", str(tmp_path)) for a in argv], capsys)
    assert_clear_error(rc, err, what)


def test_a_good_mesh_still_scores(tmp_path, capsys):
    cone = ROOT / "scenes" / "objects" / "cone.ply"
    assert cli.main(["evaluate", str(cone), str(cone), "--samples", "300"]) == 0
    assert re.search(r"max\s+0\.0000", capsys.readouterr().out)


# -------------------------------------------------------------------------------- pwb run

def test_run_refuses_an_unwritable_out_before_starting(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    rc, err = run_cli(["run", "--backend", "twin:tests/data/tiny.toml", "--calibration",
                       tmp_path / "cal", "--out", blocker / "out", "--quiet"], capsys)
    assert_clear_error(rc, err, blocker, "not writable")
    assert not (tmp_path / "cal").exists()  # nothing was started (no first-run calibration)


def test_run_needs_both_cameras(tmp_path, capsys):
    """``cv:under=FILE`` without a side camera: a clear error, not ``KeyError: 'side'``."""
    import cv2

    video = tmp_path / "under.avi"
    w = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 30, (320, 240), False)
    for _ in range(5):
        w.write(np.zeros((240, 320), np.uint8))
    w.release()
    cal = _calibration(tmp_path / "cal")
    rc, err = run_cli(["run", "--backend", f"cv:under={video}", "--calibration", cal,
                       "--out", tmp_path / "out", "--quiet"], capsys)
    assert_clear_error(rc, err, "side")
    assert (tmp_path / "out" / "session_report.json").is_file()  # the report is kept


@pytest.mark.render
def test_a_scenario_shorter_than_start_up(tmp_path, capsys):
    """Not a bare StopIteration: the error says the source ended during start-up."""
    cal = _calibration(tmp_path / "cal")
    sc = tmp_path / "short.toml"
    sc.write_text(f'name = "short"\nrig = "{ROOT / "scenes" / "rigs" / "reference.toml"}"\n'
                  "duration = 0.05\n[[events]]\nt = 0.0\nlights = { ceiling = 0, side = true }\n")
    rc, err = run_cli(["run", "--backend", f"twin:{sc}", "--calibration", cal, "--out",
                       tmp_path / "out", "--quiet", "--target", "127.0.0.1:9"], capsys)
    assert_clear_error(rc, err, sc, "ended during start-up")
    rep = json.loads((tmp_path / "out" / "session_report.json").read_text())
    assert "ended during start-up" in rep["aborted"]
