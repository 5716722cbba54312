"""The device seam: camera and light-controller protocols, and ``open_backend(url)``.

Simulation (``twin``) and hardware (``drivers``) both implement these protocols; ``pwb``
depends on nothing else. Backends are plugins found by URL scheme through the
``pwb.backends`` entry-point group (see ``pyproject.toml``), so this module never imports
``twin`` or ``drivers``:

    ``twin:scenes/scenarios/demo.toml``    the Mitsuba digital twin playing a scenario
    ``replay:recordings/run1/``            a recorded folder through ``cv2.VideoCapture``

Ground truth travels beside a frame, never inside it (Gymnasium's ``obs, info``):
``Camera.read()`` returns ``(frame, info)``; ``info`` is ``{}`` on hardware and holds the
twin's truth in simulation. The pipeline must not read ``info``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Any, Protocol, runtime_checkable

from pwb.errors import BackendError
from pwb.types import CameraModel, Frame, LightState


@runtime_checkable
class Camera(Protocol):
    """A camera delivering :class:`~pwb.types.Frame` objects.

    ``read()`` blocks until the next frame and returns ``(frame, info)``. Frame indices
    increase by one and timestamps strictly increase. Raises :class:`BackendError` when the
    device is gone (the message says how to reconnect) and ``StopIteration`` at the end of
    a finite source (a recording, a scenario).
    """

    name: str
    width: int
    height: int

    def read(self) -> tuple[Frame, dict[str, Any]]: ...

    def close(self) -> None: ...


@runtime_checkable
class LightController(Protocol):
    """Switches the IR lights. At any time either ceiling lights or under lights are on.

    ``set_ceiling(k)`` turns ceiling light ``k`` on and every other ceiling light and the
    under lights off; ``set_ceiling(None)`` turns all ceiling lights off. ``set_under(True)``
    turns the under lights on and all ceiling lights off. ``state()`` reports what is on.
    """

    count: int

    def set_ceiling(self, k: int | None) -> None: ...

    def set_under(self, on: bool) -> None: ...

    def set_side(self, on: bool) -> None: ...

    def state(self) -> LightState: ...

    def close(self) -> None: ...


@dataclass
class Backend:
    """An opened set of devices: cameras by name and the light controller.

    Attributes
    ----------
    cameras : dict of str to Camera
        ``"under"`` (always) and ``"side"`` (where fitted).
    lights : LightController or None
        None for sources that cannot switch lights (a replay).
    nominal_models : dict of str to CameraModel
        The rig's nominal camera models, a starting point for calibration.
    url : str
        What was opened.
    rig : Rig or None
        The rig the devices belong to, where known.
    duration : float or None
        Length in seconds of a finite source (a scenario, a recording); None when live.
    frame_period : float or None
        Nominal seconds between frames of one camera.
    clock : callable or None
        ``clock()`` is "now" on the cameras' timebase (the time ``Frame.timestamp`` is
        measured on): ``time.monotonic`` for live devices stamped on grab, the simulation
        clock for the twin. Capture reads it right after a light switch returns, so that
        "settled" counts from the switch itself. None where there is no such clock (a
        replay).
    frame_latency_s : float
        How much earlier than its timestamp a frame's exposure may have started (exposure,
        readout, driver buffering). Live devices stamped on grab: about two frame periods;
        the twin stamps the exposure itself: 0. Capture waits this out beyond a light's ramp.
    truth_meshes : callable or None
        A simulation's ground truth: ``truth_meshes()`` gives ``{id: (t, pose, mesh)}``,
        each object's true mesh (trimesh, world metres) placed and lifted as rendered at its
        first placement (time ``t``, :class:`~pwb.types.Pose`). None for real devices.
    settle_s : float or None
        The lights' settle time measured on this rig's frames (``pwb doctor --backend``,
        :func:`pwb.bringup.use_light_timing`): from a switch command's return to full
        output on the frames' timebase, frame latency included. None: the rig's guess.
    restage : callable or None
        A simulation that can play another scenario without loading its scene again:
        ``restage(url, **options)`` opens ``url`` (same scheme, a scenario of the same
        rig) on this backend's loaded scene, its objects placed in it, and gives the
        frames a fresh ``open_backend(url, **options)`` gives; it works after
        :meth:`close` too, and this backend must not be read after it. Raises
        :class:`~pwb.errors.BackendError` when the scenario needs another scene (another
        rig, more objects): open it then. None for real devices and replays.
    """

    cameras: dict[str, Camera]
    lights: LightController | None
    nominal_models: dict[str, CameraModel] = field(default_factory=dict)
    url: str = ""
    rig: Any = None
    duration: float | None = None
    frame_period: float | None = None
    clock: Callable[[], float] | None = None
    frame_latency_s: float = 0.0
    truth_meshes: Callable[[], dict] | None = None
    settle_s: float | None = None
    restage: Callable[..., Backend] | None = None

    def close(self) -> None:
        for cam in self.cameras.values():
            cam.close()
        if self.lights is not None:
            self.lights.close()

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def available_schemes() -> dict[str, str]:
    """Backend URL schemes installed, mapped to their entry point target."""
    return {ep.name: ep.value for ep in entry_points(group="pwb.backends")}


def open_backend(url: str, **options: Any) -> Backend:
    """Open a backend from a URL-like string ``scheme:argument``.

    Parameters
    ----------
    url : str
        e.g. ``"twin:scenes/scenarios/demo.toml"`` or ``"replay:out/demo"``.
    **options
        Passed to the backend's opener (``realism=True``, ``seed=0``, ...).

    Raises
    ------
    BackendError
        Unknown scheme (the message lists the installed ones) or the backend failed to open.
    """
    scheme, sep, arg = url.partition(":")
    schemes = available_schemes()
    if not sep or scheme not in schemes:
        known = ", ".join(f"{s}:..." for s in sorted(schemes)) or "none (is pwb installed?)"
        raise BackendError(f"unknown backend {url!r}. Use one of: {known} "
                           "(e.g. twin:scenes/scenarios/demo.toml)")
    (ep,) = [e for e in entry_points(group="pwb.backends") if e.name == scheme]
    opener = ep.load()
    return opener(arg, **options)
