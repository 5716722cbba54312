"""TUIO 1.1 and 2.0 encoding of the pipeline's results: pure, bytes out, no sockets (output stage).

Long module: the wire formats of both TUIO versions, and pwb's choices where the specs are
silent, are written down here once, beside the code that follows them.

:class:`TuioEncoder` turns one frame's tracked objects, cursors, blobs and 3D pointers into
OSC bundles (:mod:`pwb.output.osc`); :mod:`pwb.output.transport` sends them. It keeps the
little state TUIO needs: a frame counter, what was last sent per entity (a ``set`` goes
out only for entities that changed, the paper's "transmit updates only for objects whose
position changed"), the last observation (velocities and accelerations by finite
differences) and when the last full refresh was.

TUIO 1.1 (tuio.org/?specification), one bundle per profile per frame, in this order::

    /tuio/2Dobj source pwb@host
    /tuio/2Dobj alive s_id ...                         (every entity present)
    /tuio/2Dobj set s i x y a X Y A m r                ,siiffffffff  (changed ones only)
    /tuio/2Dcur set s x y X Y m                        ,sifffff
    /tuio/2Dblb set s x y a w h f X Y A m r            ,sifffffffffff
    /tuio/2Dobj fseq f_id

A bundle too large for one datagram is split as TUIO 1.1's reference server does: every
part repeats ``source`` and ``alive``, the parts before the last end with ``fseq -1``, the
last with the frame id.

An ``alive`` list is never split: TUIO 1.1 clients (the reference TuioClient, python-tuio)
take every ``alive`` as the complete list and remove each session it does not name, so
half a list would remove live sessions. The reference server (TUIO11_CPP ``TuioServer``)
writes the whole list into its fixed packet buffer (1500 bytes for a remote host, 4096 on
loopback) and oscpack throws ``OutOfBufferMemoryException`` when it does not fit: the
server dies. pwb defines what happens instead (:attr:`TuioEncoder.capacity`):

- a profile's capacity is the most sessions whose ids fill at most half a datagram beside
  the messages every part carries (:func:`frame_bytes`), so each part of a split frame
  still carries half a datagram of ``set`` messages (a list filling the whole datagram
  would leave room for one ``set`` per part: hundreds of datagrams a frame). At the
  1472-byte Ethernet limit that is 135 sessions per profile, at 65507 bytes over 6500;
- at start, a limit with a capacity under ``TuioOutput.min_alive_sessions`` in any
  profile is refused with the smallest limit that has it (:func:`min_datagram_bytes`;
  ``pwb run --max-datagram`` checks it before anything starts);
- in a frame with more sessions than a profile's capacity, the sessions the client
  already has are kept, then new ones in the order given up to the capacity; the rest are
  withheld: in neither ``alive`` nor ``set``, so for every client they are not on the desk
  yet, and appear (as new sessions) once there is room. A session once sent is never
  dropped while present, so no client sees an id vanish and come back. Withheld sessions
  are counted per profile (:attr:`TuioEncoder.withheld`, in ``pwb run``'s session report)
  and logged once per profile.

TUIO 2.0 (tuio.org/?tuio20, M. Kaltenbrunner, 2014) carries the 3D pointing ray, one
bundle per frame: ``/tuio2/frm`` first, the components, ``/tuio2/alv`` last::

    /tuio2/frm f_id time dim source          ,itis   frame id, OSC time tag, sensor
                                                     width << 16 | height, name:inst@addr
    /tuio2/p3d s_id tu_id c_id x y z x_ax y_ax z_ax radius [x_vel y_vel z_vel r_vel m_acc r_acc]
    /tuio2/alv s_id ...                      ,i...   every session alive

The spec: "The P3D message encodes an alternative 3D representation for pointers that
are used within the space that extends above the surface. The message includes an
additional Z coordinate as well as vector of the pointing direction. The radius attribute
refers to the spherical region of influence of the 3D pointer (encoded normalized to the
sensor height)"; ``tu_id`` is the user id in the upper 16 bits and the type id in the lower.
pwb's choices where the spec is silent, and its deviations:

- z (height above the glass) is normalised like the radius, by the desk's depth (the
  sensor height, TUIO's y extent): 0 on the glass, growing upwards, not clipped;
- ``(x_ax, y_ax, z_ax)`` is a *unit* vector in metric space along TUIO's axes (x right,
  y towards the user, z up), not scaled by the anisotropic x / y normalisation;
- the optional velocity group is always sent (strict clients then see one fixed type tag
  string, ``,iii`` and 13 ``f``); ``r_vel`` and ``r_acc`` (radius) are 0;
- this bundle holds only p3d components (objects, cursors and blobs go out on the TUIO 1.1
  profiles that today's clients implement), so ``alv`` lists the p3d sessions only;
- as in TUIO 1.1, a p3d is sent only when the ray changed (or on the full refresh), and
  a split frame's leading parts carry no ``alv`` (as the TUIO 2.0 reference server does).

Desk to TUIO coordinates (:func:`desk_to_tuio`): TUIO's (0, 0) is the top-left corner of
the surface *as the user sees it*, x growing to the right and y downwards, both 0..1.
The user stands at the desk's front edge looking at the projected image, so the image's
top is the far edge: TUIO (0, 0) is the far-left corner of the desk, (1, 1) the
near-right corner::

    x_tuio = x_m / width + 1/2          y_tuio = 1/2 - y_m / depth

(desk frame of :mod:`pwb.types`: origin at the centre, x to the user's right, y away from
the user). The y flip turns the desk's counter-clockwise angles (seen from above) into
TUIO's clockwise ones: ``a_tuio = -a_desk mod 2 pi``. Velocities are in TUIO units per
second; rotation speed A in turns per second and the accelerations m, r per second, as
TUIO 1.1's reference implementation (TuioObject.cpp) computes them.
"""

