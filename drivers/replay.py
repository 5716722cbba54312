"""The ``replay:DIR`` backend: a recording folder played back through ``cv2.VideoCapture``.

Each camera of ``DIR/meta.json`` becomes a :class:`ReplayCamera` that reads
``DIR/<camera>/%06d.png`` with a real ``cv2.VideoCapture(pattern, cv2.CAP_IMAGES)``, the
same path a recorded image sequence from any OpenCV tool takes. Timestamps come from
``frames.jsonl``, ground truth from ``DIR/truth/`` (``{}`` where none was recorded). A replay
cannot switch lights, so ``Backend.lights`` is None. The layout is that of
:mod:`pwb.recording`.

16-bit PNGs (checked with opencv-python-headless 5.1.0): ``CAP_IMAGES`` decodes each file
unchanged, so a 16-bit grayscale PNG arrives as ``(H, W) uint16`` with its values intact and
an 8-bit one as ``(H, W) uint8``; no BGR conversion happens. ``cap.set(CAP_PROP_CONVERT_RGB,
0)`` and ``cap.set(CAP_PROP_FORMAT, -1)`` both return False on this backend and are not
needed, so there is no ``cv2.imread`` fallback: if a build hands back 8 bits from a 16-bit
recording, :meth:`ReplayCamera.read` raises :class:`~pwb.errors.FrameError` rather than
rescale silently.

Two ``CAP_IMAGES`` facts shape the code. A file that fails to decode stops the capture
(every later ``read()`` fails too, and a file without an image signature even ends the
sequence at open), so after a bad frame the camera reopens the capture at the next file
(``000007.png``: OpenCV derives the pattern and starts there). And the pattern is a printf
format, so a folder path containing ``%`` cannot be opened; the opener refuses one.
"""

from __future__ import annotations

import json
import logging
import math
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from pwb import schema
from pwb.backends import Backend
from pwb.errors import BackendError, ConfigError, FrameError
from pwb.recording import FRAMES, META, TRUTH, frame_stem, to_float_image, truth_name
from pwb.types import CameraModel, Frame

log = logging.getLogger(__name__)

# The frame period assumed when a recording has a single frame (so looping it still gives
# increasing timestamps): a typical camera rate; nothing depends on its exact value.
SINGLE_FRAME_PERIOD_S = 1.0 / 30.0
_DTYPE = {8: np.uint8, 16: np.uint16}
_HOW_TO_RECORD = "make one with `pwb render SCENARIO --out DIR`"


