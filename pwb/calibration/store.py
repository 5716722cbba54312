"""The calibration file: a versioned folder the pipeline loads at start.

Layout of a calibration folder (default ``calibration/`` in the working directory)::

    calibration.json     {"format": "pwb-calibration", "version": 1, "rig": ...,
                          "sections": {"under": {...}, "side": {...}, "lights": {...}}}
    <section>.npz        the section's arrays (background and white images, ...)

Each stage owns a section: ``under`` (issue 3: camera model, desk homography, background
and white images), ``side`` (pointing: the side camera's model), ``lights`` (reconstruction:
refined ceiling light positions). A section is a JSON-able dict plus named arrays. Files are
written atomically; a calibration made at another resolution is refused with the fix.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pwb.errors import ConfigError
from pwb.recording import atomic_write_bytes, atomic_write_json
from pwb.types import CameraModel

FORMAT = "pwb-calibration"
VERSION = 1
META = "calibration.json"
REDO = ("re-run `pwb calibrate` (and `pwb calibrate-side`, `pwb calibrate-lights` for "
        "those sections)")
#: Largest image side a calibration array may have (px); the schema's camera limit.
_MAX_SIDE = 8192


def _camera_model(d, path, where: str) -> CameraModel:
    """A CameraModel from a stored dict; ConfigError for a wrong shape or a non-finite value."""
    if not isinstance(d, dict):
        raise ConfigError(path, where, f"must be a camera model table, got {d!r:.60}", REDO)
    try:
        m = CameraModel.from_dict(d)
    except (KeyError, TypeError, ValueError) as e:
        raise ConfigError(path, where, f"is not a camera model ({e!r:.80})", REDO) from None
    K, dist, T = np.asarray(m.K), np.asarray(m.dist), np.asarray(m.T_world_cam)
    if K.shape != (3, 3) or T.shape != (4, 4) or dist.ndim != 1 or not 4 <= dist.size <= 14:
        raise ConfigError(path, where, f"has K {K.shape}, dist {dist.shape}, T_world_cam "
                          f"{T.shape}; expected (3, 3), (5,), (4, 4)", REDO)
    if not (np.all(np.isfinite(K)) and np.all(np.isfinite(dist)) and np.all(np.isfinite(T))):
        raise ConfigError(path, where, "has NaN or infinite values in K, dist or T_world_cam",
                          REDO)
    if not (K[0, 0] > 0 and K[1, 1] > 0 and 0 < m.width <= _MAX_SIDE
            and 0 < m.height <= _MAX_SIDE):
        raise ConfigError(path, where, f"has focal lengths {K[0, 0]}, {K[1, 1]} and size "
                          f"{m.width}x{m.height}; both must be positive", REDO)
    return m


def _check_data(d, path, where: str) -> None:
    """Camera models and homographies anywhere in a section's data must be well-formed."""
    if isinstance(d, dict):
        if "K" in d and "T_world_cam" in d:
            _camera_model(d, path, where)
            return
        for k, v in d.items():
            if k == "homography":
                try:
                    H = np.asarray(v, float)
                except (TypeError, ValueError):
                    H = None
                if H is None or H.shape != (3, 3) or not np.all(np.isfinite(H)):
                    raise ConfigError(path, f"{where}.{k}", "must be a finite 3x3 matrix", REDO)
            else:
                _check_data(v, path, f"{where}.{k}")


@dataclass
class Section:
    """One stage's calibration: JSON-able ``data`` and named ``arrays``."""

    data: dict[str, Any] = field(default_factory=dict)
    arrays: dict[str, np.ndarray] = field(default_factory=dict)

    def camera_model(self, key: str = "model", *, path="<calibration>") -> CameraModel:
        """The :class:`CameraModel` stored under ``data[key]`` (checked: shapes, finite)."""
        if key not in self.data:
            raise ConfigError(path, key, "camera model is missing", REDO)
        return _camera_model(self.data[key], path, key)


@dataclass
class Calibration:
    """All sections of one rig's calibration."""

    rig: str = ""
    sections: dict[str, Section] = field(default_factory=dict)

    def section(self, name: str, *, path: str | Path = "<calibration>") -> Section:
        """The named section; ConfigError naming the command that makes it when missing."""
        if name not in self.sections:
            raise ConfigError(path, f"sections.{name}", "is missing",
                              f"run `pwb calibrate` (it writes the {name!r} section) first")
        return self.sections[name]


def save_calibration(folder: str | Path, cal: Calibration) -> Path:
    """Write every section's arrays, then the JSON index (atomically, in that order; locked)."""
    from pwb.locks import check_writable, file_lock

    folder = Path(folder)
    check_writable(folder, "calibration")
    with file_lock(folder / META, what="the calibration"):
        return _save(folder, cal)