from __future__ import annotations

import logging
import math
import struct
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any
from urllib.parse import quote

from pwb.config import TUIO_OUTPUT, TuioOutput
from pwb.output import osc

if TYPE_CHECKING:
    from pwb.rig import Rig

log = logging.getLogger(__name__)

TWO_PI = 2.0 * math.pi
PROFILE_OBJ, PROFILE_CUR, PROFILE_BLB = "/tuio/2Dobj", "/tuio/2Dcur", "/tuio/2Dblb"
FRM, P3D, ALV = "/tuio2/frm", "/tuio2/p3d", "/tuio2/alv"
#: pwb's own message announcing a reconstructed mesh (see :func:`encode_mesh`).
MESH = "/pwb/mesh"
#: ``set`` type tags after the leading ``s`` ("set"): ids ``i``, every other value ``f``.
SET_TYPES = {PROFILE_OBJ: "sii" + "f" * 8, PROFILE_CUR: "si" + "f" * 5,
             PROFILE_BLB: "si" + "f" * 11}
#: s_id tu_id c_id, x y z, x_ax y_ax z_ax, radius, x_vel y_vel z_vel r_vel m_acc r_acc.
P3D_TYPES = "iii" + "f" * 13
DESK_WIDTH_M, DESK_DEPTH_M = 1.60, 1.20  # the reference rig; pass the rig's own


@dataclass(frozen=True)
class TuioObject:
    """An object tracked on the desk (``/tuio/2Dobj``), in desk units.

    Attributes
    ----------
    s_id : int
        Session id: one per appearance of an object on the desk, unique across profiles
        and never reused within a run (:class:`pwb.output.sessions.SessionIds`).
    class_id : int
        What the object was recognised as (``-1`` or any fixed id while unknown).
    x_m, y_m : float
        Centre on the desk (m, desk frame of :mod:`pwb.types`).
    angle_rad : float
        Orientation, counter-clockwise from the desk's +x axis seen from above.
    velocity_mps : (2,) float or None
        Desk velocity (m/s) if the tracker estimates it; None: differences of positions.
    omega_radps : float or None
        Turn rate (rad/s, counter-clockwise); None: differences of angles.
    """

    s_id: int
    class_id: int
    x_m: float
    y_m: float
    angle_rad: float = 0.0
    velocity_mps: tuple[float, float] | None = None
    omega_radps: float | None = None


