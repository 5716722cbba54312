"""The interaction state machine of the paper (sections 7, 9, 10): which mode, which lights.

:class:`ModeMachine` is pure: one :class:`Observation` per frame in (what the stages saw),
one :class:`ModeCommand` out (the mode, the lights to switch on, the virtual button). The
live loop owns the cameras and lights; this class only decides.

::

               detached shadow for object_dwell_s
    GESTURE  ------------------------------------>  OBJECT  <-- capture done / timeout --+
    (ceiling gesture light + side light)            (under-desk lights)                  |
       ^                                              |  hand over the button              |
       +------- no object for empty_dwell_s ----------+  for button_dwell_s --> CAPTURE --+

- **GESTURE**: one ceiling light (the rig's gesture light) and the side spotlight: the arm
  casts a shadow on the desk and is lit for the side camera. A shadow region that touches
  no image border cannot be an arm (an arm joins the body, beyond the front edge): an
  object lies on the desk. Kept for ``object_dwell_s``, it switches to OBJECT.
- **OBJECT**: ceiling lights off, under-desk lights on, so arms cast no shadow that would
  disturb the contours; the object tracker counts the objects. None for
  ``empty_dwell_s``: the object was taken away, back to GESTURE. A newly placed object
  gets a virtual button beside it (:func:`place_button`); a hand's reflection over the
  button for ``button_dwell_s`` starts a capture.
- **CAPTURE**: the 3D reconstruction's shadow capture. The loop switches each ceiling light
  in turn (:attr:`ModeCommand.capture_lights`) and reports ``capture_done``; back to
  OBJECT then, or after ``capture_timeout_s``.

Which observation counts depends on the mode, because the lights decide what the cameras
can see: ``detached_shadow`` comes from the shadow frame (GESTURE only: in OBJECT mode no
ceiling light is on); ``objects_present``, ``new_object`` and ``hand_over_button`` come
from the under-lit reflection frame (OBJECT only). Every transition is logged (``logging``,
level INFO) with its reason and kept in :attr:`ModeMachine.transitions`.
"""

from __future__ import annotations

import enum
import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING

from pwb.config import MODES, Modes
from pwb.types import LightState

if TYPE_CHECKING:
    from pwb.rig import Rig

log = logging.getLogger(__name__)


class Mode(enum.StrEnum):
    """The three interaction modes of the paper."""

    GESTURE = "gesture"
    OBJECT = "object"
    CAPTURE = "capture"


@dataclass(frozen=True)
class DeskRect:
    """An axis-aligned rectangle on the desk (m, desk frame): ``x0..x1`` by ``y0..y1``."""

    x0: float
    y0: float
    x1: float
    y1: float

    def __post_init__(self) -> None:
        if not (self.x0 <= self.x1 and self.y0 <= self.y1):
            raise ValueError(f"DeskRect needs x0 <= x1 and y0 <= y1, got {self}")

    @property
    def center(self) -> tuple[float, float]:
        return (self.x0 + self.x1) / 2, (self.y0 + self.y1) / 2

    def contains(self, x_m: float, y_m: float) -> bool:
        return self.x0 <= x_m <= self.x1 and self.y0 <= y_m <= self.y1


@dataclass(frozen=True)
class Observation:
    """What the stages saw in one frame (fields a mode does not use are ignored).

    Attributes
    ----------
    t : float
        Frame time (s, the backend's clock; non-decreasing).
    arm_touching_border : bool
        GESTURE: a shadow touches the image's front-edge border (an arm over the desk).
    detached_shadow : bool
        GESTURE: a shadow region touches no border (an object on the desk).
    objects_present : int
        OBJECT: how many objects the object tracker sees.
    new_object : DeskRect or None
        OBJECT: the footprint of an object newly placed on the desk this frame.
    hand_over_button : bool
        OBJECT: a hand's reflection overlaps the virtual button (:attr:`ModeCommand.button`).
    capture_done : bool
        CAPTURE: the shadow capture has finished.
    """

    t: float
    arm_touching_border: bool = False
    detached_shadow: bool = False
    objects_present: int = 0
    new_object: DeskRect | None = None
    hand_over_button: bool = False
    capture_done: bool = False