class ReplayCamera:
    """One recorded camera, read back frame by frame through ``cv2.VideoCapture``.

    Parameters
    ----------
    folder : Path
        ``DIR/<camera>``, holding ``%06d.png`` and ``frames.jsonl``.
    model : CameraModel
        The camera's model from ``meta.json``; gives ``width`` and ``height``.
    name : str
        The camera's name (``"under"``, ``"side"``).
    bit_depth : {8, 16}
        The recording's PNG depth.
    truth_dir : Path, optional
        ``DIR/truth``; frames without a truth file get ``info = {}``.
    loop : bool
        Start again after the last frame. Indices keep counting and timestamps keep
        increasing: lap ``k`` adds ``k * (t_last - t_first + period)`` to the recorded
        times, ``period`` being the median frame interval.
    realtime : bool
        Sleep so that frames come out at their recorded pace.

    Raises
    ------
    BackendError
        ``frames.jsonl`` is missing, empty or inconsistent.
    """

    def __init__(self, folder: Path, model: CameraModel, *, name: str, bit_depth: int = 8,
                 truth_dir: Path | None = None, loop: bool = False, realtime: bool = False):
        self.name = name
        self.width = int(model.width)
        self.height = int(model.height)
        self.folder = Path(folder)
        self.bit_depth = bit_depth
        self.truth_dir = truth_dir
        self.loop = loop
        self.realtime = realtime
        self._times = _read_frames_jsonl(self.folder, name)
        n = len(self._times)
        period = float(np.median(np.diff(self._times))) if n > 1 else SINGLE_FRAME_PERIOD_S
        self._lap_duration = self._times[-1] - self._times[0] + period
        self._pos = 0  # position in the recording of the next frame to deliver
        self._lap = 0
        self._cap: cv2.VideoCapture | None = None
        self._cap_pos = -1  # position the open capture delivers next
        self._pace_origin: tuple[float, float] | None = None  # (wall clock, timestamp)
        self._closed = False

    @property
    def n_frames(self) -> int:
        """Frames in the recording of this camera (one lap)."""
        return len(self._times)

    def file(self, position: int) -> Path:
        """The PNG of the frame at ``position`` (0 .. n_frames - 1)."""
        return self.folder / f"{frame_stem(position)}.png"

    def read(self) -> tuple[Frame, dict[str, Any]]:
        """The next frame and its recorded ground truth.

        Returns
        -------
        frame : Frame
            ``image`` (H, W) float32 in [0, 1]; ``index`` and ``timestamp`` as recorded
            (offset per lap when looping).
        info : dict
            The truth JSON of this frame, or ``{}``.

        Raises
        ------
        StopIteration
            After the last frame, unless ``loop``.
        FrameError
            The frame's file is missing or does not decode (the message names the file and
            the index). The camera has moved on: the next ``read()`` gives the next frame.
        BackendError
            The camera was closed.
        """
        if self._closed:
            raise BackendError(f"replay camera {self.name!r} is closed; open the backend again")
        if self._pos >= self.n_frames:
            if not self.loop:
                raise StopIteration
            self._pos = 0
            self._lap += 1
        pos = self._pos
        self._pos += 1
        index = self._lap * self.n_frames + pos
        timestamp = self._times[pos] + self._lap * self._lap_duration
        image = self._decode(pos, index)
        info = self._truth(pos, index)
        if self.realtime:
            self._pace(timestamp)
        return Frame(image, index, timestamp, self.name), info

    def close(self) -> None:
        """Release the capture. Safe to call twice."""
        self._release()
        self._closed = True

    # ----------------------------------------------------------------------- internals

    def _open_capture(self, pos: int) -> None:
        # From the start, the printf pattern; from elsewhere, the first file's name, from
        # which CAP_IMAGES derives the same pattern and starts at that number.
        target = self.folder / ("%06d.png" if pos == 0 else f"{frame_stem(pos)}.png")
        self._cap = cv2.VideoCapture(str(target), cv2.CAP_IMAGES)
        self._cap_pos = pos

    def _release(self) -> None:
        if self._cap is not None:
            self._cap.release()
        self._cap = None
        self._cap_pos = -1

    def _decode(self, pos: int, index: int) -> np.ndarray:
        path = self.file(pos)
        where = f"{path} (camera {self.name!r}, frame index {index})"
        if not path.is_file():
            self._release()
            raise FrameError(f"{where}: file missing although frames.jsonl lists it; "
                             "restore it or re-record")
        if self._cap is None or self._cap_pos != pos:
            self._release()
            self._open_capture(pos)
        ok, raw = self._cap.read() if self._cap.isOpened() else (False, None)
        if not ok or raw is None:
            self._release()  # a failed read stalls CAP_IMAGES; reopen at the next file
            raise FrameError(f"{where}: cv2.VideoCapture cannot decode the file (corrupt or "
                             "truncated); replace it from a backup or re-record")
        self._cap_pos = pos + 1
        expected = _DTYPE[self.bit_depth]
        if raw.dtype != expected:
            raise FrameError(f"{where}: decoded as {raw.dtype} but the recording is "
                             f"{self.bit_depth}-bit (expected {np.dtype(expected)}); this "
                             "OpenCV build converts the depth, use opencv-python-headless 5.1")
        image = to_float_image(raw, where)
        if image.shape != (self.height, self.width):
            raise FrameError(f"{where}: image is {image.shape}, meta.json says "
                             f"{(self.height, self.width)}")
        return image

    def _truth(self, pos: int, index: int) -> dict[str, Any]:
        if self.truth_dir is None:
            return {}
        path = self.truth_dir / truth_name(self.name, pos)
        if not path.is_file():
            return {}
        try:
            info = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise FrameError(f"{path} (camera {self.name!r}, frame index {index}): unreadable "
                             f"truth JSON ({exc}); delete the file to replay without it") from exc
        return info if isinstance(info, dict) else {"value": info}

    def _pace(self, timestamp: float) -> None:
        now = time.monotonic()
        if self._pace_origin is None:
            self._pace_origin = (now, timestamp)
            return
        wall0, t0 = self._pace_origin
        delay = wall0 + (timestamp - t0) - now
        if delay > 0:
            time.sleep(delay)


