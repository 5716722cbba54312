"""Recordings: a folder of frames and their ground truth, written so a crash leaves it readable.

A recording is what ``pwb render SCENARIO --out DIR`` writes and what the ``replay:DIR``
backend plays back through ``cv2.VideoCapture``. Layout::

    DIR/meta.json                   {"format": "pwb-recording", "version": 1,
                                     "cameras": {name: CameraModel.to_dict()},
                                     "source": url, "rig": path or null, "bit_depth": 8 | 16}
    DIR/<camera>/000000.png         grayscale, ``round(image * 255)`` or ``* 65535``
    DIR/<camera>/000000.exr         optional float32 channel "Y", the exact image
    DIR/<camera>/frames.jsonl       one line per frame: {"index", "timestamp", "file",
                                     "source_index"}
    DIR/truth/<camera>_000000.json  the ``info`` dict beside the frame (only when non-empty)

Every file is written to a temporary ``*.tmp`` in its own folder, flushed and moved into
place with ``os.replace``, so no reader ever sees half a file. ``meta.json`` is written
first and a frame's line is appended to ``frames.jsonl`` (flushed and fsynced) only after
its image files are in place: after a crash, ``frames.jsonl`` lists exactly the frames that
are complete. A frame that cannot be written (a full disk) raises :class:`WriteError` and
leaves the recording as it was before it: its files already written are removed and
``frames.jsonl`` is cut back to its last whole line. ``index`` is the file's position
(contiguous from 0 per camera); ``source_index`` is the ``Frame.index`` the backend gave it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import errno
import json
import logging
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from pwb.errors import FrameError, PwbError
from pwb.types import CameraModel, Frame

log = logging.getLogger(__name__)

FORMAT = "pwb-recording"
VERSION = 1
META = "meta.json"
FRAMES = "frames.jsonl"
TRUTH = "truth"
FILE_DIGITS = 6
_FULL_SCALE = {8: 255, 16: 65535}
_DTYPE = {8: np.uint8, 16: np.uint16}


def frame_stem(index: int) -> str:
    """File stem of frame ``index``: zero-padded to six digits (``000042``)."""
    return f"{index:0{FILE_DIGITS}d}"


def truth_name(camera: str, index: int) -> str:
    """Name of the truth file of ``camera``'s frame ``index`` inside ``DIR/truth``."""
    return f"{camera}_{frame_stem(index)}.json"


def _cv2():
    try:
        import cv2
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise ImportError("pwb.recording needs OpenCV: pip install opencv-python-headless") from exc
    return cv2


def _openexr():
    try:
        import OpenEXR
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise ImportError("EXR files need the OpenEXR package: pip install OpenEXR") from exc
    return OpenEXR


# --------------------------------------------------------------------------- atomic files


class WriteError(PwbError, OSError):
    """A file cannot be written (read-only folder, disk full); the message names it.

    ``path`` is the file that could not be written, ``reason`` the system's words.
    """

    path: Path | None = None
    reason: str = ""


def _write_error(path: Path, e: BaseException) -> WriteError:
    code = e.errno if isinstance(e, OSError) and e.errno else errno.EIO
    why = (e.strerror if isinstance(e, OSError) and e.strerror else None) or str(e)
    err = WriteError(code, f"{path}: cannot be written ({why}); free disk space or write to "
                     "another folder (the old file, if any, is intact)")
    err.path, err.reason = Path(path), why
    return err


def _atomic_write(path: Path, write) -> None:
    """Call ``write(tmp_path)`` on a temporary file beside ``path``, then move it into place.

    The temporary file ends in ``.tmp`` and is removed if ``write`` fails; an OSError
    (no space, no permission) becomes :class:`WriteError` naming ``path``.
    """
    try:
        _atomic_write_os(path, write)
    except WriteError:
        raise
    except (OSError, RuntimeError) as e:  # OpenEXR reports a failed write as RuntimeError
        raise _write_error(path, e) from e


