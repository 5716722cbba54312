"""The conformance check every backend must pass (as Gymnasium's ``check_env``).

It opens a backend, reads a few frames from each camera and exercises the light controller,
then opens it a second time to check determinism. What it checks:

- the :class:`~pwb.backends.Backend` has an ``"under"`` camera and a nominal model for
  every camera, and each camera's ``name``, ``width``, ``height`` agree with it;
- ``read()`` returns ``(Frame, dict)``; ``frame.image`` is a 2-D float32 ndarray of shape
  ``(camera.height, camera.width)``, finite, within [0, 1]; ``frame.camera`` is the camera's
  name; ``frame.index`` increases by one from the first; timestamps strictly increase; an
  image handed out is not overwritten by later reads;
- the lights, where there are any, follow :class:`~pwb.backends.LightController`:
  ``set_ceiling(k)`` gives ``ceiling == (k,)`` and ``under`` False, ``set_ceiling(None)``
  gives ``ceiling == ()``, ``set_under(True)`` gives ``ceiling == ()`` and ``under`` True,
  ``set_side`` toggles ``side``;
- opening twice (with ``seed=0`` both times when ``seed_kwarg``) gives bit-identical first
  frames.

This module knows only the protocols; it imports neither ``twin`` nor ``drivers``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pwb.backends import Backend, Camera, LightController, open_backend
from pwb.types import Frame, LightState

OpenFn = Callable[..., Backend]


@dataclass
class ConformanceReport:
    """What :func:`check_backend` found.

    Attributes
    ----------
    problems : list of str
        One line per broken rule, naming the camera and frame; empty when conformant.
    frames_read : dict of str to int
        Frames read per camera on the first opening.
    """

    problems: list[str] = field(default_factory=list)
    frames_read: dict[str, int] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.problems

    def __str__(self) -> str:
        if self.ok:
            return f"backend conformant (frames read: {self.frames_read})"
        lines = "\n".join(f"  - {p}" for p in self.problems)
        return f"backend not conformant, {len(self.problems)} problem(s):\n{lines}"


class _Problems:
    """Collects problems, keeping the first occurrence of each kind per camera."""

    def __init__(self, report: ConformanceReport):
        self.report = report
        self._seen: set[tuple[str, str]] = set()

    def add(self, where: str, kind: str, message: str) -> None:
        if (where, kind) not in self._seen:
            self._seen.add((where, kind))
            self.report.problems.append(f"{where}: {message}")


def check_backend(open_fn: OpenFn | str, *, n_frames: int = 5, seed_kwarg: bool = True,
                  **open_kwargs: Any) -> ConformanceReport:
    """Check that a backend keeps the device contract of :mod:`pwb.backends`.

    Parameters
    ----------
    open_fn : callable or str
        ``open_fn(**kwargs) -> Backend``, called twice; or a backend URL, opened with
        :func:`~pwb.backends.open_backend`.
    n_frames : int
        Frames to read from each camera (the source must hold at least this many).
    seed_kwarg : bool
        Pass ``seed=0`` to both openings (backends with randomness take a seed).
    **open_kwargs
        Further keyword arguments for every opening.

    Returns
    -------
    ConformanceReport
        ``.ok`` and ``.problems``; see :func:`assert_conformant` for the raising form.
    """
    if isinstance(open_fn, str):
        url = open_fn

        def open_fn(**kw: Any) -> Backend:
            return open_backend(url, **kw)

    kwargs = dict(open_kwargs)
    if seed_kwarg:
        kwargs["seed"] = 0
    report = ConformanceReport()
    problems = _Problems(report)

    first = _open(open_fn, kwargs, problems, "first opening")
    if first is None:
        return report
    try:
        firsts = _check_cameras(first, n_frames, problems, report)
        _check_lights(first.lights, problems)
    finally:
        first.close()

    second = _open(open_fn, kwargs, problems, "second opening")
    if second is None:
        return report
    try:
        _check_determinism(second, firsts, problems, seed_kwarg, report.frames_read)
    finally:
        second.close()
    return report


def assert_conformant(open_fn: OpenFn | str, *, n_frames: int = 5, seed_kwarg: bool = True,
                      **open_kwargs: Any) -> ConformanceReport:
    """:func:`check_backend`, raising ``AssertionError`` listing every problem found."""
    report = check_backend(open_fn, n_frames=n_frames, seed_kwarg=seed_kwarg, **open_kwargs)
    if not report.ok:
        raise AssertionError(str(report))
    return report


def _open(open_fn: OpenFn, kwargs: dict, problems: _Problems, which: str) -> Backend | None:
    try:
        backend = open_fn(**kwargs)
    except Exception as exc:
        problems.add("backend", which, f"{which}: open_fn(**{kwargs}) raised "
                     f"{type(exc).__name__}: {exc}")
        return None
    if not isinstance(backend, Backend):
        problems.add("backend", "type", f"open_fn returned {type(backend).__name__}, "
                     "expected pwb.backends.Backend")
        return None
    return backend


def _check_cameras(backend: Backend, n_frames: int, problems: _Problems,
                   report: ConformanceReport) -> dict[str, np.ndarray]:
    """Read ``n_frames`` from every camera; return a copy of each first image."""
    if "under" not in backend.cameras:
        problems.add("backend", "under", f"no 'under' camera (cameras: "
                     f"{sorted(backend.cameras)}); every backend must have one")
    firsts: dict[str, np.ndarray] = {}
    for name, cam in backend.cameras.items():
        where = f"camera {name!r}"
        if not isinstance(cam, Camera):
            problems.add(where, "protocol", f"{type(cam).__name__} lacks the Camera protocol "
                         "(name, width, height, read(), close())")
            continue
        if cam.name != name:
            problems.add(where, "name", f"camera.name is {cam.name!r}, its key is {name!r}")
        model = backend.nominal_models.get(name)
        if model is None:
            problems.add(where, "model", "no entry in Backend.nominal_models")
        elif (model.height, model.width) != (cam.height, cam.width):
            problems.add(where, "model", f"camera is {cam.width}x{cam.height} but its nominal "
                         f"model is {model.width}x{model.height}")
        report.frames_read[name] = 0
        images: list[tuple[np.ndarray, np.ndarray]] = []  # (handed out, copy taken then)
        prev: Frame | None = None
        first_index = None
        for j in range(n_frames):
            try:
                out = cam.read()
            except StopIteration:
                problems.add(where, "short", f"ended after {j} frames; {n_frames} needed")
                break
            except Exception as exc:
                problems.add(where, "read", f"read() #{j} raised {type(exc).__name__}: {exc}")
                break
            report.frames_read[name] = j + 1
            frame = _check_read(out, cam, name, j, problems)
            if frame is None:
                continue
            if first_index is None:
                first_index = frame.index
                firsts[name] = np.array(frame.image, copy=True)
            elif frame.index != first_index + j:
                problems.add(where, "index", f"read #{j}: index {frame.index}, expected "
                             f"{first_index + j} (indices increase by one)")
            if prev is not None and not frame.timestamp > prev.timestamp:
                problems.add(where, "timestamp", f"read #{j}: timestamp {frame.timestamp} is not "
                             f"after the previous {prev.timestamp} (must strictly increase)")
            prev = frame
            if isinstance(frame.image, np.ndarray):
                images.append((frame.image, np.array(frame.image, copy=True)))
        for j, (handed, copy) in enumerate(images):
            if handed.shape != copy.shape or not np.array_equal(handed, copy, equal_nan=True):
                problems.add(where, "reuse", f"the image of read #{j} changed after later "
                             "reads; return a new array per frame")
                break
    return firsts


def _check_read(out: Any, cam: Camera, name: str, j: int, problems: _Problems) -> Frame | None:
    where = f"camera {name!r}"
    if not (isinstance(out, tuple) and len(out) == 2):
        problems.add(where, "return", f"read() returned {type(out).__name__}, expected "
                     "(Frame, info dict)")
        return None
    frame, info = out
    if not isinstance(info, dict):
        problems.add(where, "info", f"read #{j}: info is {type(info).__name__}, expected dict")
    if not isinstance(frame, Frame):
        problems.add(where, "frame", f"read #{j}: got {type(frame).__name__}, expected Frame")
        return None
    if frame.camera != name:
        problems.add(where, "camera", f"read #{j}: frame.camera is {frame.camera!r}")
    img = frame.image
    if not isinstance(img, np.ndarray):
        problems.add(where, "image", f"read #{j}: image is {type(img).__name__}, not ndarray")
        return frame
    if img.dtype != np.float32:
        problems.add(where, "dtype", f"read #{j}: image dtype {img.dtype}, expected float32")
    if img.ndim != 2 or img.shape != (cam.height, cam.width):
        problems.add(where, "shape", f"read #{j}: image shape {img.shape}, expected "
                     f"{(cam.height, cam.width)} (height, width)")
    if np.issubdtype(img.dtype, np.number) and img.size:
        if not np.all(np.isfinite(img)):
            problems.add(where, "finite", f"read #{j}: image has NaN or inf values")
        else:
            lo, hi = float(img.min()), float(img.max())
            if lo < 0.0 or hi > 1.0:
                problems.add(where, "range", f"read #{j}: values in [{lo}, {hi}], expected "
                             "within [0, 1]")
    return frame


def _check_lights(lights: LightController | None, problems: _Problems) -> None:
    if lights is None:
        return
    where = "lights"
    if not isinstance(lights, LightController):
        problems.add(where, "protocol", f"{type(lights).__name__} lacks the LightController "
                     "protocol (count, set_ceiling, set_under, set_side, state, close)")
        return

    def expect(action: str, ok: Callable[[LightState], bool], want: str) -> None:
        try:
            state = lights.state()
        except Exception as exc:
            problems.add(where, action, f"state() after {action} raised {exc!r}")
            return
        if not isinstance(state, LightState):
            problems.add(where, "state", f"state() returned {type(state).__name__}, "
                         "expected LightState")
        elif not ok(state):
            problems.add(where, action, f"after {action}: {state}, expected {want}")

    try:
        # under first, so that each set_ceiling(k) must also switch the under lights off,
        # and under again after the last ceiling light, which it must switch off
        lights.set_under(True)
        expect("set_under(True)", lambda s: tuple(s.ceiling) == () and s.under,
               "ceiling == (), under True")
        for k in range(int(lights.count)):
            lights.set_ceiling(k)
            expect(f"set_ceiling({k})", lambda s, k=k: tuple(s.ceiling) == (k,) and not s.under,
                   f"ceiling == ({k},), under False")
        lights.set_under(True)
        expect("set_under(True) after a ceiling light", lambda s: tuple(s.ceiling) == () and
               s.under, "ceiling == (), under True")
        lights.set_ceiling(None)
        expect("set_ceiling(None)", lambda s: tuple(s.ceiling) == (), "ceiling == ()")
        side = bool(lights.state().side)
        lights.set_side(not side)
        expect(f"set_side({not side})", lambda s: s.side == (not side), f"side {not side}")
        lights.set_side(side)
        expect(f"set_side({side})", lambda s: s.side == side, f"side {side}")
    except Exception as exc:
        problems.add(where, "raised", f"a light call raised {type(exc).__name__}: {exc}")


def _check_determinism(backend: Backend, firsts: dict[str, np.ndarray], problems: _Problems,
                       seed_kwarg: bool, reads: dict[str, int] | None = None) -> None:
    """Replay the first opening's reads (same cameras, same order, same counts), compare.

    The same read pattern matters: free-running cameras deliver what is newest when read.
    """
    how = "with seed=0 " if seed_kwarg else ""
    for name, expected in firsts.items():
        where = f"camera {name!r}"
        cam = backend.cameras.get(name)
        if cam is None:
            problems.add(where, "determinism", "missing on the second opening")
            continue
        try:
            frame, _ = cam.read()
            for _ in range(max(0, (reads or {}).get(name, 1) - 1)):
                cam.read()
        except Exception as exc:
            problems.add(where, "determinism", f"second opening: read() raised {exc!r}")
            continue
        img = np.asarray(frame.image)
        if img.dtype != expected.dtype or img.shape != expected.shape or \
                img.tobytes() != expected.tobytes():
            diff = (float(np.max(np.abs(img.astype(np.float64) - expected)))
                    if img.shape == expected.shape else "shape differs")
            problems.add(where, "determinism", f"opening twice {how}gave different first "
                         f"frames (max abs difference {diff}); seed every random source")
