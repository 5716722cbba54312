"""The benchmarks' pre-rendered source (``benchmarks/_prerender.py``): a second pass over
the same scenario is served the first pass's real renders, none made again."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.render
def test_a_second_pass_is_served_from_memory_and_identical():
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        from _prerender import FrameStore
    finally:
        sys.path.pop(0)
    from pwb.backends import open_backend
    from pwb.env import configure_llvm

    configure_llvm()
    store = FrameStore()
    url = f"twin:{ROOT / 'scenes/scenarios/reconstruct_cone.toml'}"
    passes = []
    for _ in range(2):
        with open_backend(url, resolution=(80, 60), render_threads=1) as backend:
            store.attach(backend)
            store.start_pass()
            backend.lights.set_ceiling(2)
            frames = [backend.cameras[c].read()[0] for c in ("under", "side", "under")]
            passes.append((frames, store.hits, store.misses))
    (first, h0, m0), (second, h1, m1) = passes
    assert (h0, m0) == (0, 3) and (h1, m1) == (3, 0)
    for a, b in zip(first, second, strict=True):
        assert (a.index, a.timestamp, a.camera) == (b.index, b.timestamp, b.camera)
        np.testing.assert_array_equal(a.image, b.image)
