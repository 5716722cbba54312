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

File format (``objects.json``)::

    {"format": "pwb-objects", "version": 1, "objects": {NAME: {"templates": [[72 floats]],
     "area": m2, "hole_area": m2, "ref_offset": [x, y], "fold": n, "moment_index": i,
     "moment": [re, im]}}}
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
    """All learned objects, by name."""

    models: dict[str, ObjectModel] = field(default_factory=dict)

    @property
    def names(self) -> list[str]:
        return sorted(self.models)

    def add(self, model: ObjectModel) -> None:
        self.models[model.name] = model

    def save(self, path: str | Path) -> Path:
        """Write the library atomically as JSON."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        data = {"format": FORMAT, "version": VERSION,
                "objects": {n: m.to_dict() for n, m in sorted(self.models.items())}}
        atomic_write_bytes(path, json.dumps(data).encode())
        return path

    @classmethod
    def load(cls, path: str | Path) -> ObjectLibrary:
        """Read a library file; ConfigError saying to run ``pwb learn`` when missing."""
        path = Path(path)
        if not path.is_file():
            raise ConfigError(path, "<file>", "no object library here",
                              "run `pwb learn NAME` for each object first")
        try:
            data = json.loads(path.read_text())
        except json.JSONDecodeError as e:
            raise ConfigError(path, "<syntax>", f"is not valid JSON ({e})",
                              "re-learn the objects with `pwb learn`") from None
        if data.get("format") != FORMAT or data.get("version") != VERSION:
            raise ConfigError(path, "format/version", f"is {data.get('format')!r} "
                              f"v{data.get('version')}", "re-learn the objects with `pwb learn`")
        return cls({n: ObjectModel.from_dict(n, d) for n, d in data["objects"].items()})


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