@dataclass(frozen=True)
class TuioCursor:
    """A point on the desk (``/tuio/2Dcur``): e.g. the pointing ray's hit on the glass."""

    s_id: int
    x_m: float
    y_m: float
    velocity_mps: tuple[float, float] | None = None


@dataclass(frozen=True)
class TuioBlob:
    """An untagged region on the desk (``/tuio/2Dblb``): an unrecognised object's footprint.

    ``width_m`` is along ``angle_rad``, ``height_m`` across it; ``area_m2`` the region's
    area. Sent normalised as TUIO 1.1's reference does: w by the desk's width, h by its
    depth, f by its area.
    """

    s_id: int
    x_m: float
    y_m: float
    angle_rad: float
    width_m: float
    height_m: float
    area_m2: float
    velocity_mps: tuple[float, float] | None = None
    omega_radps: float | None = None


@dataclass(frozen=True)
class Pointer3D:
    """A 3D pointing ray (``/tuio2/p3d``): the fingertip and the unit pointing direction.

    Attributes
    ----------
    s_id : int
        Session id of the pointing arm (one per appearance).
    tip_m : (3,) float
        Fingertip in desk metres (z = height above the glass).
    direction : (3,) float
        Pointing direction in the desk frame; normalised by the encoder.
    type_id : int
        TUIO 2.0 pointer type (0 = undefined; the spec numbers fingers, hands, styli).
    user_id, component_id : int
        TUIO 2.0 user id (upper 16 bits of ``tu_id``) and component id; 0 = unset.
    """

    s_id: int
    tip_m: tuple[float, float, float]
    direction: tuple[float, float, float]
    type_id: int = 0
    user_id: int = 0
    component_id: int = 0


def desk_to_tuio(x_m: float, y_m: float, *, width_m: float = DESK_WIDTH_M,
                 depth_m: float = DESK_DEPTH_M) -> tuple[float, float]:
    """Desk metres to TUIO's normalised surface coordinates (module header: the convention).

    ``x = x_m / width + 1/2`` (0 at the left edge), ``y = 1/2 - y_m / depth`` (0 at the far
    edge, the top of the image as the user standing at the front edge sees it). Not
    clipped: a point off the desk gives a value outside 0..1.

    >>> desk_to_tuio(-0.8, 0.6)   # far-left corner
    (0.0, 0.0)
    >>> desk_to_tuio(0.8, -0.6)   # near-right corner, in front of the user's right hand
    (1.0, 1.0)
    """
    return x_m / width_m + 0.5, 0.5 - y_m / depth_m


def tuio_to_desk(x: float, y: float, *, width_m: float = DESK_WIDTH_M,
                 depth_m: float = DESK_DEPTH_M) -> tuple[float, float]:
    """The inverse of :func:`desk_to_tuio`: TUIO (x, y) to desk metres."""
    return (x - 0.5) * width_m, (0.5 - y) * depth_m


def desk_angle_to_tuio(angle_rad: float) -> float:
    """Counter-clockwise desk angle to TUIO's clockwise angle in ``[0, 2 pi)`` (float32-safe)."""
    a = (-angle_rad) % TWO_PI
    # an angle just below 2 pi rounds up to float32(2 pi), outside TUIO's range: that is 0
    return 0.0 if struct.unpack(">f", struct.pack(">f", a))[0] >= TWO_PI else a


def encode_mesh(s_id: int, path: str) -> bytes:
    """pwb's extension ``/pwb/mesh ,is s_id path``: a reconstructed mesh is ready.

    Not part of TUIO (TUIO clients ignore addresses they do not know). ``s_id`` is the
    ``/tuio/2Dobj`` session id of the object reconstructed; ``path`` is the glTF file's
    absolute path, percent-encoded like a URI path (``urllib.parse.unquote`` gives it back)
    so that any file name is plain ASCII. Sent once per mesh, as a bare message.
    """
    return osc.message(MESH, "is", s_id, quote(str(path), safe="/:._-~"))


def _osc_string_len(n_chars: int) -> int:
    return n_chars + 4 - n_chars % 4


