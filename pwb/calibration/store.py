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
import json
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


@dataclass
class Section:
    """One stage's calibration: JSON-able ``data`` and named ``arrays``."""

    data: dict[str, Any] = field(default_factory=dict)
    arrays: dict[str, np.ndarray] = field(default_factory=dict)

    def camera_model(self, key: str = "model") -> CameraModel:
        """The :class:`CameraModel` stored under ``data[key]``."""
        return CameraModel.from_dict(self.data[key])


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
    """Write every section's arrays, then the JSON index (atomically, in that order)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for name, sec in cal.sections.items():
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
    """Replace one section of a calibration folder, keeping the others."""
    folder = Path(folder)
    cal = load_calibration(folder) if (folder / META).is_file() else Calibration(rig)
    cal.sections[name] = section
    cal.rig = cal.rig or rig
    return save_calibration(folder, cal)


def load_calibration(folder: str | Path) -> Calibration:
    """Read a calibration folder.

    Raises
    ------
    ConfigError
        Missing folder or index, another format or version, a missing arrays file.
    """
    folder = Path(folder)
    path = folder / META
    if not path.is_file():
        raise ConfigError(path, "<file>", "no calibration here",
                          "run `pwb calibrate --out " + str(folder) + "` first")
    try:
        meta = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ConfigError(path, "<syntax>", f"is not valid JSON ({e})",
                          "re-run `pwb calibrate`; the file is damaged") from None
    if meta.get("format") != FORMAT or meta.get("version") != VERSION:
        raise ConfigError(path, "format/version",
                          f"is {meta.get('format')!r} v{meta.get('version')}, this pwb reads "
                          f"{FORMAT!r} v{VERSION}", "re-run `pwb calibrate` with this version")
    cal = Calibration(meta.get("rig", ""))
    for name, s in meta.get("sections", {}).items():
        arrays = {}
        if s.get("arrays"):
            npz = folder / f"{name}.npz"
            if not npz.is_file():
                raise ConfigError(npz, "<file>", f"arrays of section {name!r} are missing",
                                  "re-run `pwb calibrate`")
            with np.load(npz) as z:
                arrays = {k: z[k] for k in s["arrays"]}
        cal.sections[name] = Section(s.get("data", {}), arrays)
    return cal


def check_resolution(section: Section, width: int, height: int, *, path="<calibration>",
                     key: str = "model") -> None:
    """Refuse a calibration made at another resolution, with the fix."""
    m = section.data.get(key, {})
    if (m.get("width"), m.get("height")) != (width, height):
        raise ConfigError(path, f"{key}.width/height",
                          f"calibration is {m.get('width')}x{m.get('height')}, the camera "
                          f"delivers {width}x{height}", "re-run `pwb calibrate` at this resolution")
