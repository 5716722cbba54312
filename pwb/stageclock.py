"""Per-stage wall time of a per-frame loop: where a frame's milliseconds go.

Stage: diagnostics. A component that runs once per frame (the object tracker) takes an
optional :class:`StageClock` and calls :meth:`StageClock.lap` at the end of each of its
stages; the clock charges the time since the previous lap to the named stage. With no
clock attached the component skips every lap (one ``None`` test per stage), so the
figures a benchmark reports are taken without a clock and the per-stage profile in a
separate pass over the same frames. Wall time of the calling thread
(:func:`time.perf_counter`), milliseconds in the summary.
"""

from __future__ import annotations

from time import perf_counter

import numpy as np


class StageClock:
    """Accumulates each frame's time per named stage.

    Usage: ``start()`` at the frame's beginning, ``lap(stage)`` after each stage (a stage
    may be lapped several times per frame: a per-object stage), ``stop()`` at its end.
    """

    __slots__ = ("frames", "_t", "_frame")

    def __init__(self):
        self.frames: list[dict[str, float]] = []
        self._t = 0.0
        self._frame: dict[str, float] = {}

    def start(self) -> None:
        """Begin a frame."""
        self._frame = {}
        self._t = perf_counter()

    def lap(self, stage: str) -> None:
        """Charge the time since the last lap (or ``start``) to ``stage``."""
        now = perf_counter()
        self._frame[stage] = self._frame.get(stage, 0.0) + (now - self._t)
        self._t = now

    def stop(self, stage: str | None = None) -> None:
        """End the frame (charging the rest to ``stage`` when given) and keep it."""
        if stage is not None:
            self.lap(stage)
        self.frames.append(self._frame)
        self._frame = {}

    def summary(self) -> dict[str, dict[str, float]]:
        """Per stage, over the frames kept: ``median_ms``, ``mean_ms`` and ``p95_ms`` per
        frame (0 in frames without the stage), in the order stages first appeared; a
        ``total`` entry for the whole frame."""
        if not self.frames:
            return {}
        names: list[str] = []
        for f in self.frames:
            names.extend(k for k in f if k not in names)
        table = np.array([[f.get(k, 0.0) for k in names] for f in self.frames]) * 1e3
        cols = {k: table[:, i] for i, k in enumerate(names)}
        cols["total"] = table.sum(axis=1)
        return {k: {"median_ms": float(np.median(v)), "mean_ms": float(v.mean()),
                    "p95_ms": float(np.percentile(v, 95))} for k, v in cols.items()}
