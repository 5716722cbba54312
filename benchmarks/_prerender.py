"""Pre-rendered twin frames: a run rendered once, then played again from memory.

What ``bench_latency`` uses to time the live loop at the cameras' rate without the twin's
rendering on the pipeline's clock. On hardware a frame costs the host nothing; on the twin
each ``read()`` renders it (Mitsuba on this machine's CPU, ~0.1-0.5 s a frame with
realism on), so frames per wall-clock second of a rendering run measure the renderer.

:class:`FrameStore` wraps a twin backend's cameras so that every render they ask for is
kept (first pass) and served again (a later pass over the same scenario). The twin is
deterministic (its clock is the frames' timestamps, its noise seeded by frame index) and
so is the pipeline (it decides on timestamps, never on wall time), so a second pass asks
for exactly the renders of the first: each is looked up by camera, frame index, exposure
time and the lights' output at that time. A render the first pass did not make is
rendered then (a miss, counted: the passes diverged).

``pace=True`` serves each frame no earlier than its exposure time after the pass's first
frame, on the wall clock (a free-running camera at its frame rate); how late the loop
asked for each frame is recorded (``late_s``): a frame taken up more than one frame period
after its exposure would have been dropped by a real camera's one-frame buffer.
"""

from __future__ import annotations

import time


class _StoredWorld:
    """A TwinWorld whose ``render`` goes through a :class:`FrameStore`."""

    def __init__(self, world, store: FrameStore):
        self._world, self._store = world, store

    def __getattr__(self, name):
        return getattr(self._world, name)

    def render(self, name, t, weights, index):
        return self._store.render(self._world, name, t, weights, index)


class FrameStore:
    """Every twin render of a run, keyed by what determines it; see the module header."""

    def __init__(self) -> None:
        self._frames: dict = {}
        self.hits = self.misses = 0
        self.served: dict[str, int] = {}
        self.pace = False
        self.late_s: list[float] = []
        self._wall0: float | None = None

    def attach(self, backend) -> None:
        """Route the render calls of ``backend``'s twin cameras through this store."""
        for cam in backend.cameras.values():
            if not isinstance(cam.world, _StoredWorld):
                cam.world = _StoredWorld(cam.world, self)

    def start_pass(self, *, pace: bool = False) -> None:
        """Count anew (hits, misses, frames served, lateness); ``pace``: see the header."""
        self.hits = self.misses = 0
        self.served = {}
        self.pace = pace
        self.late_s = []
        self._wall0 = None

    def render(self, world, name, t, weights, index):
        key = (name, int(index), float(t), tuple(sorted(weights.items())))
        hit = self._frames.get(key)
        if hit is None:
            self.misses += 1
            image, truth = world.render(name, t, weights, index)
            self._frames[key] = (image, dict(truth))
        else:
            self.hits += 1
            image, truth = hit[0], dict(hit[1])
            if self.pace:
                now = time.perf_counter()
                if self._wall0 is None:
                    self._wall0 = now - t
                due = self._wall0 + t
                if due > now:
                    time.sleep(due - now)
                else:
                    self.late_s.append(now - due)
        self.served[name] = self.served.get(name, 0) + 1
        return image, truth
