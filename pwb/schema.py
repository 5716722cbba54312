"""The schema of every file pwb reads, in one place: what each key holds, checked where it enters.

A schema is a tree of :class:`Table` and :class:`Key`. :func:`check` walks parsed data
(a TOML or JSON document) against it once, at the edge, before any loader builds objects:

- every key's type (a bool is never a number; an integer field refuses ``7.9``);
- finiteness (TOML and JSON both admit ``nan`` and ``inf``: never accepted as a number);
- ranges (``lo`` / ``hi``) and lengths of vectors and point lists;
- required keys; unknown keys are refused with the nearest known key suggested
  (``[desk].widht: unknown key. Fix: did you mean `width`?``).

Cross-references (a ceiling light index against the rig's light count, a camera name
against the rig's cameras) are checked by the loaders that know both sides; they use the
same :class:`~pwb.errors.ConfigError`. :func:`read_toml` and :func:`read_json` open a file
with errors that name it (missing, unreadable, not UTF-8, not TOML / JSON, nested too
deep). ``docs/formats.md`` is written from these tables by :func:`markdown`
(``python scripts/gen_formats.py``), so the documentation and the checks cannot drift.

Long module: the tables of every format live together on purpose (one place to read and to
document them); the checking machinery is the smaller half.
"""

from __future__ import annotations

import difflib
import json
import math
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pwb.errors import ConfigError

#: Deepest nesting of arrays / tables accepted in any file (the deepest schema is 4).
MAX_DEPTH = 32
#: Largest camera image side a rig may ask for (px): 8K; far above any IR camera here.
MAX_RESOLUTION = 8192
#: Largest file pwb parses as a rig, scenario or index (bytes): far above any real one.
MAX_FILE_BYTES = 16 * 1024 * 1024


@dataclass(frozen=True)
class Key:
    """One key of a table.

    Attributes
    ----------
    kind : str
        ``number`` (finite int or float), ``int``, ``bool``, ``str``, ``vec`` (``n``
        numbers; ``lengths`` instead allows several), ``matrix`` (``shape`` rows of
        numbers), ``points`` (a non-empty list of ``[x, y, z]``), ``ints`` (an int or a
        list of ints), ``table`` (``sub`` gives its keys), ``tables`` (a list of tables
        of ``sub``), ``map`` (a table of any names, each value a table of ``sub``), ``any``
        (checked by its loader, e.g. a section's own data).
    doc : str
        What it means, with its unit.
    required : bool
    lo, hi : float, optional
        Inclusive range of a number, of each element of a vector / point, of each int.
    n : int, optional
        Length of a ``vec``.
    choices : tuple, optional
        Allowed values of a ``str``.
    sub : Table, optional
        Keys of a ``table`` / ``tables`` / ``map``.
    lengths : tuple of int, optional
        The lengths a ``vec`` may have (instead of ``n``).
    shape : (int, int), optional
        Rows and columns of a ``matrix``.
    nullable : bool
        ``null`` (JSON) is accepted too.
    rule : callable, optional
        ``rule(value) -> problem or None``: a check beyond type and range (a focal length
        positive), run after them.
    """

    kind: str
    doc: str
    required: bool = False
    lo: float | None = None
    hi: float | None = None
    n: int | None = None
    choices: tuple = ()
    sub: Table | None = None
    default: Any = None
    lengths: tuple = ()
    shape: tuple | None = None
    nullable: bool = False
    rule: Callable[[Any], str | None] | None = None


@dataclass(frozen=True)
class Table:
    """Keys of one table; ``open=True`` lets unknown keys through (checked elsewhere)."""

    keys: dict[str, Key] = field(default_factory=dict)
    open: bool = False
    doc: str = ""


def _fmt(where: str, key: str, is_table: bool = False) -> str:
    """Field path as the file reads: ``[desk].width`` for a top-level table's key."""
    if not where:
        return f"[{key}]" if is_table else key
    return f"{where}.{key}"


