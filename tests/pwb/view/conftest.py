"""Shared pieces of the viewer tests: a small object library, a real mesh file, a server.

The library is learned by pwb's own learning code (:func:`pwb.tracking.library.learn_model`)
from two footprint polygons (an L and a disc), as ``pwb learn`` does from the contours it
sees; no render is needed. The mesh is a real binary glTF written by
:func:`pwb.reconstruction.export.export_mesh`.
"""

from __future__ import annotations

import numpy as np
import pytest

L_BLOCK = np.array([[0.0, 0.0], [0.10, 0.0], [0.10, 0.04], [0.04, 0.04], [0.04, 0.08],
                    [0.0, 0.08]])


def disc(radius: float, n: int = 90) -> np.ndarray:
    a = 2 * np.pi * np.arange(n) / n
    return np.stack([radius * np.cos(a), radius * np.sin(a)], axis=1)


@pytest.fixture(scope="session")
def library():
    from pwb.tracking.library import ObjectLibrary, learn_model
    from pwb.tracking.signature import describe

    lib = ObjectLibrary()
    lib.add(learn_model("cone", [describe(disc(0.045))]))
    lib.add(learn_model("l_block", [describe(L_BLOCK)]))
    return lib


@pytest.fixture(scope="session")
def mesh_file(tmp_path_factory):
    """A 6 cm cube standing on the desk at (0.25, -0.20), as a reconstructed hull would."""
    import trimesh

    from pwb.reconstruction.export import export_mesh

    cube = trimesh.creation.box(extents=(0.06, 0.06, 0.06))
    cube.apply_translation((0.25, -0.20, 0.03))
    return export_mesh(cube, tmp_path_factory.mktemp("mesh"), stem="object_3",
                       formats=("gltf",))["gltf"].resolve()


@pytest.fixture(scope="session")
def hello(rig, library):
    from pwb.view import protocol

    return protocol.hello(rig, library, source="test")
