"""The object library: shapes learned by showing each object to the camera, saved as JSON.

Stage: tracking, recognition models. ``pwb learn NAME`` shows an object (on the twin, a
scenario that places it) and :func:`learn_model` turns the views into an
:class:`ObjectModel`:

- **The object's frame** is the way it lay in the *first* view: angle 0 is that
  orientation, and its **reference point** (the position the pipeline reports) is the
  centre of the footprint's axis-aligned bounding box in that view, stored as an offset
  from the blob's area centroid in the object frame. (Shown as the twin's library files
  are built, at yaw 0, this is exactly the twin's object origin.)
- **Templates**: the radial signature of every view, turned back into the object frame;
  online refinement (:mod:`pwb.tracking.recognition`) appends the uncertain ones.
- **Symmetry**: the footprint's own rotational symmetry, found from the first template's
  self-match under cyclic shifts: ``fold = 0`` for a round footprint (no orientation),
  ``n`` when it repeats every ``2 pi / n``. The reported angle is modulo ``2 pi / fold``.
- **Orientation moment**: the complex moment (of rotation order ``m``, a multiple of
  ``fold``) whose phase gives the angle best; its value in the object frame.

File format (``objects.json``, schema :data:`pwb.schema.OBJECTS`)::

    {"format": "pwb-objects", "version": 1, "objects": {NAME: {"templates": [[72 floats]],
     "area": m2, "hole_area": m2, "ref_offset": [x, y], "fold": n, "moment_index": i,
     "moment": [re, im]}}, "class_ids": {NAME: id}}

``class_ids`` are the TUIO class ids: given once, when an object is first learned (the
next free id), and kept, so learning another object never renumbers the others for the
clients. A file without them (older pwb) gets the alphabetical positions, as before.
:meth:`ObjectLibrary.update` is the read-modify-write of the file under a lock, so two
``pwb learn`` at once both land.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pwb.config import OBJECTS
from pwb.errors import ConfigError
from pwb.recording import atomic_write_bytes
from pwb.tracking.model import ObjectModel
from pwb.tracking.pose import estimate_angle
from pwb.tracking.signature import (
    MOMENT_M,
    MOMENT_ORDERS,
    Shape,
    best_shift,
    cyclic_costs,
    radial_signature,
)

log = logging.getLogger(__name__)

FORMAT, VERSION = "pwb-objects", 1
#: Folds tried for a footprint's symmetry (divisors of 72 up to 8).
_FOLDS = (8, 6, 4, 3, 2)
#: A moment is usable for the angle when ``m |c| / A^((p+q+2)/2)`` exceeds this.
MOMENT_MIN = 0.004


@dataclass
class ObjectLibrary:
    """All learned objects, by name, and their stable TUIO class ids."""

    models: dict[str, ObjectModel] = field(default_factory=dict)
    class_ids: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for n in sorted(self.models):
            self._give_id(n)

    @property
    def names(self) -> list[str]:
        return sorted(self.models)

    def _give_id(self, name: str) -> None:
        if name not in self.class_ids:
            self.class_ids[name] = max(self.class_ids.values(), default=-1) + 1

    def add(self, model: ObjectModel) -> None:
        """Add or replace a model; a new name gets the next free class id, kept forever."""
        self.models[model.name] = model
        self._give_id(model.name)

    def save(self, path: str | Path) -> Path:
        """Write the library atomically as JSON (see :meth:`update` for read-modify-write)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        data = {"format": FORMAT, "version": VERSION,
                "objects": {n: m.to_dict() for n, m in sorted(self.models.items())},
                "class_ids": {n: int(self.class_ids[n]) for n in sorted(self.models)}}
        atomic_write_bytes(path, json.dumps(data, allow_nan=False).encode())
        return path

    @classmethod
    def update(cls, path: str | Path, change) -> ObjectLibrary:
        """Load (or start) the library at ``path``, ``change(library)``, save: under a lock.

        Two writers at once (two ``pwb learn``) queue; neither loses the other's object.
        """
        from pwb.locks import file_lock

        path = Path(path)
        with file_lock(path, what="the object library"):
            lib = cls.load(path) if path.is_file() else cls()
            change(lib)
            lib.save(path)
        return lib

    @classmethod
    def load(cls, path: str | Path) -> ObjectLibrary:
        """Read and check a library file; ConfigError naming the object and field, with the fix."""
        from pwb import schema

        path = Path(path)
        fix = "re-learn the objects with `pwb learn NAME` (or delete the file)"
        if not path.is_file():
            raise ConfigError(path, "<file>", "no object library here",
                              "run `pwb learn NAME` for each object first")
        data = schema.read_json(path, kind="an object library", fix=fix)
        if not isinstance(data, dict):
            raise ConfigError(path, "<root>", f"must be a JSON object, got {type(data).__name__}",
                              fix)
        if data.get("format") != FORMAT or data.get("version") != VERSION:
            raise ConfigError(path, "format/version", f"is {data.get('format')!r} "
                              f"v{data.get('version')}", fix)
        schema.check(data, schema.OBJECTS, path, fix=fix)
        models = {}
        for n, d in data["objects"].items():
            try:
                m = ObjectModel.from_dict(n, d)
                ok = (m.templates.ndim == 2 and m.templates.size > 0
                      and np.all(np.isfinite(m.templates)) and m.ref_offset.shape == (2,)
                      and np.all(np.isfinite(m.ref_offset)) and np.isfinite(m.area)
                      and m.area > 0)
            except (KeyError, TypeError, ValueError, IndexError, AttributeError) as e:
                raise ConfigError(path, f"objects.{n}", f"is not a learned model ({e!r:.80})",
                                  fix) from None
            if not ok:
                raise ConfigError(path, f"objects.{n}", "has empty, misshapen or non-finite "
                                  "templates, reference point or area", fix)
            models[n] = m
        ids = data.get("class_ids", {})
        if not isinstance(ids, dict) or not all(
                isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in ids.values()
        ) or len(set(ids.values())) != len(ids):
            raise ConfigError(path, "class_ids", "must map names to distinct integers >= 0",
                              fix)
        return cls(models, {n: ids[n] for n in ids if n in models})


