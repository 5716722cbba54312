"""Stability of a reflection: has the object been set down yet?

Stage: tracking. While an object is being set down it reflects enough to be tracked but
not enough to be recognised (it is lifted, so its reflection is blurred and dim). The
paper tracks the change in size and mean intensity of each reflection and recognises the
object once both have settled; :class:`Stability` does that over a short window.
"""

from __future__ import annotations

from collections import deque

from pwb.config import OBJECTS


class Stability:
    """Settled when area and mean intensity vary by less than their tolerances.

    Parameters
    ----------
    frames : int
        Consecutive frames that must agree.
    area_tol, intensity_tol : float
        Largest relative spread ``(max - min) / max`` over the window.
    """

    def __init__(self, frames: int = OBJECTS.stable_frames,
                 area_tol: float = OBJECTS.stable_area_tol,
                 intensity_tol: float = OBJECTS.stable_intensity_tol):
        self.area: deque[float] = deque(maxlen=frames)
        self.intensity: deque[float] = deque(maxlen=frames)
        self.area_tol, self.intensity_tol = area_tol, intensity_tol
        self.stable = False

    def update(self, area: float, intensity: float) -> bool:
        """Add one frame's blob area (any unit) and mean intensity; return ``stable``."""
        self.area.append(float(area))
        self.intensity.append(float(intensity))
        full = len(self.area) == self.area.maxlen
        self.stable = full and _spread(self.area) < self.area_tol and \
            _spread(self.intensity) < self.intensity_tol
        return self.stable

    def reset(self) -> None:
        self.area.clear()
        self.intensity.clear()
        self.stable = False


def _spread(values) -> float:
    hi = max(values)
    return (hi - min(values)) / hi if hi > 0 else 0.0