def _profile_bytes(address: str, source: str) -> tuple[int, int]:
    """(bytes of a one-part frame of ``address`` with an empty alive list and no set,
    bytes of one set / p3d message)."""
    if address == P3D:
        name, _, addr = source.partition("@")
        frm = osc.message(FRM, "itis", 0, 0.0, 0, f"{name}:0@{addr or 'localhost'}")
        comp = (len(osc.osc_string(P3D)) + _osc_string_len(1 + len(P3D_TYPES))
                + 4 * len(P3D_TYPES))
        return osc.bundle_size([len(frm), len(osc.message(ALV, ""))]), comp
    types = SET_TYPES[address]  # "s" for "set", then the values
    one_set = (len(osc.osc_string(address)) + _osc_string_len(1 + len(types))
               + len(osc.osc_string("set")) + 4 * (len(types) - 1))
    fixed = [osc.message(address, "ss", "source", source), osc.message(address, "s", "alive"),
             osc.message(address, "si", "fseq", 0)]
    return osc.bundle_size([len(m) for m in fixed]), one_set


def _alive_extra(address: str, n: int) -> int:
    """Bytes ``n`` session ids add to an empty ``alive`` (``alv``) message."""
    tags = 1 if address == P3D else 2  # "," or ",s" before the ids' "i"s
    return _osc_string_len(tags + n) - _osc_string_len(tags) + 4 * n


def frame_bytes(address: str, n_sessions: int, *, source: str = "pwb@localhost") -> int:
    """The smallest datagram limit whose alive list carries ``n_sessions`` of one profile.

    The rule (module header): beside the messages every part carries (TUIO 1.1: ``source``,
    ``alive``, ``fseq``; TUIO 2.0: ``frm``, ``alv``), the session ids may fill at most half
    the datagram, and one ``set`` (``p3d``) must fit too; so every part of a split frame
    carries the whole alive list and at least half a datagram of ``set`` messages.
    """
    fixed, one = _profile_bytes(address, source)
    extra = _alive_extra(address, int(n_sessions))
    return fixed + max(2 * extra, extra + 4 + one)


def alive_capacity(address: str, limit: int, *, source: str = "pwb@localhost") -> int:
    """Most sessions the alive list of ``address`` carries in ``limit``-byte datagrams
    (:func:`frame_bytes`' rule; 0 when not even a frame without sessions fits)."""
    lo, hi = 0, 16384  # 16384 ids take 64 kB: more than a UDP datagram holds
    if frame_bytes(address, 0, source=source) > limit:
        return 0
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if frame_bytes(address, mid, source=source) <= limit:
            lo = mid
        else:
            hi = mid - 1
    return lo


def min_datagram_bytes(n_sessions: int | None = None, *, source: str = "pwb@localhost") -> int:
    """The smallest datagram limit that carries ``n_sessions`` (default
    ``TuioOutput.min_alive_sessions``) in every profile, with one ``set`` per part."""
    n = TUIO_OUTPUT.min_alive_sessions if n_sessions is None else int(n_sessions)
    return max(frame_bytes(a, n, source=source)
               for a in (PROFILE_OBJ, PROFILE_CUR, PROFILE_BLB, P3D))


class _Kinematics:
    """Last observation of one entity in TUIO units: velocities and accelerations by differences."""

    __slots__ = ("t", "p", "a", "vel", "speed", "rot", "m", "r")

    def __init__(self) -> None:
        self.t: float | None = None

    def observe(self, t: float, p: tuple[float, ...], a: float,
                vel: tuple[float, ...] | None, rot: float | None) -> None:
        dt = t - self.t if self.t is not None else 0.0
        if vel is None:
            vel = (tuple((q - q0) / dt for q, q0 in zip(p, self.p, strict=True)) if dt > 0
                   else tuple(0.0 for _ in p))
        if rot is None:
            turns = ((a - self.a) / TWO_PI + 0.5) % 1.0 - 0.5 if dt > 0 else 0.0
            rot = turns / dt if dt > 0 else 0.0
        speed = math.hypot(*vel)
        self.m = (speed - self.speed) / dt if dt > 0 else 0.0
        self.r = (rot - self.rot) / dt if dt > 0 else 0.0
        self.t, self.p, self.a, self.vel, self.speed, self.rot = t, p, a, vel, speed, rot