def _atomic_write_os(path: Path, write) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    try:
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a written file reads like any other
        write(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temporary file in the same folder, ``os.replace``)."""

    def write(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            fh.write(data)

    _atomic_write(Path(path), write)


def atomic_write_json(path: str | Path, obj: Any) -> None:
    """Write ``to_jsonable(obj)`` as indented JSON to ``path`` atomically."""
    text = json.dumps(to_jsonable(obj), indent=2) + "\n"
    atomic_write_bytes(path, text.encode("utf-8"))


# --------------------------------------------------------------------------- JSON


def to_jsonable(obj: Any, _where: str = "value") -> Any:
    """Convert ``obj`` to plain JSON types, recursively.

    numpy arrays become nested lists, numpy scalars Python scalars, dataclasses and objects
    with ``to_dict()`` dicts, tuples and sets lists, ``Path`` strings, enums their value;
    dict keys become strings. Non-finite floats stay ``NaN`` / ``Infinity``, which Python's
    ``json`` reads back.

    Raises
    ------
    TypeError
        For anything else; the message says where in ``obj`` it sits.
    """
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, enum.Enum):
        return to_jsonable(obj.value, _where)
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if isinstance(obj, dict):
        return {str(to_jsonable(k, _where)): to_jsonable(v, f"{_where}[{k!r}]")
                for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v, f"{_where}[{i}]") for i, v in enumerate(obj)]
    if isinstance(obj, (set, frozenset)):
        return [to_jsonable(v, f"{_where}[...]") for v in sorted(obj, key=repr)]
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_jsonable(getattr(obj, f.name), f"{_where}.{f.name}")
                for f in dataclasses.fields(obj)}
    if callable(getattr(obj, "to_dict", None)):
        return to_jsonable(obj.to_dict(), _where)
    raise TypeError(f"{_where}: cannot convert {type(obj).__name__} to JSON; give it a "
                    "to_dict() method or convert it to numbers, lists and dicts first")


# --------------------------------------------------------------------------- images


def quantize(image: np.ndarray, bit_depth: int) -> np.ndarray:
    """Scale a float image in [0, 1] to integers: ``round(clip(image, 0, 1) * (2**b - 1))``.

    Parameters
    ----------
    image : (H, W) float
    bit_depth : {8, 16}

    Returns
    -------
    (H, W) uint8 or uint16
    """
    full = _FULL_SCALE[bit_depth]
    return np.rint(np.clip(image, 0.0, 1.0) * full).astype(_DTYPE[bit_depth])


def to_float_image(raw: np.ndarray, source: str = "image") -> np.ndarray:
    """Integer image (uint8 / uint16, gray or BGR) to (H, W) float32 in [0, 1].

    Raises
    ------
    FrameError
        For another dtype or number of channels; the message names ``source``.
    """
    if raw.ndim == 3 and raw.shape[2] == 1:
        raw = raw[:, :, 0]
    elif raw.ndim == 3 and raw.shape[2] in (3, 4):
        cv2 = _cv2()
        code = cv2.COLOR_BGR2GRAY if raw.shape[2] == 3 else cv2.COLOR_BGRA2GRAY
        raw = cv2.cvtColor(raw, code)
    if raw.ndim != 2:
        raise FrameError(f"{source}: expected a grayscale image, got shape {raw.shape}")
    if raw.dtype == np.uint8:
        return raw.astype(np.float32) / np.float32(255)
    if raw.dtype == np.uint16:
        return raw.astype(np.float32) / np.float32(65535)
    raise FrameError(f"{source}: expected an 8- or 16-bit image, got dtype {raw.dtype}")


def read_image_file(path: str | Path) -> np.ndarray:
    """Read a recorded frame: an 8- or 16-bit PNG or a single-channel float EXR.

    Parameters
    ----------
    path : str or Path
        ``*.png`` (8/16-bit, divided by 255 / 65535) or ``*.exr`` (channel ``"Y"``, or its
        only channel).

    Returns
    -------
    image : (H, W) float32
        PNG values in [0, 1]; EXR values exactly as stored.

    Raises
    ------
    FrameError
        The file is missing, corrupt or not a grayscale image; the message names it.
    """
    path = Path(path)
    if not path.is_file():
        raise FrameError(f"{path}: no such file; check the recording folder")
    if path.suffix.lower() == ".exr":
        return _read_exr(path)
    cv2 = _cv2()
    data = np.fromfile(path, dtype=np.uint8)
    raw = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if raw is None:
        raise FrameError(f"{path}: cannot decode the image (corrupt or truncated file); "
                         "re-record it or delete the frame")
    return to_float_image(raw, str(path))


def _read_exr(path: Path) -> np.ndarray:
    OpenEXR = _openexr()
    try:
        channels = OpenEXR.File(str(path), separate_channels=True).channels()
    except Exception as exc:  # OpenEXR raises RuntimeError for a bad file
        raise FrameError(f"{path}: cannot read the EXR file ({exc}); re-record it") from exc
    if "Y" in channels:
        pixels = channels["Y"].pixels
    elif len(channels) == 1:
        (pixels,) = (c.pixels for c in channels.values())
    else:
        raise FrameError(f"{path}: expected a channel 'Y', found {sorted(channels)}")
    return np.asarray(pixels, dtype=np.float32)


def write_png(path: str | Path, image: np.ndarray, bit_depth: int = 8) -> None:
    """Quantise ``image`` (H, W) float in [0, 1] and write it as a grayscale PNG, atomically."""
    cv2 = _cv2()
    ok, buf = cv2.imencode(".png", quantize(image, bit_depth))
    if not ok:  # pragma: no cover - imencode fails only on invalid input
        raise FrameError(f"{path}: OpenCV could not encode the image as PNG")
    atomic_write_bytes(path, buf.tobytes())


def write_exr(path: str | Path, image: np.ndarray) -> None:
    """Write ``image`` (H, W) as a float32 EXR with one channel ``"Y"``, atomically."""
    OpenEXR = _openexr()
    pixels = np.ascontiguousarray(image, dtype=np.float32)
    header = {"type": OpenEXR.scanlineimage, "compression": OpenEXR.ZIP_COMPRESSION}
    _atomic_write(Path(path), lambda tmp: OpenEXR.File(header, {"Y": pixels}).write(tmp))


# --------------------------------------------------------------------------- writer


def is_recording(path: str | Path) -> bool:
    """True when ``path`` is a folder holding a ``meta.json``."""
    return (Path(path) / META).is_file()


class RecordingWriter:
    """Write frames from any backend into a recording folder.

    Parameters
    ----------
    out_dir : str or Path
        Created if missing. A folder that already holds a recording is refused unless
        ``overwrite=True``, which deletes that recording's ``meta.json``, ``truth/`` and
        camera folders (nothing else in ``out_dir``).
    cameras : dict of str to CameraModel
        The cameras that will be written, by name; their models go into ``meta.json``.
    bit_depth : {8, 16}
        PNG depth.
    exr : bool
        Also write the exact float32 image as EXR.
    source : str
        The backend URL the frames came from.
    rig : str or Path, optional
        The rig file, recorded as a path.
    overwrite : bool
        Replace an existing recording.

    Examples
    --------
    >>> with RecordingWriter(out, backend.nominal_models) as rec:  # doctest: +SKIP
    ...     frame, info = backend.cameras["under"].read()
    ...     rec.write(frame, info)
    """

    def __init__(self, out_dir: str | Path, cameras: dict[str, CameraModel], *,
                 bit_depth: int = 8, exr: bool = True, source: str = "",
                 rig: str | Path | None = None, overwrite: bool = False):
        if bit_depth not in _FULL_SCALE:
            raise ValueError(f"bit_depth must be 8 or 16, got {bit_depth!r}")
        if not cameras:
            raise ValueError("cameras is empty; pass {name: CameraModel} of the cameras to record")
        for name, model in cameras.items():
            if not isinstance(model, CameraModel):
                raise TypeError(f"cameras[{name!r}] must be a CameraModel, "
                                f"got {type(model).__name__}")
            if name == TRUTH or not name or "/" in name or "\\" in name:
                raise ValueError(f"camera name {name!r} cannot be a folder name in a recording")
        self.out_dir = Path(out_dir)
        self.cameras = dict(cameras)
        self.bit_depth = bit_depth
        self.exr = exr
        self._counts = {name: 0 for name in cameras}
        self._last_t: dict[str, float] = {}
        self._jsonl: dict[str, int] = {}  # camera -> fd of its frames.jsonl (O_APPEND)
        self._jsonl_bytes: dict[str, int] = {}
        self._closed = False

        self._prepare(overwrite)
        meta = {"format": FORMAT, "version": VERSION,
                "cameras": {n: m.to_dict() for n, m in self.cameras.items()},
                "source": str(source), "rig": None if rig is None else str(rig),
                "bit_depth": bit_depth}
        (self.out_dir / TRUTH).mkdir()
        for name in self.cameras:
            (self.out_dir / name).mkdir()
            self._jsonl[name] = os.open(self.out_dir / name / FRAMES,
                                        os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_APPEND, 0o666)
            self._jsonl_bytes[name] = 0
        atomic_write_json(self.out_dir / META, meta)

    def _prepare(self, overwrite: bool) -> None:
        out = self.out_dir
        if out.exists() and not out.is_dir():
            raise FileExistsError(f"{out} is a file; choose a folder for the recording")
        old_cameras: list[str] = []
        if is_recording(out):
            if not overwrite:
                raise FileExistsError(f"{out} already holds a recording; pass overwrite=True "
                                      "(--overwrite) to replace it or choose another folder")
            try:
                old_cameras = list(json.loads((out / META).read_text())["cameras"])
            except (OSError, ValueError, KeyError, TypeError):
                old_cameras = []
            for name in {*old_cameras, *self.cameras, TRUTH}:
                if (out / name).is_dir():
                    shutil.rmtree(out / name)
            (out / META).unlink()  # last: an interrupted overwrite can still be overwritten
        for name in [*self.cameras, TRUTH]:
            if (out / name).exists():
                raise FileExistsError(f"{out / name} exists but {out} is not a pwb recording; "
                                      "choose an empty folder")
        out.mkdir(parents=True, exist_ok=True)

    def write(self, frame: Frame, info: dict[str, Any] | None = None) -> int:
        """Append one frame (and its ground truth) to its camera's sequence.

        Parameters
        ----------
        frame : Frame
            ``frame.image`` (H, W) float in [0, 1] (clipped for the PNG), H and W those of
            ``cameras[frame.camera]``; ``frame.timestamp`` later than the camera's last one.
        info : dict, optional
            Ground truth beside the frame; written to ``truth/`` when non-empty.

        Returns
        -------
        int
            The frame's position in the recording (the file index).

        Raises
        ------
        FrameError
            Unknown camera, wrong shape, non-finite values or a timestamp that does not
            increase.
        """
        if self._closed:
            raise RuntimeError("this RecordingWriter is closed; open a new one to write")
        name = frame.camera
        if name not in self.cameras:
            raise FrameError(f"frame from camera {name!r}, but the recording has cameras "
                             f"{sorted(self.cameras)}; list it in RecordingWriter(cameras=...)")
        model = self.cameras[name]
        image = np.asarray(frame.image)
        if image.shape != (model.height, model.width):
            raise FrameError(f"camera {name!r}: image shape {image.shape}, expected "
                             f"{(model.height, model.width)} from its CameraModel")
        if not np.all(np.isfinite(image)):
            raise FrameError(f"camera {name!r} frame {frame.index}: image has NaN or inf values")
        t = float(frame.timestamp)
        if name in self._last_t and not t > self._last_t[name]:
            raise FrameError(f"camera {name!r} frame {frame.index}: timestamp {t} does not "
                             f"increase (last {self._last_t[name]}); timestamps must increase")

        i = self._counts[name]
        stem = frame_stem(i)
        cam_dir = self.out_dir / name
        files = [cam_dir / f"{stem}.png", *([cam_dir / f"{stem}.exr"] if self.exr else []),
                 *([self.out_dir / TRUTH / truth_name(name, i)] if info else [])]
        line = {"index": i, "timestamp": t, "file": f"{stem}.png",
                "source_index": int(frame.index)}
        try:
            write_png(files[0], image, self.bit_depth)
            if self.exr:
                write_exr(files[1], image)
            if info:
                atomic_write_json(files[-1], info)
            self._append_line(name, (json.dumps(line) + "\n").encode("utf-8"))
        except BaseException:  # the frame is not in frames.jsonl: none of its files stay
            for f in files:
                with contextlib.suppress(OSError):
                    f.unlink()
            raise
        self._counts[name] = i + 1
        self._last_t[name] = t
        return i

    def _append_line(self, name: str, data: bytes) -> None:
        """Append one line to ``frames.jsonl`` and fsync it; on failure cut it back."""
        fd, size = self._jsonl[name], self._jsonl_bytes[name]
        try:
            done = 0
            while done < len(data):  # a full disk can take part of a line, then refuse
                done += os.write(fd, data[done:])
            os.fsync(fd)
        except BaseException as e:  # no line cut short: shrinking a file needs no space
            with contextlib.suppress(OSError):
                os.ftruncate(fd, size)
            if isinstance(e, OSError):
                raise _write_error(self.out_dir / name / FRAMES, e) from e
            raise
        self._jsonl_bytes[name] = size + len(data)

    @property
    def counts(self) -> dict[str, int]:
        """Frames written so far, by camera."""
        return dict(self._counts)

    def close(self) -> None:
        """Close the ``frames.jsonl`` files. Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        for fd in self._jsonl.values():
            with contextlib.suppress(OSError):
                os.close(fd)
        log.debug("recording %s closed: %s", self.out_dir, self._counts)

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