def _save(folder: Path, cal: Calibration) -> Path:
    from pwb.locks import clean_stray_tmp

    for name, sec in cal.sections.items():
        clean_stray_tmp(folder / f"{name}.npz")
        if sec.arrays:
            buf = io.BytesIO()
            np.savez_compressed(buf, **sec.arrays)
            atomic_write_bytes(folder / f"{name}.npz", buf.getvalue())
    meta = {"format": FORMAT, "version": VERSION, "rig": cal.rig,
            "sections": {n: {"data": s.data, "arrays": sorted(s.arrays)}
                         for n, s in cal.sections.items()}}
    atomic_write_json(folder / META, meta)
    return folder / META


def update_section(folder: str | Path, name: str, section: Section, rig: str = "") -> Path:
    """Replace one section of a calibration folder, keeping the others (under the lock).

    Two calibrations at once (``pwb calibrate`` and ``pwb calibrate-side``) queue on the
    folder's lock, so neither loses the other's section.
    """
    from pwb.locks import check_writable, file_lock

    folder = Path(folder)
    check_writable(folder, "calibration")
    with file_lock(folder / META, what="the calibration"):
        cal = load_calibration(folder) if (folder / META).is_file() else Calibration(rig)
        cal.sections[name] = section
        cal.rig = cal.rig or rig
        return _save(folder, cal)


def load_calibration(folder: str | Path) -> Calibration:
    """Read a calibration folder.

    Raises
    ------
    ConfigError
        Missing folder or index, another format or version, a missing arrays file.
    """
    from pwb import schema

    folder = Path(folder)
    path = folder / META
    if not path.is_file():
        raise ConfigError(path, "<file>", "no calibration here",
                          "run `pwb calibrate --out " + str(folder) + "` first")
    meta = schema.read_json(path, kind="a calibration index", fix=REDO + "; the file is damaged")
    if not isinstance(meta, dict):
        raise ConfigError(path, "<root>", f"must be a JSON object, got {type(meta).__name__}",
                          REDO)
    if meta.get("format") != FORMAT or meta.get("version") != VERSION:
        raise ConfigError(path, "format/version",
                          f"is {meta.get('format')!r} v{meta.get('version')}, this pwb reads "
                          f"{FORMAT!r} v{VERSION}", "re-run `pwb calibrate` with this version")
    schema.check(meta, schema.CALIBRATION, path, fix=REDO)
    cal = Calibration(str(meta.get("rig", "")))
    for name, s in meta["sections"].items():
        where = f"sections.{name}"
        schema.check(s, schema.CALIBRATION_SECTION, path, where, fix=REDO)
        names = s.get("arrays") or []
        if not (isinstance(names, list) and all(isinstance(n, str) for n in names)):
            raise ConfigError(path, f"{where}.arrays", "must be a list of array names", REDO)
        data = s.get("data", {})
        _check_data(data, path, f"{where}.data")
        cal.sections[name] = Section(data, _load_arrays(folder / f"{name}.npz", name, names))
    return cal


def _load_arrays(npz: Path, section: str, names: list[str]) -> dict[str, np.ndarray]:
    """The named arrays of ``npz``: present, numeric, finite, of image size at most."""
    import zipfile

    if not names:
        return {}
    if not npz.is_file():
        raise ConfigError(npz, "<file>", f"arrays of section {section!r} are missing", REDO)
    arrays = {}
    try:
        with np.load(npz, allow_pickle=False) as z:
            for k in names:
                if k not in z.files:
                    raise ConfigError(npz, k, f"array is missing (the file has {z.files})", REDO)
                arrays[k] = z[k]
    except ConfigError:
        raise
    except (zipfile.BadZipFile, ValueError, OSError, EOFError, KeyError) as e:
        raise ConfigError(npz, "<file>", f"is damaged or not a pwb calibration ({e!r:.80})",
                          REDO) from None
    for k, a in arrays.items():
        if a.dtype.kind not in "fiub" or a.ndim > 3 or any(n > _MAX_SIDE for n in a.shape):
            raise ConfigError(npz, k, f"is a {a.dtype} array of shape {a.shape}, not a "
                              "calibration array", REDO)
        if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
            raise ConfigError(npz, k, "has NaN or infinite values", REDO)
    return arrays


def check_resolution(section: Section, width: int, height: int, *, path="<calibration>",
                     key: str = "model") -> None:
    """Refuse a calibration made at another resolution, with the fix."""
    m = section.data.get(key, {})
    if (m.get("width"), m.get("height")) != (width, height):
        raise ConfigError(path, f"{key}.width/height",
                          f"calibration is {m.get('width')}x{m.get('height')}, the camera "
                          f"delivers {width}x{height}", "re-run `pwb calibrate` at this resolution")
