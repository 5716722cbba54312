"""One loaded scene stages many scenarios: ``Backend.restage`` re-places (and swaps) the
objects in the loaded Mitsuba scene, and gives the frames a fresh open gives, bit for bit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pwb.backends import open_backend
from pwb.errors import BackendError

pytestmark = pytest.mark.render
ROOT = Path(__file__).resolve().parents[2]
REF = ROOT / "scenes" / "rigs" / "reference.toml"


def _scenario(folder: Path, name: str, mesh: str, x: float, y: float, yaw: float, *,
              seed: int = 5, rig: Path = REF, extra_objects: int = 0) -> str:
    """A short scenario: ``mesh`` placed, a shadow, another shadow, the under-lights."""
    objs = "".join(f'[[objects]]\nid = "o{k}"\nmesh = "{mesh}"\n\n'
                   for k in range(1, extra_objects + 1))
    path = folder / f"{name}.toml"
    path.write_text(
        f'name = "{name}"\nrig = "{rig}"\nduration = 0.2\nseed = {seed}\nrealism = true\n\n'
        f'[[objects]]\nid = "obj"\nmesh = "{mesh}"\n\n{objs}'
        f'[[events]]\nt = 0.0\nobject = "obj"\nplace = {{ x = {x}, y = {y}, yaw = {yaw} }}\n\n'
        '[[events]]\nt = 0.0\nlights = { ceiling = 0, side = true }\n\n'
        '[[events]]\nt = 0.07\nlights = { ceiling = 4 }\n\n'
        '[[events]]\nt = 0.14\nlights = { under = true }\n')
    return f"twin:{path}"


def _frames(backend) -> list[tuple[str, np.ndarray, dict]]:
    out = []
    for _ in range(6):
        for name in ("under", "side"):
            try:
                frame, truth = backend.cameras[name].read()
            except StopIteration:
                return out
            out.append((name, frame.image, truth))
    return out


def _same(a, b) -> None:
    assert [n for n, _, _ in a] == [n for n, _, _ in b] and len(a) >= 8
    for (_, ia, ta), (_, ib, tb) in zip(a, b, strict=True):
        assert np.array_equal(ia, ib)  # bit for bit, sensor noise included
        assert ta == tb


def test_restaged_frames_equal_a_freshly_loaded_scene(tmp_path):
    """The cone, then the pyramid (another vertex and face count) and a cylinder elsewhere,
    staged on the one loaded scene: the same frames and truth as opening each afresh."""
    from twin.scene import TwinScene

    first = _scenario(tmp_path, "a", "cone", 0.1, -0.05, 20.0)
    later = [_scenario(tmp_path, "b", "pyramid", -0.2, 0.1, 75.0, seed=9),
             _scenario(tmp_path, "c", "cylinder", 0.3, 0.2, 0.0)]
    fresh = {}
    for url in [first, *later]:
        with open_backend(url) as b:
            fresh[url] = _frames(b)
    loads = TwinScene.loads
    backend = open_backend(first)
    _same(_frames(backend), fresh[first])
    for url in later:
        backend.close()
        backend = backend.restage(url)
        _same(_frames(backend), fresh[url])
    assert TwinScene.loads == loads + 1  # one scene for the three scenarios
    # and back to the first object, as a task after a task
    backend = backend.restage(first)
    _same(_frames(backend), fresh[first])


def test_a_scenario_that_needs_another_scene_is_refused_with_the_reason(tmp_path):
    low = tmp_path / "low.toml"
    low.write_text(f'extends = "{REF}"\nname = "low"\n[ceiling_lights]\nheight = 1.5\n')
    with open_backend(_scenario(tmp_path, "a", "cone", 0.0, 0.0, 0.0)) as b:
        with pytest.raises(BackendError, match="another rig"):
            b.restage(_scenario(tmp_path, "b", "cone", 0.0, 0.0, 0.0, rig=low))
        with pytest.raises(BackendError, match="2 objects, the loaded scene has 1"):
            b.restage(_scenario(tmp_path, "c", "cone", 0.0, 0.0, 0.0, extra_objects=1))
        with pytest.raises(BackendError, match="twin: scenarios"):
            b.restage("replay:somewhere")