@dataclass(frozen=True)
class Transition:
    """One mode change: when, from, to and why."""

    t: float
    from_mode: Mode
    to_mode: Mode
    reason: str


@dataclass(frozen=True)
class ModeCommand:
    """What the loop should do this frame.

    Attributes
    ----------
    mode : Mode
    lights : LightState
        Lights to have on. In CAPTURE all off: the capture switches ``capture_lights``
        itself, one at a time.
    button : DeskRect or None
        The virtual button to project and to test hands against (OBJECT mode).
    track_arm : bool
        Run the pointing stage (GESTURE mode with an arm in view).
    capture_lights : tuple of int
        CAPTURE: the ceiling lights to switch in turn; empty otherwise.
    """

    mode: Mode
    lights: LightState
    button: DeskRect | None = None
    track_arm: bool = False
    capture_lights: tuple[int, ...] = ()


def place_button(footprint: DeskRect, *, desk_width_m: float, desk_depth_m: float,
                 settings: Modes = MODES) -> DeskRect:
    """The virtual button's square beside an object's footprint, inside the desk.

    To the user's right of the object (``+x``), ``button_gap_m`` away, vertically centred
    on it; to its left where the right leaves less than ``button_margin_m`` to the desk's
    edge; clamped inside the desk when neither side has room (a very wide object).
    """
    s, g, mg = settings.button_size_m, settings.button_gap_m, settings.button_margin_m
    xmax, ymax = desk_width_m / 2 - mg, desk_depth_m / 2 - mg
    x0 = footprint.x1 + g
    if x0 + s > xmax:
        x0 = footprint.x0 - g - s
        if x0 < -xmax:
            x0 = xmax - s
    y0 = min(max(footprint.center[1] - s / 2, -ymax), ymax - s)
    return DeskRect(x0, y0, x0 + s, y0 + s)


class _Dwell:
    """How long a condition has held, on the frame clock."""

    def __init__(self) -> None:
        self.since: float | None = None

    def hold(self, cond: bool, t: float) -> float:
        """Seconds the condition has held at ``t`` (0 at its first frame); -1 when false."""
        if not cond:
            self.since = None
            return -1.0
        if self.since is None:
            self.since = t
        return t - self.since