def _check_finite(address: str, item: Any, values: tuple) -> None:
    if not all(math.isfinite(float(v)) for v in values):
        raise ValueError(f"{address}: {item} has a non-finite coordinate; fix the stage that "
                         "produced it (TUIO clients cannot use NaN or infinity)")


def _angle_diff(a: float, b: float) -> float:
    return abs((a - b + math.pi) % TWO_PI - math.pi)


class _Profile:
    """State of one profile: alive entities, their kinematics, what was sent, the refresh clock."""

    def __init__(self, address: str, settings: TuioOutput):
        self.address, self.settings = address, settings
        self.kin: dict[int, _Kinematics] = {}
        self.sent: dict[int, Any] = {}
        self.alive: list[int] = []  # the ids of the last alive list sent
        self.refreshed_frame: int | None = None
        self.refreshed_t = 0.0

    def check(self, items: list) -> None:
        """Refuse two entities with one session id (before any state changes)."""
        ids = [int(it.s_id) for it in items]
        if len(set(ids)) != len(ids):
            dup = sorted({i for i in ids if ids.count(i) > 1})
            raise ValueError(f"{self.address}: session ids {dup} appear twice in one frame; "
                             "each entity needs its own s_id")

    def begin(self, items: list, t: float, frame_id: int) -> tuple[list[int], list]:
        """Ids alive (input order) and the items to ``set`` (changed, new, or all on refresh)."""
        ids = [int(it.s_id) for it in items]
        s = self.settings
        refresh = (self.refreshed_frame is None
                   or frame_id - self.refreshed_frame >= s.refresh_frames
                   or t - self.refreshed_t >= s.refresh_s)
        if refresh:
            self.refreshed_frame, self.refreshed_t = frame_id, t
        for gone in set(self.kin) - set(ids):
            del self.kin[gone]
            self.sent.pop(gone, None)
        changed = [it for it in items if refresh or it.s_id not in self.sent
                   or self.changed(self.sent[it.s_id], it)]
        for it in changed:
            self.sent[it.s_id] = it
        self.alive = ids
        return ids, changed

    def changed(self, old: Any, new: Any) -> bool:
        s = self.settings
        if isinstance(new, Pointer3D):
            return _p3d_changed(s, old, new)
        if math.hypot(new.x_m - old.x_m, new.y_m - old.y_m) > s.position_threshold_m:
            return True
        if isinstance(new, TuioObject) and (new.class_id != old.class_id or _angle_diff(
                new.angle_rad, old.angle_rad) > s.angle_threshold_rad):
            return True
        if isinstance(new, TuioBlob):
            return (_angle_diff(new.angle_rad, old.angle_rad) > s.angle_threshold_rad
                    or abs(new.width_m - old.width_m) > s.size_threshold_m
                    or abs(new.height_m - old.height_m) > s.size_threshold_m)
        return False


