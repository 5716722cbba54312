"""One learned object's model: its templates, symmetry and orientation moment.

Stage: tracking, recognition models. :class:`ObjectModel` is the record that learning
(:func:`pwb.tracking.library.learn_model`) builds, the library file
(:class:`pwb.tracking.library.ObjectLibrary`) stores, and recognition
(:mod:`pwb.tracking.recognition`) and pose (:mod:`pwb.tracking.pose`) read. Its frame and
fields are explained in :mod:`pwb.tracking.library`. A leaf: it imports no other tracking
module.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pwb.config import OBJECTS


@dataclass
class ObjectModel:
    """One learned object.

    Attributes
    ----------
    name : str
    templates : (K, D) float64
        Radial signatures in the object frame (m).
    area, hole_area : float
        Footprint area without holes, and of the holes (m^2).
    ref_offset : (2,) float64
        Reference point minus area centroid, object frame (m).
    fold : int
        0 round, 1 none, n: the footprint repeats every ``2 pi / n``.
    moment_index : int
        Index into ``MOMENT_ORDERS`` of the orientation moment, -1 for none.
    moment : complex
        That moment in the object frame.
    """

    name: str
    templates: np.ndarray
    area: float
    hole_area: float
    ref_offset: np.ndarray
    fold: int = 1
    moment_index: int = -1
    moment: complex = 0j
    learned: int = 0  # templates added online
    detail: float = 0.0  # signature change under half a direction step (m), detail_of

    @property
    def hole_radius(self) -> float:
        return float(np.sqrt(self.hole_area / np.pi))

    @property
    def has_angle(self) -> bool:
        return self.fold != 0

    def period(self) -> float:
        """Angle period (rad): ``2 pi / fold`` (``2 pi`` when round or asymmetric)."""
        return 2 * np.pi / max(self.fold, 1)

    def add_template(self, sig_obj: np.ndarray) -> None:
        """Online refinement: remember a signature (object frame) that caused doubt."""
        if len(self.templates) >= OBJECTS.max_templates:
            # keep the first (learned) template, replace the oldest online one
            keep = max(1, len(self.templates) - self.learned)
            self.templates = np.vstack([self.templates[:keep], self.templates[keep + 1:]])
            self.learned -= 1
        self.templates = np.vstack([self.templates, sig_obj[None, :]])
        self.learned += 1

    def to_dict(self) -> dict:
        return {"templates": np.round(self.templates, 7).tolist(), "area": self.area,
                "hole_area": self.hole_area, "ref_offset": self.ref_offset.tolist(),
                "fold": self.fold, "moment_index": self.moment_index,
                "moment": [self.moment.real, self.moment.imag], "detail": self.detail}

    @classmethod
    def from_dict(cls, name: str, d: dict) -> ObjectModel:
        return cls(name, np.asarray(d["templates"], float), float(d["area"]),
                   float(d["hole_area"]), np.asarray(d["ref_offset"], float), int(d["fold"]),
                   int(d["moment_index"]), complex(*d["moment"]),
                   detail=float(d.get("detail", 0.0)))