class ModeMachine:
    """The paper's mode switching, fed one :class:`Observation` per frame.

    Parameters
    ----------
    n_ceiling : int
        Number of ceiling lights (the capture switches each in turn).
    gesture_light : int
        The ceiling light used in GESTURE mode.
    desk_width_m, desk_depth_m : float
        The desk's active area, to keep the virtual button on it.
    settings : Modes
        Dwell times and the button's size (:data:`pwb.config.MODES`).

    Examples
    --------
    >>> mm = ModeMachine()
    >>> mm.update(Observation(0.0, detached_shadow=True)).mode.value
    'gesture'
    >>> mm.update(Observation(0.6, detached_shadow=True)).mode.value
    'object'
    >>> mm.transitions[0].reason
    'a shadow touching no border for 0.60 s: an object lies on the desk'
    """

    def __init__(self, *, n_ceiling: int = 7, gesture_light: int = 0,
                 desk_width_m: float = 1.60, desk_depth_m: float = 1.20,
                 settings: Modes = MODES):
        if not 0 <= gesture_light < n_ceiling:
            raise ValueError(f"gesture_light {gesture_light} is not one of the {n_ceiling} "
                             f"ceiling lights (0..{n_ceiling - 1}); fix [ceiling] in the rig")
        self.n_ceiling, self.gesture_light = n_ceiling, gesture_light
        self.desk_width_m, self.desk_depth_m, self.settings = desk_width_m, desk_depth_m, settings
        self.mode = Mode.GESTURE
        self.button: DeskRect | None = None
        self.transitions: list[Transition] = []
        self._t: float | None = None
        self._entered = 0.0
        self._detached, self._empty, self._touch = _Dwell(), _Dwell(), _Dwell()

    @classmethod
    def from_rig(cls, rig: Rig, settings: Modes = MODES) -> ModeMachine:
        """A machine for this rig's ceiling lights and desk."""
        return cls(n_ceiling=len(rig.ceiling.positions), gesture_light=rig.ceiling.gesture_light,
                   desk_width_m=rig.desk.width, desk_depth_m=rig.desk.depth, settings=settings)

    def update(self, obs: Observation) -> ModeCommand:
        """Advance by one frame; at most one transition per frame."""
        t = float(obs.t)
        if self._t is not None and t < self._t:
            raise ValueError(f"observation time went back from {self._t} to {t} s; feed "
                             "frames in order, on one clock")
        if self._t is None:
            self._entered = t
        self._t = t
        s = self.settings
        if self.mode is Mode.GESTURE:
            held = self._detached.hold(obs.detached_shadow, t)
            if held >= s.object_dwell_s:
                self._switch(t, Mode.OBJECT, f"a shadow touching no border for {held:.2f} s: "
                             "an object lies on the desk")
        elif self.mode is Mode.OBJECT:
            self._object(obs, t)
        else:
            if obs.capture_done:
                self.button = None
                self._switch(t, Mode.OBJECT, "capture done")
            elif t - self._entered >= s.capture_timeout_s:
                self._switch(t, Mode.OBJECT, f"capture not done within {s.capture_timeout_s:g}"
                             " s: gave up (the button stays for another try)")
        return self.command(obs)

    def _object(self, obs: Observation, t: float) -> None:
        s = self.settings
        if obs.new_object is not None:
            self.button = place_button(obs.new_object, desk_width_m=self.desk_width_m,
                                       desk_depth_m=self.desk_depth_m, settings=s)
            self._touch = _Dwell()
            log.info("virtual button at x %.3f..%.3f, y %.3f..%.3f m for a new object",
                     self.button.x0, self.button.x1, self.button.y0, self.button.y1)
        if obs.objects_present <= 0:
            self.button = None
        empty = self._empty.hold(obs.objects_present <= 0, t)
        touch = self._touch.hold(self.button is not None and obs.hand_over_button, t)
        if empty >= s.empty_dwell_s:
            self._switch(t, Mode.GESTURE, f"no object for {empty:.2f} s: "
                         "the object was taken away")
        elif touch >= s.button_dwell_s:
            self._switch(t, Mode.CAPTURE, f"a hand over the virtual button for {touch:.2f} s: "
                         "reconstruct the object")

    def _switch(self, t: float, to: Mode, reason: str) -> None:
        tr = Transition(t, self.mode, to, reason)
        self.transitions.append(tr)
        log.info("mode %s -> %s at t=%.3f s: %s", tr.from_mode.value, to.value, t, reason)
        self.mode, self._entered = to, t
        if to is Mode.GESTURE:
            self.button = None
        self._detached, self._empty, self._touch = _Dwell(), _Dwell(), _Dwell()

    def command(self, obs: Observation | None = None) -> ModeCommand:
        """The command for the current mode (``obs`` only for ``track_arm``)."""
        if self.mode is Mode.GESTURE:
            return ModeCommand(Mode.GESTURE, LightState((self.gesture_light,), False, True),
                               track_arm=bool(obs and obs.arm_touching_border))
        if self.mode is Mode.OBJECT:
            return ModeCommand(Mode.OBJECT, LightState((), True, False), button=self.button)
        return ModeCommand(Mode.CAPTURE, LightState(), button=self.button,
                           capture_lights=tuple(range(self.n_ceiling)))