class TuioEncoder:
    """Stateful TUIO encoder: one :meth:`update` per pipeline frame, datagrams out.

    Parameters
    ----------
    desk_width_m, desk_depth_m : float
        The desk's active area (``rig.desk.width``, ``rig.desk.depth``).
    source : str
        TUIO 1.1 source, ``application@address``; TUIO 2.0's becomes ``application:0@address``.
    settings : TuioOutput
        Thresholds, refresh period, datagram limit (:data:`pwb.config.TUIO_OUTPUT`).

    Attributes
    ----------
    capacity : dict of str to int
        Per profile address, the most sessions its ``alive`` list can carry in one datagram
        (module header: an alive list is never split).
    withheld : dict of str to dict
        Per profile that had more sessions than its capacity: ``frames`` (how many frames
        withheld some), ``most`` (the most withheld in one frame), ``last_t``.

    Raises
    ------
    ValueError
        ``settings.max_datagram_bytes`` over 65507, or too small to carry
        ``settings.min_alive_sessions`` sessions in every profile (the message gives the
        smallest limit that does).

    Examples
    --------
    >>> enc = TuioEncoder(source="pwb@localhost")
    >>> dgrams = enc.update(0.0, objects=[TuioObject(1, 7, 0.0, 0.0)])
    >>> len(dgrams), enc.frame_id
    (1, 1)
    """

    def __init__(self, *, desk_width_m: float = DESK_WIDTH_M, desk_depth_m: float = DESK_DEPTH_M,
                 source: str = "pwb@localhost", settings: TuioOutput = TUIO_OUTPUT):
        if desk_width_m <= 0 or desk_depth_m <= 0:
            raise ValueError(f"desk size must be positive, got {desk_width_m} x {desk_depth_m} m")
        if settings.max_datagram_bytes > 65507:
            raise ValueError(f"max_datagram_bytes={settings.max_datagram_bytes} exceeds UDP's "
                             "65507-byte payload limit; set at most 65507")
        self.width_m, self.depth_m, self.settings = desk_width_m, desk_depth_m, settings
        self.source = source
        name, _, addr = source.partition("@")
        self.source2 = f"{name}:0@{addr or 'localhost'}"
        w, h = settings.sensor_px
        self.dim = ((w & 0xFFFF) << 16 | (h & 0xFFFF)) - (1 << 32 if w & 0x8000 else 0)
        self.frame_id = 0
        self._profiles = {a: _Profile(a, settings) for a in (PROFILE_OBJ, PROFILE_CUR,
                                                             PROFILE_BLB, P3D)}
        limit = settings.max_datagram_bytes
        self.capacity = {a: alive_capacity(a, limit, source=source) for a in self._profiles}
        need = settings.min_alive_sessions
        short = [a for a, n in self.capacity.items() if n < need]
        if short:
            least = min_datagram_bytes(need, source=source)
            raise ValueError(
                f"max_datagram_bytes={limit}: a {short[0]} datagram of that size carries "
                f"{self.capacity[short[0]]} sessions (its source, alive list, one set and "
                f"fseq), pwb needs room for {need} in every profile "
                f"(TuioOutput.min_alive_sessions). Give at least {least} bytes "
                "(1472 for an Ethernet MTU, 65507 on this machine)")
        self.withheld: dict[str, dict[str, float]] = {}

    @classmethod
    def from_rig(cls, rig: Rig, *, source: str = "pwb@localhost",
                 settings: TuioOutput = TUIO_OUTPUT) -> TuioEncoder:
        """An encoder for this rig's desk and under-desk camera (``/tuio2/frm`` dim)."""
        from dataclasses import replace

        settings = replace(settings, sensor_px=(rig.under_camera.width, rig.under_camera.height))
        return cls(desk_width_m=rig.desk.width, desk_depth_m=rig.desk.depth, source=source,
                   settings=settings)

    # --- frame -----------------------------------------------------------------------------

    def update(self, t: float, *, objects: list[TuioObject] | None = None,
               cursors: list[TuioCursor] | None = None, blobs: list[TuioBlob] | None = None,
               pointers: list[Pointer3D] | None = None,
               wall_time_s: float | None = None) -> list[bytes]:
        """Encode one frame.

        Parameters
        ----------
        t : float
            Frame time (s, any monotonic clock): velocities and the refresh period use it.
        objects, cursors, blobs, pointers : list or None
            Everything of that kind present this frame (an empty list removes them all);
            None skips the profile this frame (no new data for it, e.g. the side camera's
            frame has not come): nothing is sent for it and its state is kept.
        wall_time_s : float or None
            Unix time for ``/tuio2/frm`` (default: now, ``time.time()``; TUIO 2.0's time
            tag is wall-clock time, not the frame clock).

        Returns
        -------
        list of bytes
            OSC bundles, each at most ``settings.max_datagram_bytes``: 2Dobj, 2Dcur,
            2Dblb (TUIO 1.1), then the TUIO 2.0 p3d bundle, for the profiles given.
        """
        self.frame_id += 1
        out: list[bytes] = []
        for address, items in ((PROFILE_OBJ, objects), (PROFILE_CUR, cursors),
                               (PROFILE_BLB, blobs)):
            if items is not None:
                out += self._frame11(address, list(items), t)
        if pointers is not None:
            out += self._frame20(list(pointers), t,
                                 time.time() if wall_time_s is None else wall_time_s)
        return out

    def shutdown(self, wall_time_s: float | None = None) -> list[bytes]:
        """The last frame, as reacTIVision sends on exit: an empty ``alive`` per profile (and
        ``frm`` + empty ``alv``), so clients drop every session; the state is cleared."""
        self.frame_id += 1
        out = [osc.bundle([osc.message(a, "ss", "source", self.source),
                           osc.message(a, "s", "alive"),
                           osc.message(a, "si", "fseq", self.frame_id)])
               for a in (PROFILE_OBJ, PROFILE_CUR, PROFILE_BLB)]
        wall = time.time() if wall_time_s is None else wall_time_s
        out.append(osc.bundle([osc.message(FRM, "itis", self.frame_id, wall, self.dim,
                                           self.source2), osc.message(ALV, "")]))
        self._profiles = {a: _Profile(a, self.settings) for a in self._profiles}
        return out

    def report(self) -> dict:
        """The datagram limit, each profile's alive capacity, the sessions withheld."""
        return {"max_datagram_bytes": self.settings.max_datagram_bytes,
                "alive_capacity": dict(self.capacity),
                "sessions_withheld": {a: dict(w) for a, w in self.withheld.items()}}

    def _fit(self, address: str, items: list, t: float) -> list:
        """The items whose sessions fit the profile's alive list (module header): the ones
        the client has first, then new ones in order; the rest withheld and counted."""
        cap = self.capacity[address]
        if len(items) <= cap:
            return items
        known = set(self._profiles[address].alive)
        keep = {int(it.s_id) for it in items if int(it.s_id) in known}
        for it in items:
            if len(keep) >= cap:
                break
            keep.add(int(it.s_id))
        out = [it for it in items if int(it.s_id) in keep]
        w = self.withheld.setdefault(address, {"frames": 0, "most": 0, "last_t": t})
        if not w["frames"]:
            log.warning("%s: %d sessions, but a %d-byte datagram carries an alive list of %d; "
                        "%d withheld until there is room (raise the datagram limit, "
                        "pwb run --max-datagram, to send them all)", address, len(items),
                        self.settings.max_datagram_bytes, cap, len(items) - len(out))
        w["frames"] += 1
        w["most"] = max(w["most"], len(items) - len(out))
        w["last_t"] = t
        return out

    def _frame11(self, address: str, items: list, t: float) -> list[bytes]:
        prof = self._profiles[address]
        prof.check(items)
        items = self._fit(address, items, t)
        for it in items:
            _check_finite(address, it, (it.x_m, it.y_m, getattr(it, "angle_rad", 0.0)))
            u, v = desk_to_tuio(it.x_m, it.y_m, width_m=self.width_m, depth_m=self.depth_m)
            a = desk_angle_to_tuio(getattr(it, "angle_rad", 0.0))
            vel = self._velocity(it.velocity_mps)
            omega = getattr(it, "omega_radps", None)
            rot = None if omega is None else -omega / TWO_PI
            prof.kin.setdefault(int(it.s_id), _Kinematics()).observe(t, (u, v), a, vel, rot)
        ids, changed = prof.begin(items, t, self.frame_id)
        sets = [self._set11(address, it, prof.kin[it.s_id]) for it in changed]
        head = [osc.message(address, "ss", "source", self.source),
                osc.message(address, "s" + "i" * len(ids), "alive", *ids)]
        return self._split(head, sets, lambda last: [osc.message(
            address, "si", "fseq", self.frame_id if last else -1)])

    def _set11(self, address: str, it: Any, k: _Kinematics) -> bytes:
        (u, v), (vx, vy) = k.p, k.vel
        if address == PROFILE_OBJ:
            args = (it.class_id, u, v, k.a, vx, vy, k.rot, k.m, k.r)
        elif address == PROFILE_CUR:
            args = (u, v, vx, vy, k.m)
        else:
            w, h = it.width_m / self.width_m, it.height_m / self.depth_m
            f = it.area_m2 / (self.width_m * self.depth_m)
            args = (u, v, k.a, w, h, f, vx, vy, k.rot, k.m, k.r)
        return osc.message(address, SET_TYPES[address], "set", it.s_id, *args)

    def _frame20(self, items: list[Pointer3D], t: float, wall: float) -> list[bytes]:
        prof = self._profiles[P3D]
        prof.check(items)
        items = self._fit(P3D, items, t)
        for it in items:
            _check_finite(P3D, it, (*it.tip_m, *it.direction))
            x, y, z = (float(c) for c in it.tip_m)
            u, v = desk_to_tuio(x, y, width_m=self.width_m, depth_m=self.depth_m)
            prof.kin.setdefault(int(it.s_id), _Kinematics()).observe(
                t, (u, v, z / self.depth_m), 0.0, None, 0.0)
        ids, changed = prof.begin(items, t, self.frame_id)
        comps = [self._p3d(p, prof.kin[p.s_id]) for p in changed]
        head = [osc.message(FRM, "itis", self.frame_id, wall, self.dim, self.source2)]
        return self._split(head, comps, lambda last: [osc.message(
            ALV, "i" * len(ids), *ids)] if last else [])

    def _p3d(self, p: Pointer3D, k: _Kinematics) -> bytes:
        dx, dy, dz = (float(c) for c in p.direction)
        n = math.sqrt(dx * dx + dy * dy + dz * dz)
        if not n > 0 or not math.isfinite(n):
            raise ValueError(f"pointer {p.s_id}: direction {p.direction} has no length; "
                             "give the unit pointing direction (fingertip minus arm origin)")
        (u, v, zn), (vu, vv, vz) = k.p, k.vel
        tu_id = ((int(p.user_id) & 0xFFFF) << 16) | (int(p.type_id) & 0xFFFF)
        tu_id -= (1 << 32) if tu_id & 0x80000000 else 0
        radius = self.settings.pointer_radius_m / self.depth_m
        # axes as the TUIO coordinates run: x right, y towards the user (desk -y), z up
        return osc.message(P3D, P3D_TYPES, p.s_id, tu_id, p.component_id, u, v, zn,
                           dx / n, -dy / n, dz / n, radius, vu, vv, vz, 0.0, k.m, 0.0)

    def _velocity(self, vel: tuple[float, float] | None) -> tuple[float, float] | None:
        if vel is None:
            return None
        return float(vel[0]) / self.width_m, -float(vel[1]) / self.depth_m

    def _split(self, head: list[bytes], body: list[bytes], tail) -> list[bytes]:
        """One bundle ``head + body + tail(True)``, or several if over the datagram limit."""
        limit = self.settings.max_datagram_bytes
        last_tail = tail(True)
        whole = head + body + last_tail
        if osc.bundle_size([len(e) for e in whole]) <= limit:
            return [osc.bundle(whole)]
        mid_tail = tail(False)
        fixed = osc.bundle_size([len(e) for e in head + max(mid_tail, last_tail, key=len)])
        if body and fixed + 4 + max(len(b) for b in body) > limit:
            raise ValueError(f"{len(body)} entities do not fit {limit}-byte datagrams: the "
                             f"alive list alone takes {fixed} bytes. Raise "
                             "TuioOutput.max_datagram_bytes (at most 65507)")
        if not body:
            raise ValueError(f"the alive list alone takes {fixed} bytes, over the "
                             f"{limit}-byte datagram limit; raise TuioOutput.max_datagram_bytes")
        parts, chunk, size = [], [], fixed
        for b in body:
            if size + 4 + len(b) > limit:
                parts.append(chunk)
                chunk, size = [], fixed
            chunk.append(b)
            size += 4 + len(b)
        parts.append(chunk)
        return [osc.bundle(head + c + (last_tail if i == len(parts) - 1 else mid_tail))
                for i, c in enumerate(parts)]


def _p3d_changed(settings: TuioOutput, a: Pointer3D, b: Pointer3D) -> bool:
    if math.dist(a.tip_m, b.tip_m) > settings.position_threshold_m:
        return True
    if (a.type_id, a.user_id, a.component_id) != (b.type_id, b.user_id, b.component_id):
        return True
    da, db = (math.hypot(*p.direction) for p in (a, b))
    if not (da > 0 and db > 0):
        return True
    cos = sum(p * q for p, q in zip(a.direction, b.direction, strict=True)) / (da * db)
    return math.acos(max(-1.0, min(1.0, cos))) > settings.angle_threshold_rad
