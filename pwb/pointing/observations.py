"""What each view gives the geometry: typed, frozen observations.

Stage: pointing, the data between the stages. One frame of each camera is analysed once:

- the shadow frame (:func:`pwb.pointing.shadow_view.observe_shadow`) into a
  :class:`ShadowObservation`: every arm's region, its origin and fingertip in pixels and
  on the glass, and its width at the border;
- the light's rays through each shadow arm's origin and fingertip, imaged by the side
  camera (:func:`pwb.pointing.triangulation.light_lines`, geometry): :class:`LightLines`;
- the side frame, searched along those lines
  (:func:`pwb.pointing.side_view.observe_side`), into a :class:`SideObservation`: the
  side regions and, per shadow arm, a :class:`SideArm` (where the origin's light ray
  crosses the arm, the fingertip, the upper arm's edge points for its axis).

:mod:`pwb.pointing.triangulation` turns a :class:`ShadowArm` and a :class:`SideArm` into a
3D ray without looking at an image. Arrays are world metres (``*_world``, ``*_desk``) or
pixels ``(u, v)`` (``*_img``) as in :mod:`pwb.types`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pwb.pointing.border import ArmObservation, BorderAnalysis
from pwb.pointing.frozen import fast_init


def evolve(obj, **changes):
    """A copy of a frozen dataclass instance with some fields changed:
    ``dataclasses.replace`` for the classes here and :class:`pwb.pointing.ray.PointingRay`
    (no ``__post_init__``, no init-only fields), without its per-call overhead."""
    new = object.__new__(type(obj))
    d = new.__dict__
    d.update(obj.__dict__)
    for k, v in changes.items():
        if k not in d:
            raise TypeError(f"{type(obj).__name__} has no field {k!r}")
        d[k] = v
    return new


@fast_init
@dataclass(frozen=True, eq=False)
class ShadowArm:
    """One arm's shadow.

    Attributes
    ----------
    region : ArmObservation
        Origin, fingertip and touching segment in under-camera pixels, and the area.
    origin_desk, tip_desk : (3,) float64
        Origin and fingertip on the glass (world metres); a tracker may replace them by
        their filtered prediction (``dataclasses.replace``). The fingertip is the hand's
        pointing tip as modelled (:func:`pwb.pointing.limb.far_end_tips`: a pointing
        finger's tip, a flat hand's middle fingertip), the region's extreme point where
        the model finds no hand.
    width_m : float
        The shadow's width across itself where it touches the border (m): wider than
        ``max_border_width_m`` is two arms side by side merged into one region.
    wide_hand : bool
        The hand model found a hand wider than a finger (a flat hand or a fist: the tip is
        the hand modelled, not the extreme point); False for a pointing finger.
    """

    region: ArmObservation
    origin_desk: np.ndarray
    tip_desk: np.ndarray
    width_m: float
    wide_hand: bool = False
    #: (3,) float64 or None: a wide hand's tip as a fist's: where its centreline leaves
    #: the shadow (its front's centre), or its extreme point where that exit is not found
    #: (``tip_desk`` is a flat hand's, its middle fingertip,
    #: :func:`pwb.pointing.limb.far_end_tips`); None for a pointing finger.
    centre_desk: np.ndarray | None = None
    #: bool: the hand model found the hand's far end, so ``tip_desk`` is the hand modelled
    #: (a flat hand's middle fingertip) and ``centre_desk`` its front's centre; False where
    #: ``tip_desk`` is the region's extreme point (a pointing finger, or a wide hand whose
    #: far end was not found). A flag, not a test of ``centre_desk is tip_desk``: a
    #: tracker's filter rebuilds ``tip_desk`` (``dataclasses.replace``).
    far_end: bool = False
    #: (3,) float64 or None: a flat hand whose thumb the shadow shows: its middle
    #: fingertip on its middle finger's line (:mod:`pwb.pointing.flat_hand`) less
    #: ``tip_desk`` (an offset, so that it follows a tracker's filtered ``tip_desk``).
    #: ``tip_desk`` (the band's far end) still places the side view's search and the
    #: triangulation; the 3D tip is taken on the light's ray through this one
    #: (:func:`pwb.pointing.one_arm.arm_ray`). None otherwise.
    middle_offset_desk: np.ndarray | None = None

    @property
    def length_px(self) -> float:
        """Origin to fingertip in the under-camera image (px)."""
        return self.region.length_px


@fast_init
@dataclass(frozen=True, eq=False)
class ShadowObservation:
    """Every arm of one shadow frame.

    Attributes
    ----------
    arms : tuple of ShadowArm
        Left to right in the under-camera image.
    merged, untouched : int
        As :class:`~pwb.pointing.border.BorderAnalysis`.
    reason : str
        ``""`` when at least one arm was found, else why not.
    timestamp : float
        The frame's exposure time (s).
    """

    arms: tuple[ShadowArm, ...]
    merged: int = 0
    untouched: int = 0
    reason: str = ""
    timestamp: float = 0.0
    #: (H, W) float32 the shadow's change image, for measurements made only when needed
    #: (:func:`pwb.pointing.shadow_view.shadow_axis_edges`); None when not kept.
    change: np.ndarray | None = field(default=None, repr=False)


@fast_init
@dataclass(frozen=True, eq=False)
class LightLines:
    """The gesture light's rays through one shadow arm's origin and fingertip, sampled and
    projected into the side image.

    Attributes
    ----------
    light_world, origin_desk, tip_desk : (3,) float64
        The light ``L`` and the shadow points ``O``, ``F`` the rays run to.
    t : (N,) float64
        Ray parameters of the samples: ``L + t (P - L)``, from the highest arm point the
        light's ray can meet down to the glass (``t = 1``).
    origin_img, tip_img : (N, 2) float64
        The samples of the rays to ``O`` and to ``F`` in side-camera pixels.
    """

    light_world: np.ndarray
    origin_desk: np.ndarray
    tip_desk: np.ndarray
    t: np.ndarray = field(repr=False)
    origin_img: np.ndarray = field(repr=False)
    tip_img: np.ndarray = field(repr=False)

    def origin_point(self, t: float) -> np.ndarray:
        """(3,) the point ``L + t (O - L)`` on the light's ray to the shadow's origin."""
        L = self.light_world
        return L + t * (self.origin_desk - L)


@fast_init
@dataclass(frozen=True, eq=False)
class SideArm:
    """The side view of one shadow arm (side-camera pixels).

    Attributes
    ----------
    origin_img : (2,) float64
        The side region's origin on the left border (the paper's upper-arm point).
    tip_img : (2,) float64
        The fingertip (sub-pixel): next to the light's ray through the shadow's fingertip
        where the side view shows it, else the side region's farthest point.
    crossing_t : float or None
        Where the light's ray to the shadow's origin crosses the arm (the middle of the
        crossing), as its parameter ``t`` on :class:`LightLines`; None when the side view
        does not show the crossing whole.
    crossing_img : (2,) float64 or None
        That crossing point's image (the projection of ``L + crossing_t (O - L)``).
    axis_left_img, axis_right_img : (K, 2) float64 or None
        Sub-pixel edge points on both sides of the upper arm next to the crossing, paired
        by profile (:func:`pwb.pointing.side_view.axis_edges`); None without a crossing
        or when the edges are not found.
    """

    origin_img: np.ndarray
    tip_img: np.ndarray
    crossing_t: float | None = None
    crossing_img: np.ndarray | None = None
    axis_left_img: np.ndarray | None = field(default=None, repr=False)
    axis_right_img: np.ndarray | None = field(default=None, repr=False)
    #: (2,) unit direction of the upper arm's midline in the image (fitted with the
    #: edges), or None without them
    axis_dir_img: np.ndarray | None = field(default=None, repr=False)


@fast_init
@dataclass(frozen=True, eq=False)
class SideObservation:
    """One side frame, seen for the shadow arms it was searched for.

    Attributes
    ----------
    regions : BorderAnalysis
        The side frame's border-touching regions (with its change image).
    arms : tuple of (SideArm or None)
        One per shadow arm, in the shadow's order; None where no light lines were given
        (an arm not triangulated) or the side view shows no arm.
    region_labels : (H, W) int32 or None
        Connected regions of the (bridged) side change, 0 off the arm; computed when
        several arms were searched for (to tell whether they are seen apart).
    timestamp : float
        The frame's exposure time (s).
    """

    regions: BorderAnalysis
    arms: tuple[SideArm | None, ...] = ()
    region_labels: np.ndarray | None = field(default=None, repr=False)
    timestamp: float = 0.0