def footprint_fold(sig: np.ndarray) -> int:
    """Rotational symmetry of a signature: 0 round, n-fold, or 1 (none)."""
    cost = cyclic_costs(sig, sig[None, :])[:, 0]
    rms = np.sqrt(np.maximum(cost, 0.0))
    tol = OBJECTS.symmetry_rms_m
    n = len(sig)
    if rms[1:].max() < tol:
        return 0
    for f in _FOLDS:
        if n % f == 0 and all(rms[k * n // f] < tol for k in range(1, f)):
            return f
    return 1


def moment_strength(shape: Shape) -> np.ndarray:
    """(4,) ``m |c_pq| / A^((p+q+2)/2)`` of each orientation moment."""
    pq = np.array([p + q for p, q in MOMENT_ORDERS])
    return MOMENT_M * np.abs(shape.moments) / shape.area ** ((pq + 2) / 2)


def learn_model(name: str, shapes: list[Shape]) -> ObjectModel:
    """Build an :class:`ObjectModel` from views of one object.

    Parameters
    ----------
    name : str
    shapes : list of Shape
        Views of the object alone on the desk; the first defines its frame (see the module
        header), the others (any position and rotation) add templates.

    Raises
    ------
    ValueError
        No views.
    """
    if not shapes:
        raise ValueError("learn_model needs at least one view of the object")
    first = shapes[0]
    fold = footprint_fold(first.signature)
    strength = moment_strength(first)
    usable = [i for i in range(len(MOMENT_ORDERS))
              if fold > 0 and MOMENT_M[i] % max(fold, 1) == 0 and strength[i] > MOMENT_MIN]
    mi = max(usable, key=lambda i: strength[i]) if usable else -1
    model = ObjectModel(name, first.signature[None, :].copy(), first.area, first.hole_area,
                        first.bbox_centre - first.centroid, fold, mi,
                        complex(first.moments[mi]) if mi >= 0 else 0j)
    for s in shapes[1:]:
        cost = cyclic_costs(s.signature, model.templates[:1])[:, 0]
        _, coarse = best_shift(cost)
        angle = estimate_angle(s, model, coarse)
        sig = radial_signature(s.outer_desk, s.centroid, offset=angle)
        model.templates = np.vstack([model.templates, sig[None, :]])
    model.area = float(np.median([s.area for s in shapes]))
    model.hole_area = float(np.median([s.hole_area for s in shapes]))
    log.info("learned %s: %d views, fold %d, moment %d", name, len(shapes), fold, mi)
    return model
