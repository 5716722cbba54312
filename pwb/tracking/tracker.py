"""The object tracker: frames in, persistent tracks of recognised objects out.

Stage: tracking, the per-frame loop. For each under-lit frame:

1. check it (:func:`~pwb.segmentation.normalise.check_frame`); a flagged frame changes
   nothing, so existing tracks survive it;
2. normalise, segment into blobs with sub-pixel contours, map them to desk metres and
   describe them (:mod:`pwb.tracking.signature`);
3. predict every track with its constant-velocity filter and associate blobs to tracks by
   distance (greedy nearest pairs inside a gate);
4. a track that has no object yet is recognised once its blob has settled
   (:class:`~pwb.tracking.stability.Stability`) and is not cut by the border; a track that
   has one checks its blob against that object alone, with an acceptance distance that
   grows the nearer the blob is to the prediction. Accepted but uncertain signatures are
   added to the object's model (online refinement). A track whose blob keeps failing its
   object is recognised afresh;
5. the filters take the blob's centroid and the fine angle; the reported position is the
   object's reference point (:func:`~pwb.tracking.pose.reference_point`).

Tracks keep their ids while their blob is missing for up to ``OBJECTS.max_missed``
frames (lifted, merged with a neighbour). A hand passing over an object does not hide it
in reflection mode: its blurred reflection is dropped by the per-blob threshold.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from pwb.calibration.under import UnderCalibration
from pwb.config import OBJECTS
from pwb.segmentation.blobs import Blob, border_zone, find_blobs
from pwb.segmentation.normalise import Normaliser, check_frame
from pwb.stageclock import StageClock
from pwb.tracking.filters import PoseFilter
from pwb.tracking.library import ObjectLibrary
from pwb.tracking.pose import estimate_angle
from pwb.tracking.recognition import acceptance, acceptance_for, decide, distance_at, rank
from pwb.tracking.signature import Shape, describe_all, radial_signature
from pwb.tracking.stability import Stability
from pwb.types import Frame

log = logging.getLogger(__name__)

#: A labelled track whose blob fails its object this many frames running is re-recognised.
RELABEL_AFTER = 5
#: A blob's area must lie within this fraction of the object's to move a labelled track
#: (a merge or a cut blob says nothing reliable about where the object is).
AREA_TOL = 0.25
#: A confirmed, settled track checks its signature against its object every this many
#: frames (in between, position and angle come from the centroid and one moment).
CHECK_EVERY = 8


@dataclass(frozen=True)
class Track:
    """One tracked object as the tracker reports it.

    Attributes
    ----------
    id : int
        Persistent id.
    name : str or None
        Recognised object, None while unknown.
    position : (2,) float64
        Desk ``(x, y)`` (m): the object's reference point once recognised (see
        :mod:`pwb.tracking.library`), the blob's centroid before.
    angle : float or None
        Orientation (rad) against the object's learned frame, modulo ``2 pi / fold``;
        None while unknown or for a round footprint.
    velocity : (2,) float64
        m/s.
    stable, cut : bool
        Blob settled; blob cut by the desk's border.
    distance : float
        Last signature distance to its object (m).
    age, missed : int
        Frames since creation; frames without a blob.
    """

    id: int
    name: str | None
    position: np.ndarray
    angle: float | None
    velocity: np.ndarray
    stable: bool
    cut: bool
    distance: float
    age: int
    missed: int


@dataclass(frozen=True)
class TrackerOutput:
    """What one :meth:`ObjectTracker.update` returns."""

    tracks: list[Track]
    flagged: bool = False
    reason: str = ""
    blobs: list[Blob] = field(default_factory=list)


class _TrackState:
    __slots__ = ("id", "name", "filt", "stability", "cut", "distance", "age", "missed",
                 "fails", "since_check", "ref_offset")

    def __init__(self, tid: int, shape: Shape):
        self.id = tid
        self.name: str | None = None
        self.filt = PoseFilter(shape.centroid, meas_m=OBJECTS.meas_sigma_m,
                               meas_rad=OBJECTS.meas_sigma_rad, accel=OBJECTS.accel_sigma,
                               ang_accel=OBJECTS.ang_accel_sigma)
        self.stability = Stability()
        self.cut = False
        self.distance = np.inf
        self.age = 0
        self.missed = 0
        self.fails = 0
        self.since_check = 0
        self.ref_offset = np.zeros(2)

    def report(self) -> Track:
        c = np.array([self.filt.x.p, self.filt.y.p])
        angle = self.filt.angle() if self.name is not None else None
        pos = c
        if self.name is not None and angle is not None and self.ref_offset.any():
            ca, sa = math.cos(angle), math.sin(angle)
            pos = c + np.array([ca * self.ref_offset[0] - sa * self.ref_offset[1],
                                sa * self.ref_offset[0] + ca * self.ref_offset[1]])
        return Track(self.id, self.name, pos, angle, np.array([self.filt.x.v, self.filt.y.v]),
                     self.stability.stable, self.cut, self.distance, self.age, self.missed)


class ObjectTracker:
    """Segmentation, recognition and tracking of objects on the glass.

    Parameters
    ----------
    calibration : UnderCalibration
        The under-desk view (background, white image, desk mapping).
    library : ObjectLibrary
        Learned objects; online refinement adds templates to it.
    refine : bool
        Online model refinement on (the default).
    clock : StageClock, optional
        Per-stage timing of :meth:`update` (a benchmark's profile); None, the default,
        times nothing. Stages: ``check``, ``normalise``, ``blobs`` (threshold, borders,
        per-blob Otsu), ``contours`` (sub-pixel), ``describe`` (desk mapping, area,
        centroid, moments), ``associate`` (prediction, pairing), ``recognition``
        (signatures against the library or the track's object), ``pose`` (fine angle),
        ``filters`` (track updates), ``tracks`` (bookkeeping, new tracks, the report).
    """

    def __init__(self, calibration: UnderCalibration, library: ObjectLibrary, *,
                 refine: bool = True, clock: StageClock | None = None):
        self.cal = calibration
        self.clock = clock
        self.library = library
        self.refine = refine
        self.normaliser = Normaliser(calibration.background, calibration.white)
        self.zone = border_zone(self.normaliser.active)
        px = calibration.metres_per_px()
        self.min_area_px = max(4, int(OBJECTS.min_area_m2 / (px * px)))
        self.min_hole_px = max(2.0, OBJECTS.min_hole_m2 / (px * px))
        self.tracks: list[_TrackState] = []
        self._next_id = 1
        self._t: float | None = None
        calibration.desk_map()  # build the lookup table now, not on the first frame

    def shapes(self, image: np.ndarray) -> tuple[list[Blob], list[Shape]]:
        """Blobs and their desk shapes in one (checked) frame image."""
        clk = self.clock
        norm = self.normaliser(image)
        if clk:
            clk.lap("normalise")
        blobs = find_blobs(norm, min_area_px=self.min_area_px, zone=self.zone,
                           min_hole_px=self.min_hole_px, clock=clk)
        if not blobs:
            if clk:
                clk.lap("describe")
            return blobs, []
        # every border of every blob mapped to the desk in one call, then described together
        rings = [r for b in blobs for r in (b.outer_img, *b.holes_img)]
        desk = self.cal.img_to_desk(np.concatenate(rings) if len(rings) > 1 else rings[0])
        regions, i0 = [], 0
        for b in blobs:
            ring_desk = []
            for r in (b.outer_img, *b.holes_img):
                ring_desk.append(desk[i0:i0 + len(r)])
                i0 += len(r)
            regions.append((ring_desk[0], tuple(ring_desk[1:])))
        shapes = describe_all(regions, desk)
        if clk:
            clk.lap("describe")
        return blobs, shapes

    def update(self, frame: Frame) -> TrackerOutput:
        """Process one under-lit frame; see the module header.

        A frame of the wrong shape or dtype, dark or saturated, is flagged
        (``flagged=True`` with the reason) and leaves every track as it was.
        """
        clk = self.clock
        if clk:
            clk.start()
        st = check_frame(frame.image, self.cal.shape)
        if not st.ok:
            log.warning("frame %d flagged: %s", frame.index, st.reason)
            if clk:
                clk.stop("check")
            return TrackerOutput([t.report() for t in self.tracks], True, st.reason)
        if clk:
            clk.lap("check")
        blobs, shapes = self.shapes(frame.image)
        dt = 0.0 if self._t is None else max(float(frame.timestamp) - self._t, 0.0)
        self._t = float(frame.timestamp)
        pred = np.array([t.filt.predict(dt) for t in self.tracks]).reshape(-1, 2)
        for t in self.tracks:
            t.filt.predict_angle(dt)
        pairs = self._associate(pred, shapes)
        if clk:
            clk.lap("associate")
        matched_t, matched_s = set(), set()
        for ti, si, d in pairs:
            self._update_track(self.tracks[ti], shapes[si], blobs[si], d)
            matched_t.add(ti)
            matched_s.add(si)
        keep = []
        for i, t in enumerate(self.tracks):
            if i not in matched_t:
                t.missed += 1
                t.stability.reset()
            t.age += 1
            if t.missed <= OBJECTS.max_missed:
                keep.append(t)
        for si, s in enumerate(shapes):
            if si not in matched_s:
                t = _TrackState(self._next_id, s)
                self._next_id += 1
                self._update_track(t, s, blobs[si], None)
                t.age = 1
                keep.append(t)
        self.tracks = keep
        out = TrackerOutput([t.report() for t in self.tracks if t.missed == 0], False, "",
                            blobs)
        if clk:
            clk.stop("tracks")
        return out

    def _associate(self, pred: np.ndarray, shapes: list[Shape]) -> list[tuple[int, int, float]]:
        """Greedy nearest pairs (track, shape, distance) inside the gate."""
        if not len(pred) or not shapes:
            return []
        c = np.array([s.centroid for s in shapes])
        d = np.hypot(pred[:, None, 0] - c[None, :, 0], pred[:, None, 1] - c[None, :, 1])
        out = []
        order = np.argsort(d, axis=None)
        used_t, used_s = set(), set()
        for k in order:
            ti, si = divmod(int(k), len(shapes))
            if d[ti, si] > OBJECTS.gate_m:
                break
            if ti in used_t or si in used_s:
                continue
            used_t.add(ti)
            used_s.add(si)
            out.append((ti, si, float(d[ti, si])))
        return out

    def _update_track(self, t: _TrackState, shape: Shape, blob: Blob, d: float | None) -> None:
        clk = self.clock
        t.missed = 0
        t.cut = blob.cut
        stable = t.stability.update(shape.area, blob.mean_intensity)
        if t.name is None:
            if stable and not blob.cut:
                if clk:
                    clk.lap("tracks")
                m = decide(rank(shape, self.library))
                if clk:
                    clk.lap("recognition")
                if m.name is not None:
                    self._accept(t, shape, m.name, m.distance, m.angle, d)
                    return
            t.filt.update(shape.centroid)
            return
        model = self.library.models[t.name]
        if blob.cut or abs(shape.area - model.area) > AREA_TOL * model.area:
            t.fails += 1
            return  # a merged or cut blob: coast on the prediction
        predicted = t.filt.angle()
        if clk:
            clk.lap("tracks")
        if model.fold == 0:
            angle = 0.0
        elif model.moment_index >= 0 and predicted is not None:
            angle = estimate_angle(shape, model, predicted)
            if clk:
                clk.lap("pose")
        else:
            (c,) = rank(shape, self.library, only=t.name)
            angle = c.angle
            if clk:
                clk.lap("recognition")
        t.since_check += 1
        if stable and t.fails == 0 and t.since_check < CHECK_EVERY:
            # identity not in doubt: position and angle only (tracking informs recognition)
            t.filt.update(shape.centroid)
            if model.has_angle:
                t.filt.update_angle(angle, model.period())
            if clk:
                clk.lap("filters")
            return
        dist, _ = distance_at(shape, model, angle)
        if clk:
            clk.lap("recognition")
        if dist < acceptance_for(model, acceptance(d)):
            self._accept(t, shape, t.name, dist, angle, d)
            return
        t.fails += 1
        t.distance = dist
        if t.fails >= RELABEL_AFTER and stable:
            log.info("track %d no longer looks like %s (%.1f mm); recognising afresh",
                     t.id, t.name, dist * 1e3)
            t.name = None
            t.filt.clear_angle()
            t.ref_offset = np.zeros(2)
        t.filt.update(shape.centroid)

    def _accept(self, t: _TrackState, shape: Shape, name: str, distance: float, angle: float,
                d: float | None) -> None:
        """Confirm ``name`` for a track with a blob at ``distance`` and fine ``angle``."""
        model = self.library.models[name]
        t.since_check = 0
        if t.name != name:
            t.name = name
            t.filt.clear_angle()
            # tracks recognised together would check together every CHECK_EVERY frames
            # (a spike in that frame's time): the first check comes up to CHECK_EVERY - 1
            # frames later by id, which spreads them over the frames
            t.since_check = -(t.id % CHECK_EVERY)
        t.fails = 0
        t.distance = distance
        t.ref_offset = model.ref_offset
        t.filt.update(shape.centroid)
        if not model.has_angle:
            t.filt.update_angle(0.0, 2 * np.pi)
            if self.clock:
                self.clock.lap("filters")
            return
        t.filt.update_angle(angle, model.period())
        if self.clock:
            self.clock.lap("filters")
        if self.refine and distance >= OBJECTS.certain_rms_m and t.stability.stable:
            # online refinement: remember the signature that caused doubt (paper, sec. 5)
            model.add_template(radial_signature(shape.outer_desk, shape.centroid,
                                                offset=angle))
            log.debug("%s: added a template (%.1f mm), %d now", name, distance * 1e3,
                      len(model.templates))
            if self.clock:
                self.clock.lap("recognition")
        del d