def _read_frames_jsonl(folder: Path, name: str) -> list[float]:
    """Timestamps of a camera's frames, by position, from ``frames.jsonl``.

    Each line is checked against :data:`pwb.schema.RECORDING_FRAME`. A last line cut short
    by a crash (not JSON) is skipped; anything else inconsistent raises
    :class:`BackendError`.
    """
    path = folder / FRAMES
    if not folder.is_dir():
        raise BackendError(f"{folder}: camera {name!r} is listed in {META} but has no folder; "
                           f"the recording is incomplete, {_HOW_TO_RECORD}")
    if not path.is_file():
        raise BackendError(f"{path}: missing, so camera {name!r} has no frames to replay; "
                           f"{_HOW_TO_RECORD}")
    lines = path.read_text(encoding="utf-8").splitlines()
    times: list[float] = []
    for k, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            entry = json.loads(line)
        except ValueError as exc:
            if k == len(lines) - 1:
                log.warning("%s: last line is incomplete (a crash while recording?); "
                            "replaying the %d frames before it", path, len(times))
                break
            raise BackendError(f"{path}:{k + 1}: not a frame record ({exc}); "
                               "the file is damaged, re-record") from exc
        try:
            schema.check(entry, schema.RECORDING_FRAME, f"{path}:{k + 1}",
                         fix=schema.RECORDING_FIX)
        except ConfigError as exc:
            raise BackendError(f"replay: {exc}") from None
        index, t = int(entry["index"]), float(entry["timestamp"])
        if index != len(times):
            raise BackendError(f"{path}:{k + 1}: index {index}, expected {len(times)}; frames "
                               "must be contiguous from 0, re-record")
        if not math.isfinite(t) or (times and not t > times[-1]):
            raise BackendError(f"{path}:{k + 1}: timestamp {t} does not increase; re-record")
        times.append(t)
    if not times:
        raise BackendError(f"{folder}: camera {name!r} has no frames; {_HOW_TO_RECORD}")
    return times


def read_meta(folder: str | Path) -> dict[str, Any]:
    """Read and check ``DIR/meta.json`` of a recording (:func:`pwb.schema.read_recording_meta`,
    the schema :data:`pwb.schema.RECORDING`).

    Raises
    ------
    BackendError
        The folder is missing, is not a recording, has another format or version, or a
        field is wrong; the message (the schema's) names the file, the field and the fix.
    """
    try:
        return schema.read_recording_meta(folder)
    except ConfigError as exc:
        raise BackendError(f"replay: {exc}") from None


def open_replay_backend(arg: str, **options: Any) -> Backend:
    """Open a recording folder as a backend (entry point of the ``replay:`` scheme).

    Parameters
    ----------
    arg : str
        The recording folder (``replay:out/demo`` gives ``"out/demo"``).
    loop : bool, default False
        Replay forever (see :class:`ReplayCamera`).
    realtime : bool, default False
        Honour the recorded timestamps by sleeping.
    seed : int, optional
        Accepted and ignored (a replay is deterministic), so one call opens any backend.

    Returns
    -------
    Backend
        ``cameras`` from ``meta.json``, ``lights=None``, ``nominal_models`` from
        ``meta.json``, ``rig`` loaded from the recorded rig path when that file exists.

    Raises
    ------
    BackendError
        Missing folder, not a recording, wrong format or version, a camera without frames,
        an unknown option.
    """
    loop = bool(options.pop("loop", False))
    realtime = bool(options.pop("realtime", False))
    options.pop("seed", None)
    if options:
        raise BackendError(f"replay: unknown option(s) {sorted(options)}; "
                           "replay takes loop=, realtime= (and ignores seed=)")
    folder = Path(arg).expanduser()
    if "%" in str(folder.resolve()):
        raise BackendError(f"replay: {folder}: cv2.VideoCapture (CAP_IMAGES) cannot open a path "
                           "containing '%'; rename or move the folder")
    meta = read_meta(folder)
    models: dict[str, CameraModel] = {}
    for name, d in meta["cameras"].items():  # well-formed: checked by the schema
        models[name] = CameraModel.from_dict(d)
    cameras = {name: ReplayCamera(folder / name, model, name=name, bit_depth=meta["bit_depth"],
                                  truth_dir=folder / TRUTH, loop=loop, realtime=realtime)
               for name, model in models.items()}
    return Backend(cameras=cameras, lights=None, nominal_models=models,
                   url=f"replay:{arg}", rig=_load_rig(meta.get("rig")))


def _load_rig(path: str | None) -> Any:
    """The recorded rig, loaded when its file is still there; None otherwise."""
    if not path or not Path(path).is_file():
        return None
    from pwb.rig import load_rig

    try:
        return load_rig(path)
    except Exception as exc:  # the rig is a convenience here; the replay works without it
        log.warning("replay: could not load the recorded rig %s (%s); Backend.rig is None",
                    path, exc)
        return None
