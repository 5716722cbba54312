"""Write scenes/arms/pointing_arms.npz: the twin's pointing arms for ``pwb design``.

Run: ``python scenes/arms/build_arms.py [--count N] [--seed S]``. Draws ``N`` poses with
:func:`twin.arm.random_arm_pose` (straight and bent arms alternately, pointing hand) and
stores each pose's mesh (vertices in millimetres as int16; the faces are the same for every
pose) and keypoints. The designer's pointing coverage (:mod:`pwb.design.pointing`) reads
this file: the pipeline never does, and pwb never imports the twin.
"""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from pwb.recording import atomic_write_bytes  # noqa: E402
from twin.arm import arm_faces, arm_keypoints, arm_mesh, random_arm_pose  # noqa: E402


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--count", type=int, default=64)
    p.add_argument("--seed", type=int, default=13)
    p.add_argument("--out", type=Path, default=Path(__file__).with_name("pointing_arms.npz"))
    a = p.parse_args()
    rng = np.random.default_rng(a.seed)
    verts, keys = [], {k: [] for k in ("shoulder", "elbow", "wrist", "fingertip")}
    for i in range(a.count):
        pose = random_arm_pose(rng, bent=bool(i % 2))
        v, _ = arm_mesh(pose)
        verts.append(np.round(np.asarray(v) * 1e3).astype(np.int16))
        for k, val in arm_keypoints(pose).items():
            keys[k].append(np.asarray(val, float))
    buf = io.BytesIO()
    np.savez_compressed(buf, vertices_mm=np.stack(verts),
                        faces=np.asarray(arm_faces(), np.int32),
                        **{k: np.stack(v) for k, v in keys.items()},
                        seed=np.int64(a.seed))
    atomic_write_bytes(a.out, buf.getvalue())
    print(f"wrote {a.out} ({a.count} poses, {len(buf.getvalue()) / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
