"""Recording a backend to a folder: every camera's frames in timestamp order, with truth.

Used by ``pwb render`` (the twin playing a scenario) and ``pwb run --record``. Frames are
read from all cameras, always from the one whose next frame is due first, until every
camera is exhausted (``StopIteration``) or ``max_frames`` per camera were written.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

from pwb.backends import Backend
from pwb.recording import RecordingWriter

log = logging.getLogger(__name__)


def record_backend(backend: Backend, out_dir: str | Path, *, max_frames: int | None = None,
                   bit_depth: int = 8, exr: bool = True, overwrite: bool = False,
                   progress: bool = True, total_hint: int | None = None) -> dict[str, int]:
    """Read a backend to its end and write a recording folder.

    Parameters
    ----------
    backend : Backend
    out_dir : path
    max_frames : int, optional
        Stop each camera after this many frames.
    bit_depth : 8 or 16
        PNG depth (EXR is always float32).
    total_hint : int, optional
        Expected number of frames, for the progress bar.

    Returns
    -------
    dict of str to int
        Frames written per camera.
    """
    from tqdm import tqdm

    cams = dict(backend.cameras)
    models = {name: backend.nominal_models.get(name) for name in cams}
    rig_path = getattr(backend.rig, "path", None)
    counts = {name: 0 for name in cams}
    pending = {}
    for name, cam in cams.items():
        try:
            pending[name] = cam.read()
        except StopIteration:
            pass
    bar = tqdm(total=total_hint, unit="frame", desc=f"render {Path(out_dir).name}",
               disable=not progress, file=sys.stderr)
    with RecordingWriter(out_dir, models, bit_depth=bit_depth, exr=exr, source=backend.url,
                         rig=rig_path, overwrite=overwrite) as writer:
        while pending:
            name = min(pending, key=lambda n: pending[n][0].timestamp)
            frame, info = pending.pop(name)
            writer.write(frame, info)
            counts[name] += 1
            bar.update(1)
            if max_frames is not None and counts[name] >= max_frames:
                continue
            try:
                pending[name] = cams[name].read()
            except StopIteration:
                pass
    bar.close()
    log.info("recorded %s to %s", counts, out_dir)
    return counts