def _is_num(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _num_problem(v, k: Key, *, integer: bool = False) -> str | None:
    if not _is_num(v):
        return f"must be {'an integer' if integer else 'a number'}, got {v!r}"
    if not math.isfinite(v):
        return f"must be a finite number, got {v!r}"
    if integer and v != int(v):
        return f"must be a whole number, got {v!r}"
    if (k.lo is not None and v < k.lo) or (k.hi is not None and v > k.hi):
        return f"must lie in [{k.lo}, {k.hi}], got {v!r}"
    return None


def _fix(k: Key) -> str:
    rng = "" if k.lo is None and k.hi is None else f" between {k.lo} and {k.hi}"
    return {"number": f"write a plain finite number{rng}",
            "int": f"write a whole number{rng}",
            "bool": "write true or false",
            "str": ("write one of " + ", ".join(map(repr, k.choices))) if k.choices
            else 'write a quoted string, e.g. "name"',
            "vec": f"write a list of {' or '.join(map(str, k.lengths or (k.n,)))} finite "
                   f"numbers{rng}, e.g. [{', '.join(['0.0'] * (k.n or 1))}]",
            "matrix": f"write {k.shape and k.shape[0]} rows of "
                      f"{k.shape and k.shape[1]} finite numbers{rng}",
            "points": "write a list of [x, y, z] points in metres, e.g. [[0.0, 0.0, 1.0]]",
            "ints": f"write an integer{rng} or a list of them",
            "table": "write a table { key = value, ... }",
            "tables": "write it as [[...]] tables",
            "map": "write a table { name = { ... }, ... }"}.get(k.kind, "see docs/formats.md")


def check(data: Any, table: Table, path, where: str = "", depth: int = 0, *,
          fix: str | None = None) -> None:
    """Check parsed ``data`` against ``table``; the first problem raises ConfigError.

    Parameters
    ----------
    data : dict
        The parsed document (or a sub-table of it).
    table : Table
    path : str or Path
        The file, for the message.
    where : str
        The field path of ``data`` inside the file (``"[desk]"``, ``"events[3]"``).
    fix : str, optional
        The fix for every problem, instead of the per-key one: for files pwb writes itself
        (``re-run `pwb calibrate```), where editing by hand is not the remedy.
    """
    if fix is not None:
        try:
            check(data, table, path, where, depth)
        except ConfigError as e:  # a misspelt key keeps its suggestion
            near = e.fix if e.fix.startswith("did you mean") else ""
            raise ConfigError(e.path, e.field, e.problem,
                              f"{near} Else {fix}" if near else fix) from None
        return
    if depth > MAX_DEPTH:
        raise ConfigError(path, where or "<root>", f"is nested deeper than {MAX_DEPTH} levels",
                          "flatten the structure (see docs/formats.md)")
    if not isinstance(data, dict):
        raise ConfigError(path, where or "<root>", f"must be a table, got {data!r:.60}",
                          "write a table { key = value, ... }")
    for name, value in data.items():
        k = table.keys.get(name)
        if k is None:
            if table.open:
                continue
            near = difflib.get_close_matches(str(name), list(table.keys), n=1, cutoff=0.6)
            known = ", ".join(sorted(table.keys))
            hint = near and _fmt(where, near[0], table.keys[near[0]].kind == "table")
            raise ConfigError(path, _fmt(where, str(name), isinstance(value, dict)),
                              "unknown key", f"did you mean `{hint}`?" if near else
                              f"remove it; known keys here: {known}")
        _check_value(value, k, path, _fmt(where, str(name), k.kind == "table"), depth + 1)
    for name, k in table.keys.items():
        if k.required and name not in data:
            what = (f"add a [{name}] table ({k.doc})" if k.kind == "table" and not where
                    else f"add `{name} = ...` ({k.doc})")
            raise ConfigError(path, _fmt(where, name, k.kind == "table"), "is missing",
                              f"{what}; see docs/formats.md")


def _check_value(v, k: Key, path, where: str, depth: int) -> None:
    problem = None
    if v is None and k.nullable:
        return
    if k.kind == "number":
        problem = _num_problem(v, k)
    elif k.kind == "int":
        problem = _num_problem(v, k, integer=True)
    elif k.kind == "bool":
        problem = None if isinstance(v, bool) else f"must be true or false, got {v!r}"
    elif k.kind == "str":
        if not isinstance(v, str):
            problem = f"must be a string, got {v!r}"
        elif k.choices and v not in k.choices:
            problem = f"unknown value {v!r}"
    elif k.kind == "vec":
        lengths = k.lengths or (k.n,)
        if not isinstance(v, list) or len(v) not in lengths:
            n = " or ".join(map(str, lengths))
            problem = f"must be a list of {n} numbers, got {v!r:.80}"
        else:
            problem = next((f"element {i}: {p}" for i, x in enumerate(v)
                            if (p := _num_problem(x, k))), None)
    elif k.kind == "points":
        if not isinstance(v, list) or not v:
            problem = f"must be a non-empty list of [x, y, z] points, got {v!r:.80}"
        else:
            for i, p in enumerate(v):
                if not isinstance(p, list) or len(p) != 3:
                    problem = f"point {i} must be [x, y, z], got {p!r:.60}"
                else:
                    problem = next((f"point {i}: {q}" for x in p
                                    if (q := _num_problem(x, k))), None)
                if problem:
                    break
    elif k.kind == "matrix":
        rows, cols = k.shape
        if (not isinstance(v, list) or len(v) != rows
                or not all(isinstance(r, list) and len(r) == cols for r in v)):
            problem = f"must be {rows} rows of {cols} numbers, got {v!r:.80}"
        else:
            problem = next((f"row {i}: {p}" for i, r in enumerate(v) for x in r
                            if (p := _num_problem(x, k))), None)
    elif k.kind == "map":
        if not isinstance(v, dict) or not v:
            problem = f"must be a non-empty table of names, got {v!r:.60}"
        else:
            for name, t in v.items():
                check(t, k.sub or Table(open=True), path, f"{where}.{name}", depth + 1)
    elif k.kind == "ints":
        items = v if isinstance(v, list) else [v]
        problem = next((p for x in items if (p := _num_problem(x, k, integer=True))), None)
    elif k.kind == "table":
        if k.sub is not None:
            check(v, k.sub, path, where, depth)
        elif not isinstance(v, dict):
            problem = f"must be a table, got {v!r:.60}"
    elif k.kind == "tables":
        if not isinstance(v, list):
            problem = f"must be a list of [[tables]], got {v!r:.60}"
        else:
            for i, t in enumerate(v):
                check(t, k.sub or Table(open=True), path, f"{where}[{i}]", depth + 1)
    if problem is None and k.rule is not None:
        problem = k.rule(v)
    if problem:
        raise ConfigError(path, where, problem, _fix(k))


# ------------------------------------------------------------------------------ reading


def _read_text(path: Path, kind: str, example: str) -> str:
    if not path.exists():
        raise ConfigError(path, "<file>", "does not exist", f"pass {kind} such as {example}")
    if not path.is_file():
        raise ConfigError(path, "<file>", "is not a file", f"pass {kind} such as {example}")
    try:
        if path.stat().st_size > MAX_FILE_BYTES:
            raise ConfigError(path, "<file>", f"is larger than {MAX_FILE_BYTES} bytes",
                              f"pass {kind}, not another kind of file")
        raw = path.read_bytes()
    except OSError as e:
        raise ConfigError(path, "<file>", f"cannot be read ({e.strerror or e})",
                          "check the file's permissions") from None
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ConfigError(path, "<encoding>", f"is not UTF-8 text (byte {e.start})",
                          f"save it as UTF-8; is it really {kind}?") from None


def read_toml(path: str | Path, *, kind: str = "a TOML file",
              example: str = "scenes/rigs/reference.toml") -> dict:
    """Parse a TOML file; ConfigError naming it for any reason it cannot be read."""
    path = Path(path)
    text = _read_text(path, kind, example)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(path, "<syntax>", f"is not valid TOML ({e})",
                          "fix the syntax at the position given") from None
    except RecursionError:
        raise ConfigError(path, "<syntax>", "is nested too deeply to parse",
                          f"flatten it; {kind} needs at most {MAX_DEPTH} levels") from None


def read_json(path: str | Path, *, kind: str = "a JSON file", example: str = "",
              fix: str = "re-create it with the command that writes it") -> Any:
    """Parse a JSON file; ConfigError naming it (missing, not UTF-8, not JSON, too deep)."""
    path = Path(path)
    text = _read_text(path, kind, example or str(path))
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise ConfigError(path, "<syntax>", f"is not valid JSON ({e})", fix) from None
    except RecursionError:
        raise ConfigError(path, "<syntax>", "is nested too deeply to parse", fix) from None


def nearest(name: str, known) -> str:
    """``"; did you mean `x`?"`` for the nearest of ``known``, or ``""``."""
    near = difflib.get_close_matches(str(name), [str(k) for k in known], n=1, cutoff=0.6)
    return f"; did you mean `{near[0]}`?" if near else ""


# ------------------------------------------------------------------------------ schemas

_N, _I, _B, _S = "number", "int", "bool", "str"


def _cam(doc: str) -> Table:
    return Table({
        "position": Key("vec", "camera centre, world metres", True, n=3, lo=-100, hi=100),
        "target": Key("vec", "a point the optical axis passes through (m)", True, n=3,
                      lo=-100, hi=100),
        "up": Key("vec", "world direction that is image-up", True, n=3, lo=-1e3, hi=1e3),
        "fov_x": Key(_N, "horizontal field of view (deg)", True, lo=1.0, hi=170.0),
        "resolution": Key("vec", "[width, height] px, integers", True, n=2, lo=8,
                          hi=MAX_RESOLUTION),
        "distortion": Key("vec", "k1 k2 p1 p2 k3 (used when realism is on)", n=5,
                          lo=-10, hi=10, default=[0.0] * 5),
    }, doc=doc)


#: ``scenes/rigs/*.toml``: the geometry of one workbench (after ``extends`` is merged).
RIG = Table({
    "name": Key(_S, "the rig's name (default: file stem)"),
    "desk": Key("table", "the frosted-glass desk", True, sub=Table({
        "width": Key(_N, "x extent of the active area (m)", True, lo=0.05, hi=20),
        "depth": Key(_N, "y extent (m)", True, lo=0.05, hi=20),
        "z": Key(_N, "glass height (m)", lo=-10, hi=10, default=0.0),
        "diff_trans": Key(_N, "diffuse transmission of the glass (0..2)", True, lo=0, hi=2),
        "transmittance": Key(_N, "fraction of light the glass passes", True, lo=0, hi=1),
        "backscatter": Key(_N, "fraction of under-light scattered back", lo=0, hi=1,
                           default=0.03),
    })),
    "under_camera": Key("table", "the camera below the glass", True,
                        sub=_cam("the under-desk camera")),
    "side_camera": Key("table", "the camera beside the desk", True,
                       sub=_cam("the side camera")),
    "side_light": Key("table", "the spot light lighting the arm from the side", True,
                      sub=Table({
                          "position": Key("vec", "world metres", True, n=3, lo=-100, hi=100),
                          "target": Key("vec", "aim point (m)", True, n=3, lo=-100, hi=100),
                          "cutoff_angle": Key(_N, "beam edge (deg)", True, lo=1, hi=89),
                          "beam_width": Key(_N, "full-intensity cone (deg)", True, lo=0.5,
                                            hi=89),
                          "intensity": Key(_N, "radiant intensity (arbitrary IR units)", True,
                                           lo=0, hi=1e6),
                      })),
    "under_lights": Key("table", "IR illuminators beside the under-desk camera", True,
                        sub=Table({
                            "positions": Key("points", "[[x, y, z], ...] metres, below the "
                                             "glass", True, lo=-100, hi=100),
                            "intensity": Key(_N, "radiant intensity each", True, lo=0,
                                             hi=1e6),
                        })),
    "ceiling_lights": Key("table", "the switchable ceiling lights", True, sub=Table({
        "positions": Key("points", "explicit [[x, y, z], ...] (m); else the ring keys",
                         lo=-100, hi=100),
        "count": Key(_I, "lights on the ring", lo=1, hi=256),
        "radius": Key(_N, "ring radius (m)", lo=1e-3, hi=100),
        "height": Key(_N, "ring height (m)", lo=1e-3, hi=100),
        "start_angle": Key(_N, "angle of light 0 (deg)", lo=-360, hi=360, default=-90.0),
        "intensity": Key(_N, "intensity each", True, lo=1e-9, hi=1e6),
        "settle_s": Key(_N, "time a switched light takes to reach full output (s)", lo=0,
                        hi=10, default=0.0),
        "gesture_light": Key(_I, "index of the light used for arm shadows", lo=0, hi=255,
                             default=0),
    })),
    "sensor": Key("table", "camera realism (noise, vignetting, quantisation)", True,
                  sub=Table({
                      "exposure": Key(_N, "gain before clipping", True, lo=1e-6, hi=1e6),
                      "read_noise": Key(_N, "additive noise std (full scale)", True, lo=0,
                                        hi=1),
                      "shot_noise": Key(_N, "signal noise std at full scale", True, lo=0,
                                        hi=1),
                      "vignetting": Key(_N, "fall-off at the corner", True, lo=0, hi=0.95),
                      "bit_depth": Key(_I, "bits per pixel", True, lo=1, hi=16),
                      "realism_distortion": Key("vec", "k1 k2 p1 p2 k3 applied with realism",
                                                n=5, lo=-10, hi=10),
                  })),
    "render": Key("table", "Mitsuba sampling and the frame rate", True, sub=Table({
        "spp": Key(_I, "samples per pixel", True, lo=1, hi=4096),
        "reflection_spp": Key(_I, "samples per pixel of the reflection pass", True, lo=1,
                              hi=4096),
        "reflection_bands": Key(_I, "height bands of the diffusion model", True, lo=2, hi=64),
        "fps": Key(_N, "camera frame rate (frames/s)", True, lo=0.1, hi=1000),
    })),
}, doc="A rig may start with `extends = \"other.toml\"` (relative path) and override tables.")

_POSE = Table({"x": Key(_N, "desk x (m)", True, lo=-10, hi=10),
               "y": Key(_N, "desk y (m)", True, lo=-10, hi=10),
               "yaw": Key(_N, "turn (deg, counter-clockwise)", lo=-1e4, hi=1e4),
               "z": Key(_N, "lift above the glass (m)", lo=-1, hi=10)})
_ARM_POSE = Table({
    "shoulder": Key("vec", "shoulder position (m)", True, n=3, lo=-10, hi=10),
    "hand": Key(_S, "hand shape", choices=("point", "flat", "fist")),
    **{a: Key(_N, f"{a} (deg)", lo=-360, hi=360)
       for a in ("yaw", "pitch", "elbow", "wrist_pitch", "wrist_yaw", "roll")},
})
_LIGHTS = Table({"ceiling": Key("ints", "ceiling light index, or a list of them", lo=0,
                                hi=255),
                 "under": Key(_B, "the under-desk illuminators"),
                 "side": Key(_B, "the side spot light")})
_TARGET_POSE = Table({k: Key(_N, f"{k} ({'m' if k in 'xyz' else 'deg'})", lo=-1e4, hi=1e4)
                      for k in ("x", "y", "z", "yaw", "pitch", "roll")})

#: ``scenes/scenarios/*.toml``: timed events on the twin.
SCENARIO = Table({
    "name": Key(_S, "the scenario's name (default: file stem)"),
    "rig": Key(_S, "rig file, relative to the scenario", default="../rigs/reference.toml"),
    "duration": Key(_N, "length (s)", True, lo=1e-6, hi=86400),
    "seed": Key(_I, "seed of the sensor noise", lo=0, hi=2**63 - 1, default=0),
    "realism": Key(_B, "sensor noise, vignetting and distortion on", default=True),
    "fps": Key(_N, "frame rate (frames/s), overrides the rig's", lo=0.1, hi=1000),
    "objects": Key("tables", "objects on the desk", sub=Table({
        "id": Key(_S, "instance id, used by events", True),
        "mesh": Key(_S, "a library name (scenes/objects) or a mesh file path (any format "
                        "trimesh reads: PLY, OBJ, STL, OFF, GLB/glTF, ...)", True),
        "units": Key(_S, "a mesh file's length unit (mesh files only)", default="m",
                     choices=("m", "cm", "mm", "in", "ft")),
        "origin": Key(_S, "a mesh file's object frame: 'file' keeps its origin (its z = 0 "
                      "rests on the glass), 'base_centre' centres its footprint and puts its "
                      "lowest point on the glass (mesh files only)", default="file",
                      choices=("file", "base_centre"))})),
    "arms": Key("tables", "arms", sub=Table({"id": Key(_S, "arm id", True)})),
    "targets": Key("tables", "calibration targets (printed boards the twin can place)",
                   sub=Table({"id": Key(_S, "target id", True),
                              "pattern": Key(_S, "what is printed", choices=("chessboard",
                                                                             "white")),
                              "squares": Key("vec", "chessboard [cols, rows] of squares", n=2,
                                             lo=3, hi=64),
                              "square": Key(_N, "chessboard square side (m)", lo=1e-3, hi=1),
                              "size": Key("vec", "white card [width, height] (m)", n=2,
                                          lo=1e-3, hi=10)})),
    "events": Key("tables", "what happens when", sub=Table({
        "t": Key(_N, "time (s), within [0, duration]", True, lo=0, hi=86400),
        "lights": Key("table", "lights on from t (all others off)", sub=_LIGHTS),
        "object": Key(_S, "an [[objects]] id"),
        "arm": Key(_S, "an [[arms]] id"),
        "target": Key(_S, "a [[targets]] id"),
        "place": Key("table", "appear at (object: x, y, yaw, z; target: x..roll)"),
        "move": Key("table", "move linearly from the previous keyframe", sub=_POSE),
        "remove": Key(_B, "leave the desk"),
        "pose": Key("table", "arm pose (angles in degrees)", sub=_ARM_POSE),
        "jump": Key(_B, "cut to the pose instead of interpolating"),
    })),
})
#: Object ``place`` tables (a target's place uses :data:`TARGET_POSE`).
OBJECT_POSE, TARGET_POSE = _POSE, _TARGET_POSE

#: ``calibration/calibration.json``: the index of a calibration folder.
CALIBRATION = Table({
    "format": Key(_S, "always \"pwb-calibration\"", True, choices=("pwb-calibration",)),
    "version": Key(_I, "format version (1)", True, lo=1, hi=1),
    "rig": Key(_S, "the rig file it was made on"),
    "sections": Key("table", "one entry per stage: {data: {...}, arrays: [names]}", True,
                    sub=Table(open=True)),
})
CALIBRATION_SECTION = Table({
    "data": Key("table", "JSON values of the stage (camera model, homography, ...)"),
    "arrays": Key("any", "names of the arrays in <section>.npz"),
})

#: ``calibration/objects.json``: the learned object library.
OBJECTS = Table({
    "format": Key(_S, "always \"pwb-objects\"", True, choices=("pwb-objects",)),
    "version": Key(_I, "format version (1)", True, lo=1, hi=1),
    "objects": Key("table", "NAME: {templates, area, hole_area, ref_offset, fold, "
                   "moment_index, moment}", True, sub=Table(open=True)),
    "class_ids": Key("table", "NAME: TUIO class id, given when first learned and kept",
                     sub=Table(open=True)),
})

def _focal_positive(K) -> str | None:
    return None if K[0][0] > 0 and K[1][1] > 0 else (
        f"focal lengths K[0][0] = {K[0][0]} and K[1][1] = {K[1][1]} must be positive")


def _rigid_last_row(T) -> str | None:
    return None if T[3] == [0, 0, 0, 1] else f"last row must be [0, 0, 0, 1], got {T[3]}"


#: A camera model as pwb stores it (``CameraModel.to_dict()``, :mod:`pwb.types`).
CAMERA_MODEL = Table({
    "name": Key(_S, "the camera's name"),
    "K": Key("matrix", "intrinsics (px), pixel-centre convention", True, shape=(3, 3),
             lo=-1e7, hi=1e7, rule=_focal_positive),
    "dist": Key("vec", "OpenCV distortion k1 k2 p1 p2 [k3 [k4 k5 k6 [s1..s4 [tx ty]]]]", True,
                lengths=(4, 5, 8, 12, 14), lo=-1e4, hi=1e4),
    "T_world_cam": Key("matrix", "camera pose in the world (m), OpenCV camera axes", True,
                       shape=(4, 4), lo=-1e4, hi=1e4, rule=_rigid_last_row),
    "width": Key(_I, "image width (px)", True, lo=1, hi=MAX_RESOLUTION),
    "height": Key(_I, "image height (px)", True, lo=1, hi=MAX_RESOLUTION),
})

#: ``DIR/meta.json`` of a recording (``pwb render``, ``pwb run --record``); read and checked
#: by :func:`read_recording_meta`.
RECORDING = Table({
    "format": Key(_S, "always \"pwb-recording\"", True, choices=("pwb-recording",)),
    "version": Key(_I, "format version (1)", True, lo=1, hi=1),
    "cameras": Key("map", "one camera model per recorded camera, by name (its folder)",
                   True, sub=CAMERA_MODEL),
    "source": Key(_S, "backend URL the frames came from"),
    "rig": Key(_S, "the rig file, a path (null: none)", nullable=True),
    "bit_depth": Key(_I, "PNG depth: 8 or 16", True, lo=8, hi=16,
                     rule=lambda b: None if b in (8, 16) else f"must be 8 or 16, got {b}"),
}, doc="Camera names are folder names inside `DIR` (not `truth`, no `/`).")
#: One line of ``DIR/<camera>/frames.jsonl``: a frame whose files are all in place.
RECORDING_FRAME = Table({
    "index": Key(_I, "position in the recording, contiguous from 0", True, lo=0,
                 hi=2**63 - 1),
    "timestamp": Key(_N, "exposure time (s), increasing", True, lo=-1e12, hi=1e12),
    "file": Key(_S, "the PNG beside frames.jsonl (NNNNNN.png)", True),
    "source_index": Key(_I, "Frame.index the backend gave it", lo=-(2**63), hi=2**63 - 1),
}, doc="One JSON object a line, appended once the frame's files are in place (a write "
       "that fails leaves no line cut short); a reader skips a last line cut short by a "
       "crash.")
RECORDING_FIX = "re-record it (`pwb render SCENARIO --out DIR` or `pwb run --record DIR`)"
_MAKE_RECORDING = "make one with `pwb render SCENARIO --out DIR`"


def read_recording_meta(folder: str | Path) -> dict:
    """Read and check ``DIR/meta.json`` of a recording against :data:`RECORDING`.

    Returns
    -------
    dict
        The parsed ``meta.json``: every camera model well-formed (3x3 ``K`` with positive
        focal lengths, 4x4 ``T_world_cam``, finite), ``bit_depth`` 8 or 16.

    Raises
    ------
    ConfigError
        The folder is missing or holds no ``meta.json``; the file is unreadable, not JSON,
        another format or version, or a field is wrong (the message names the field).
    """
    folder = Path(folder)
    path = folder / "meta.json"
    if not folder.is_dir():
        raise ConfigError(folder, "<folder>", "does not exist",
                          f"give a recording folder (replay:DIR), or {_MAKE_RECORDING}")
    if not path.is_file():
        raise ConfigError(folder, "meta.json", "is missing: this is not a pwb recording",
                          f"give a recording folder, or {_MAKE_RECORDING}")
    meta = read_json(path, kind="a recording index", fix=RECORDING_FIX)
    if not isinstance(meta, dict):
        raise ConfigError(path, "<root>", f"must be a JSON object, got {type(meta).__name__}",
                          RECORDING_FIX)
    if meta.get("format") != "pwb-recording":
        raise ConfigError(path, "format", f"is {meta.get('format')!r}, expected "
                          "'pwb-recording': this is not a pwb recording", _MAKE_RECORDING)
    if meta.get("version") != 1:
        raise ConfigError(path, "version", f"is recording version {meta.get('version')!r}, "
                          "this pwb reads version 1", "re-record it with this pwb")
    check(meta, RECORDING, path, fix=RECORDING_FIX)
    for name in meta["cameras"]:
        if name in ("", ".", "..", "truth") or "/" in name or "\\" in name:
            raise ConfigError(path, "cameras", f"camera name {name!r} is not a folder name "
                              "inside the recording", RECORDING_FIX)
    return meta

#: Every format, for :func:`markdown`: (title, file, table).
FORMATS = (("Rig", "scenes/rigs/*.toml", RIG),
           ("Scenario", "scenes/scenarios/*.toml", SCENARIO),
           ("Calibration index", "calibration/calibration.json", CALIBRATION),
           ("Object library", "calibration/objects.json", OBJECTS),
           ("Recording index", "DIR/meta.json", RECORDING),
           ("Recording frame list", "DIR/<camera>/frames.jsonl", RECORDING_FRAME))


def _rows(table: Table, prefix: str) -> list[str]:
    out = []
    for name, k in table.keys.items():
        full = f"{prefix}{name}"
        if k.kind == "table" and k.sub is not None and k.sub.keys:
            out.append(f"| `[{full}]` | table | {'yes' if k.required else ''} | | {k.doc} |")
            out += _rows(k.sub, f"{full}.")
            continue
        if k.kind == "map" and k.sub is not None:
            out.append(f"| `[{full}]` | table of names | {'yes' if k.required else ''} | "
                       f"| {k.doc} |")
            out += _rows(k.sub, f"{full}.NAME.")
            continue
        if k.kind == "tables" and k.sub is not None:
            out.append(f"| `[[{full}]]` | list of tables | {'yes' if k.required else ''} | "
                       f"| {k.doc} |")
            out += _rows(k.sub, f"{full}[].")
            continue
        kind = {"vec": f"{'/'.join(map(str, k.lengths or (k.n,)))} numbers",
                "matrix": f"{k.shape[0]}x{k.shape[1]} numbers" if k.shape else "matrix"
                }.get(k.kind, k.kind)
        if k.nullable:
            kind += " or null"
        rng = "" if k.lo is None and k.hi is None else f"{k.lo} .. {k.hi}"
        if k.choices:
            rng = ", ".join(f"`{c}`" for c in k.choices)
        if k.default is not None:
            rng += f" (default {k.default})"
        out.append(f"| `{full}` | {kind} | {'yes' if k.required else ''} | {rng} | {k.doc} |")
    return out


def markdown() -> str:
    """``docs/formats.md``: every format's keys, types, ranges and meaning."""
    out = ["# File formats", "",
           "Written from `pwb/schema.py` by `python scripts/gen_formats.py`; do not edit by "
           "hand. Every file is checked against its table where it enters: types (a bool is "
           "never a number, an integer field refuses 7.9), finite numbers only (no nan or "
           "inf), ranges, required keys; unknown keys are refused with the nearest known "
           "key suggested. References between files (a light index against the rig's "
           "lights, an event's object against `[[objects]]`) are checked by the loaders.", ""]
    for title, where, table in FORMATS:
        out += [f"## {title}: `{where}`", ""]
        if table.doc:
            out += [table.doc, ""]
        out += ["| key | type | required | range | meaning |", "| --- | --- | --- | --- | --- |"]
        out += _rows(table, "")
        out.append("")
    return "\n".join(out)
