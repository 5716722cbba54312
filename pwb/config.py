"""Pipeline settings and every tolerance, each with its reason (trimesh's ``tol`` idea).

Geometry lives in the rig file (:mod:`pwb.rig`); what the algorithms choose lives here, one
frozen dataclass per stage. Each stage's package owns its section below; values are plain
numbers in metres, radians, seconds or pixels as their names say.

Long module: every stage's settings stay in the one file an operator reads to see what
pwb chooses; each section is a dataclass with its reasons beside its values.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FrameChecks:
    """What makes a frame unusable (all fractions of full scale)."""

    #: A frame whose 99th percentile is below this is dark: a light is out or the lens capped.
    dark_p99: float = 0.02
    #: More than this fraction of pixels at full scale: saturated (exposure far too long).
    saturated_fraction: float = 0.5


FRAME_CHECKS = FrameChecks()

# --- sections owned by the stages: segmentation/tracking, pointing, reconstruction ---------


@dataclass(frozen=True)
class Reconstruction:
    """Shadow capture, shadow polygons and the visual hull (``pwb.reconstruction``)."""

    #: Normalised shadow level of a shadow border: point lights cast hard shadows, so the
    #: box-filtered edge crosses half the lit level at the true edge (sub-pixel, unbiased).
    shadow_level: float = 0.5
    #: Gaussian smoothing (px) of the normalised image before tracing. 0: none. A blur of a
    #: pixel fills lit gaps a pixel wide and lifts dark strokes a pixel wide above the level
    #: (ears, tails and legs vanish from the hull): the border is smoothed along its length
    #: instead (``ring_smooth_px``).
    contour_smooth_px: float = 0.0
    #: The normalised image is traced on a grid this many times finer than the pixels,
    #: cubic (Catmull-Rom) between them: the level crossing then follows the box-filtered
    #: image closely enough that a one-pixel gap keeps its width within ~10 % at any
    #: sub-pixel phase (linear interpolation: lost where it straddles two pixels, a quarter
    #: narrower on average). 1: marching squares on the pixels.
    trace_upsample: int = 3
    #: The fine trace's border points move onto the edge that the partial areas of a
    #: window of ``3 x (2 n + 1)`` pixels across them give, ``n`` up to this (whole px;
    #: :func:`~pwb.reconstruction.border_mass.refine_ring_by_mass`): the level crossing
    #: interpolated between pixels lands up to ~0.1 px off a box-filtered edge by its
    #: phase in the pixel, the partial areas within ~0.01 px (isolated edges; at gaps and
    #: strokes a pixel or two wide the crossing stays). Measured on the twin's organic set
    #: (320x240, 2 poses each, calibrated camera and lights, same frames): exact
    #: box-filtered shadows of the hand (no noise, no simplification) miss 0.63 % -> 0.23 %
    #: of its volume (0.93 % -> 0.64 % simplified); at the twin's 4 samples per pixel
    #: (border noise ~0.1 px, which dominates) missed volume max 1.77 % -> 1.57 %, pipeline /
    #: floor max 1.29 -> 1.27; at 8 samples 1.13 % -> 0.96 % (ratio 1.21 both); at 640x480
    #: 0.51 % -> 0.49 % (ratio 1.11 both); the cone and pyramid (blurred trace) unchanged.
    #: Costs ~1 ms a view on the shared machine (untimed idle). 0: off.
    border_mass_px: float = 3.0
    #: Traced rings enclosing less than this (pixels^2) are noise, dropped. Measured on the
    #: twin's frames (320x240 and 640x480, the organic set): the sampling noise makes rings
    #: of 0.00-0.02 px^2 at saddle points; the smallest real holes traced were 0.4 px^2 and
    #: a hole of one pixel^2 on a pixel traces as ~1 px^2. Nothing else filters by area:
    #: holes of any size above this are kept.
    min_ring_area_px: float = 0.5
    #: Smoothing along each traced border (px of its length; ``2 G - G G``, which keeps a
    #: round border's radius): the border noise, measured on the twin's frames as 0.14 px
    #: (standard deviation across the border, uncorrelated beyond ~1 px along it: the
    #: renderer's four samples a pixel), falls to 0.12 px and the polygons' vertices by a
    #: third; corners round by ~0.2 px. 0: off.
    ring_smooth_px: float = 1.0
    #: ... not where the border's radius is under this (px; ``smooth_ring``): it pulled tips
    #: in there (0.09 px, unsmoothed 0.04) and filled gap ends (0.30, 0.18). 0: everywhere.
    ring_keep_radius_px: float = 2.0
    #: The fine trace's border points where the shadow is convex (tips, corners) move out
    #: by this times their curvature (px^2 times 1/px, the curvature read over +-1 px and
    #: capped at 1/px; :func:`~pwb.reconstruction.tip_bias.undo_tip_shrink`): the level
    #: crossing of the blurred image lies inside a convex border by half the blur's
    #: variance times the curvature. Measured (issue 16, session ten, docs/hull_accuracy.md;
    #: twin's organic set, 320x240, 3 poses, traced rings against the exact shadows):
    #: the traced border sits at ~-0.08 px^2 times the curvature at 4 and at 64 samples a
    #: pixel alike. Off (0) by default: at 0.08 the hand's missed volume falls 1.62 % ->
    #: 1.49 % at 320x240 (pipeline / floor 1.257 -> 1.253), the figure's 1.48 -> 1.37 %
    #: (1.151 -> 1.157), the dog's 0.96 -> 0.91 % (1.040 -> 1.047); at 640x480, where convex
    #: stretches are 7-8 % of the border, the hand's 0.47 -> 0.46 % for 1.076 -> 1.087, a
    #: worse trade than ``containment_margin_px`` there. Nowhere near issue 16's 0.1 %:
    #: missed volume is the flat borders' noise (73-88 % of it, unbiased).
    tip_shrink_px2: float = 0.0
    #: Holes under this area (px^2) take their area from the pixels' mass (the sum of the
    #: normalised image around them, :func:`~pwb.reconstruction.shadow_trace.hole_area_from_mass`):
    #: the level crossing of a hole a pixel or two across pulls in at its ends.
    hole_mass_max_px: float = 20.0
    #: Lit-level model: a polynomial of this degree in (u, v), fitted to block medians.
    #: Inverse-square fall-off, cosine and vignetting are smooth over the desk; 4 leaves
    #: < 1 % residual, and a 1 % level error moves a hard edge by ~0.01 px.
    lit_fit_degree: int = 4
    #: Block size (px) of the lit-level fit (blocks: few, so the fit costs < 1 ms).
    lit_fit_block_px: int = 8
    #: Blocks darker than this fraction of the current fit are shadow, excluded from it.
    lit_fit_reject: float = 0.8
    #: A lit level below this (fraction of full scale) cannot be normalised: dark frame.
    min_lit_level: float = 0.03
    #: A view whose whole shadow is smaller than 4 times this on the desk (m^2) is flagged
    #: degenerate (2 cm^2 is 8 px at 320x240, far below any object's footprint). Not an
    #: area filter on holes or pieces: those go by ``min_ring_area_px``.
    min_region_area_m2: float = 2e-4
    #: Polygon simplification (Douglas-Peucker, area kept ring by ring) tolerance on the
    #: desk (m); None: ``simplify_tol_px`` pixels at the image centre's footprint.
    simplify_tol_m: float | None = None
    #: ... in pixels. Douglas-Peucker picks the vertices, then each span's vertices move to
    #: the corners of its least-squares line (``simplify_refit``): the lines average the
    #: border's noise (0.12-0.14 px after ``ring_smooth_px``) instead of running through
    #: noisy samples, so the span may be twice the noise. Measured on the twin's organic set
    #: (320x240, 2 poses each, true camera and lights): 0.3 px refitted has 30 % fewer
    #: vertices than 0.15 px plain (the hull's intersection 30 % cheaper) and no worse
    #: accuracy (pipeline / floor max 1.36 -> 1.31, missed volume max 2.23 % -> 2.03 %);
    #: 0.4 px misses up to 2.35 %. At 320x240 1.5 mm on the desk (was a fixed 1.5 mm
    #: plain: on exact shadows that alone missed 0.2-1 % of the organic objects' volume).
    simplify_tol_px: float = 0.3
    #: Douglas-Peucker's vertices moved to the corners of the least-squares lines through
    #: each span's border points (:func:`~pwb.reconstruction.simplify._fitted_rings`).
    #: False: plain Douglas-Peucker.
    simplify_refit: bool = True
    #: The fine trace's simplified polygon holds its traced border: each span's line moved
    #: out by the largest excursion of the parabola fitted to its samples
    #: (:mod:`pwb.reconstruction.contain`), in place of the refit and the area-keeping
    #: offset (``containment_margin_px`` is then added to every span's shift), at
    #: ``contain_tol_px``. False: ``simplify_refit`` and the area kept. Off: it trades
    #: pipeline / floor for missed volume (issue 16; twin, organic set, three poses each,
    #: the same stored frames, worst object; 320x240 | 640x480): today 1.22, 1.59 % |
    #: 1.11, 0.47 %; contained at 0.2 px (the same CPU time as today) 1.30, 1.06 % |
    #: 1.17, 0.30 %; at 0.1 px (+30 % CPU) 1.25, 1.28 % | 1.12, 0.36 %. A uniform margin
    #: buys less: 0.03 px, 1.31, 1.06 % on the hand (contained at 0.2 px: 1.30, 1.02 %).
    #: At 64 samples a pixel (almost no border noise) containment at 0.05 px takes the
    #: hand to 0.22 % (1.16). See :mod:`pwb.reconstruction.contain` for the sweep.
    simplify_contain: bool = False
    #: The fine trace's simplification tolerance (px) where ``simplify_contain`` is on
    #: (``simplify_tol_px`` otherwise): a contained span's cost is its arc's bulge past
    #: the chord, which falls with the span's square.
    contain_tol_px: float = 0.2
    #: ... plus this many times the parabola's own uncertainty (its residual RMS over the
    #: square root of the span's length in ``contain_corr_px``). 0: the fit alone.
    contain_noise_k: float = 0.0
    #: Correlation length (px) of the border's noise along it: measured on the twin
    #: (4 samples a pixel against 64, the same poses) the traced border's noise correlates
    #: 0.2 at 1 px along it before ``ring_smooth_px``, 0.4 after, none beyond 2 px.
    contain_corr_px: float = 1.0
    #: Every shadow border moved out by this (px) after simplification: a containment
    #: margin for the hull. 0 places the border where the evidence says (unbiased). Measured
    #: on the twin's organic set (true camera and lights): at 320x240, 0 misses 0.3-1.5 % of
    #: the objects' volume (the border noise dipping inward; exact shadows shrunk by 0.05 px
    #: already miss 0.3-0.9 %), 0.2 px misses under 0.07 % but raises pipeline / floor to
    #: 1.1-2.2; at 640x480, 0 misses 0.07-0.43 %.
    containment_margin_px: float = 0.0
    #: Dents of a shadow's outer border against its convex hull shallower than this (px)
    #: are filled, the area kept (:func:`~pwb.reconstruction.simplify.fill_shallow_pockets`):
    #: a round shadow traced without blur carries noise dents all along, which take the
    #: cone's hull off its convex fast path. 0: off, the default: measured on the twin
    #: (bench_reconstruction --quick, same poses), 0.3 px kept the cone on the fast path
    #: (hull 60 ms against 50 ms off, on a shared machine) but raised its mean error from
    #: 0.319 % to 0.349 % and the hand's pipeline / floor at 320x240 from 1.38 to 1.40.
    pocket_fill_px: float = 0.0
    #: Where the fine trace carries nothing the 1 px blurred trace loses, the blurred one is
    #: used (``smooth_*`` below: main's round-one tracing, fewer vertices, round shadows
    #: stay convex and take the hull's fast path). A view keeps its fine trace when the two
    #: differ in their number of outer borders or holes, or when any point of one lies
    #: farther than this (px) from the other (symmetric Hausdorff distance): a gap, hole,
    #: ear or stroke a pixel or two wide that the blur closes or erases. The border noise
    #: (0.14 px) and the blur's rounding of corners (under 0.5 px on the library's shapes)
    #: stay below it. Once any view of a capture has thin parts, every view is traced fine
    #: (``reconstruct.retrace_thin``: the blur rounds tips below this too). None: always fine.
    thin_feature_px: float | None = 1.0
    #: The blurred trace's settings (used where ``thin_feature_px`` finds nothing thin).
    smooth_contour_px: float = 1.0
    smooth_simplify_tol_m: float = 1.5e-3
    #: ``simplify_refit`` for the blurred trace. Measured (twin, 320x240, two poses each):
    #: on, the organic objects' views that take the blurred trace keep the missed volume
    #: at most 2.03 % (off: 2.26 %, the figure) and the cone's and pyramid's mean errors
    #: fall by 1-5 %, for ~0.2 ms a ring (the cone's polygons ~1.5 ms more a capture on a
    #: loaded machine). Dropping the area-keeping offset after the refit (the lines are
    #: unbiased) saved ~1 ms but raised the pyramid's error 0.36 -> 0.38-0.39 %. Off since
    #: the per-capture thin rule sends every organic capture to the fine trace: the blurred
    #: trace now serves captures with nothing thin (cone, pyramid), where on it cost the
    #: cone's hull 19.4 -> 22.0 ms and 24 lights 55 -> 59.8 ms (idle full benchmark) for a
    #: 2 % lower cone error (0.337 -> 0.330 %) and a 1 % higher pyramid's.
    smooth_simplify_refit: bool = False
    smooth_min_ring_area_px: float = 2.0
    #: A shadow border within this many pixels of the image border is cut by the desk edge
    #: (the lit level there is extrapolated and the shadow may continue off the desk).
    border_margin_px: float = 1.0
    #: Offset (px) at which the pixels just outside a border are read to tell outer
    #: borders (lit outside) from hole borders (dark outside), as the paper does.
    outside_probe_px: float = 1.5
    #: The hull is clipped to this height above the glass (m); the cones' apexes (the
    #: lights) are far above any desk object.
    max_height_m: float = 1.0
    #: Fewer usable views than this leaves the hull unbounded in some direction: refused.
    min_views: int = 3
    #: The hull is built as a convex polytope minus the shadows' pockets while they have at
    #: most this many pockets per view (on average), else as the intersection of every
    #: cone: the same exact solid; measured on the twin the first is 3-4 times faster for
    #: convex and near-convex shadows (the cone: no boolean at all), the second for deeply
    #: non-convex ones (animals, hands: 5-7 pockets a view). 0: always the cones.
    max_pockets: int = 1
    #: Settled frames averaged per light in a capture
    #: (:func:`~pwb.reconstruction.capture.capture_shadows`): the border noise falls by
    #: ``sqrt(n)``. Measured on the twin's organic set (320x240, 4 samples per pixel, two
    #: poses each): 2 frames cut the hull's missed volume from at most 1.57 % to 1.17 % and
    #: pipeline / floor from 1.27 to 1.25 (one frame at 8 samples per pixel: 0.96 % and
    #: 1.21), but a capture takes one more exposure a light: ``bench_latency --quick``'s
    #: button to mesh 20.0 frame periods, past the 16 of issue 15. 1: one frame a light.
    frames_averaged: int = 1
    #: Extra wait after a light's ramp (s) before a frame counts as settled.
    settle_margin_s: float = 0.0
    #: Capture attempts per light while an arm is in view before the capture is refused.
    arm_retries: int = 5
    #: An arm is in view when a shadow touches the image's top row (the desk's front
    #: edge) over at least this many pixels.
    arm_border_px: int = 3
    #: Side silhouette: a side-camera pixel brighter than this (full-scale fraction) sees
    #: a lit object; the desk and the room behind are dark in IR (8-bit noise ~0.01).
    side_threshold: float = 0.06
    #: Side-silhouette polygon simplification (px).
    side_simplify_px: float = 0.3
    #: Depth range (m from the side camera) of its silhouette cone.
    side_near_m: float = 0.3
    side_far_m: float = 4.0


RECONSTRUCTION = Reconstruction()


@dataclass(frozen=True)
class Pointing:
    """Deictic gesture tracking: arm shadow, side view, triangulation, filtering
    (``pwb.pointing``, ``pwb.calibration.side``)."""

    #: A shadow pixel is darker than this fraction of the empty-desk background. One point
    #: light casts a hard shadow, so the box-filtered edge crosses half the lit level at the
    #: true edge (sub-pixel, unbiased); inside the shadow the frame is ~0.
    shadow_level: float = 0.5
    #: Background pixels darker than this (fraction of full scale) cannot be normalised
    #: (outside the lit desk); they count as unchanged.
    min_background: float = 0.02
    #: Side view: the change image is the brightness above the empty-desk background
    #: divided by this level (fraction of full scale), clipped to 1. The lit arm reads
    #: 0.1-0.7, the dark desk and room < 0.02, 8-bit noise ~0.005.
    side_full_level: float = 0.12
    #: Side view: arm where the change image exceeds this (so 0.06 above background), also
    #: the sub-pixel edge level.
    side_level: float = 0.5
    #: Side view: pieces of the arm closer than twice this (px) are one region (a finger
    #: parted from the hand by an unlit facet).
    side_bridge_px: int = 2
    #: Regions smaller than this (px at 320x240) are noise or specks.
    min_area_px: int = 40
    #: Touching segments shorter than this (px) are noise along the border.
    min_segment_px: float = 2.0
    #: An arm shorter than this in the image (origin to tip, px) gives no direction.
    min_length_px: float = 15.0
    #: A side ray meeting the shadow plane at less than this angle (rad, 6 deg) amplifies a
    #: half-pixel error to centimetres: degenerate, reported as such.
    min_ray_plane_angle: float = 0.105
    #: Where the side ray meets the shadow plane too obliquely (above), the fingertip is
    #: the point of the light's ray through the shadow's fingertip nearest the side ray,
    #: when the two rays cross at more than this (rad, 20 deg: a half-pixel error stays a
    #: couple of mm) and pass within ``max_tip_gap_m`` of each other (a correct pair passes
    #: within a few mm: the fingertip's own thickness).
    min_line_angle: float = 0.35
    max_tip_gap_m: float = 0.02
    #: The 3D fingertip's own shadow must land this close to the shadow's fingertip (m);
    #: farther means the two views saw different things (another arm, an object).
    max_tip_mismatch_m: float = 0.05
    #: ... and the tip of a pointing hand the side view shows bent (one arm in the frame)
    #: is taken on the light's ray through the shadow's tip, where the side ray passes it
    #: within ``max_tip_gap_m`` at ``min_line_angle`` or steeper, wherever the plane's cut
    #: puts the tip's shadow farther than this (m) from the shadow's tip (kept where a
    #: body model's arm bends by ``shoulder_min_bend`` or more): the shadow's tip is
    #: measured to a few mm, and the plane's cut carries the side tip's error along the
    #: plane (development seeds' bent arms: that point nearer the truth on 53 of 383 rays,
    #: farther on none; taken at any mismatch the direction p95 grew, so only beyond
    #: ``max_tip_gap_m``'s 2 cm; docs/pointing.md, session 10). ``max_tip_mismatch_m``:
    #: only where the cut would be refused, as before.
    finger_light_tip_m: float = 0.02
    #: ... for a wide hand (a flat hand, a fist): its shadow's tip is the far end's centre,
    #: the side view's its extreme point there, points of the hand up to half its width
    #: (4 cm) apart.
    wide_tip_mismatch_m: float = 0.08
    #: ... and its 3D tip is the point of the light's ray through the shadow's tip nearest
    #: the side ray (``pwb.pointing.hand``) where the two pass within this (m: half a
    #: hand's width, the side view's extreme may be another finger's end).
    wide_tip_gap_m: float = 0.04
    #: The light's ray through the shadow origin is searched for the arm from this height
    #: above the glass down to the glass (m), in this many samples (~0.5 px apart;
    #: crossings are interpolated between them).
    max_arm_height_m: float = 0.9
    line_samples: int = 512
    #: Side view: the fingertip is searched this close (px) to where the light's ray
    #: through the shadow's fingertip last leaves the arm in the side image.
    side_tip_radius_px: int = 6
    #: ... and on an arm the side view shows bent (``pwb.pointing.finger.finger_axis_tip``)
    #: it is the end of the finger's own axis: the direction of the silhouette's mass
    #: within this radius (px) of the point this far behind the tip (the distal 1.5-2.5 cm
    #: of a finger 3-4 px wide; wider, the disc reaches the hand behind a finger that the
    #: side view foreshortens), kept where it turns from the direction to the upper arm by
    #: at most ``finger_max_turn`` (rad; a bent arm's finger turns 10-30 degrees).
    #: Measured on the development seeds (bent sets, median fingertip error): 3 px 0.44 cm,
    #: 4 px 0.40, 5 px 0.39, none 0.52; the cursor improved on 81 poses and worsened on 41
    #: at 3 px, 100 and 68 at 5 px (where the test pose of
    #: ``test_a_bent_arm_is_anchored_through_its_elbow`` turns 3.8 -> 4.2 degrees). 0 turns
    #: it off.
    finger_axis_px: float = 3.0
    finger_max_turn: float = 0.785
    #: Side view: the upper arm's two edges are sampled on profiles across it from this far
    #: behind to this far ahead (px, along the arm) of the first upper-arm point, each
    #: profile this far (px) to either side; the axis plane they give moves that point
    #: along the light's ray by at most ``axis_max_shift_m`` (more: the edges were not the
    #: upper arm's).
    side_axis_px: tuple[float, float] = (-3.0, 25.0)
    side_axis_half_width_px: float = 24.0
    axis_max_shift_m: float = 0.05
    #: Two users (``pwb.pointing.overlap``): where some profile's upper-arm side edges are
    #: farther apart or closer together than the width its shadow's radius gives, by more
    #: than this fraction of it (the other arm's outline, or its spotlight shadow, took an
    #: edge over), the midline is refitted to the edges that agree within
    #: ``overlap_fit_tol_px`` (px). Development seeds (two-user sets, median direction /
    #: cursor): 0.05 0.87 deg / 3.2 cm, 0.1 0.81 / 3.1, 0.2 0.87 / 3.3, 0.3 1.00 / 3.6
    #: (before the edges on the other arm's side were down-weighted). The radius is
    #: trusted within ``overlap_radius_m`` (m; adult upper arms 3-7 cm).
    overlap_width_frac: float = 0.1
    overlap_fit_tol_px: float = 1.0
    overlap_radius_m: tuple[float, float] = (0.025, 0.08)
    #: ... and the crossing moved to where the light line cuts the refitted midline only
    #: where it cuts it at this angle (rad) or steeper.
    overlap_min_cut: float = 0.35
    #: An upper arm whose 3D axis turns from the line to the fingertip by more than this
    #: (rad, ~4.6 deg; a wrist turned 20 deg moves the tip ~3 deg off the arm, an elbow
    #: bent 20 deg or more far beyond) is a bent arm: its shoulder->fingertip line does not
    #: pass near the upper-arm point, and the body model's shoulder anchors the ray.
    axis_max_bend: float = 0.08
    #: Shadow: the edges of its straight stretch next to the border are sampled on
    #: profiles from this far to this far (px) along it from the origin, each this far
    #: (px) to either side (an arm's shadow is ~25 px across at 320x240).
    shadow_axis_px: tuple[float, float] = (2.0, 40.0)
    shadow_axis_half_width_px: float = 20.0
    #: The hand model in the shadow (``pwb.pointing.limb.far_end_tips``): the hand's
    #: centreline is measured from this far to this far (m on the glass) behind the
    #: shadow's extreme point, on profiles this long (m) to either side. 4-7 cm behind the
    #: far end every hand shape is all hand (a pointing finger is 9 cm, a fist 10 cm long)
    #: and all four fingers of a flat hand are cut (the little finger ends 3 cm short of
    #: the middle one); the extreme point may lie at the hand's side (the index tip of a
    #: flat hand 8 cm wide), so the profiles reach 10 cm to either side.
    hand_centre_back_m: tuple[float, float] = (0.04, 0.07)
    hand_half_width_m: float = 0.10
    #: ... and the modelled tip lies at most this far (m) from the extreme point (a flat
    #: hand's middle fingertip from its index tip: 2-3 cm); farther, the extreme is kept.
    hand_max_shift_m: float = 0.035
    #: A hand whose shadow there is narrower than this (m) is a pointing finger (~2 cm
    #: wide in the shadow; a flat hand or a fist 8-10 cm): its extreme point is its tip.
    hand_min_width_m: float = 0.04
    #: A flat hand's middle finger (``pwb.pointing.flat_hand``): its axis lies this
    #: fraction of the fingers' span from the span's centre toward the thumb (the twin's
    #: hand: 0.9 cm of 7.8; adults: the third metacarpal, on the index side of the hand's
    #: middle), and the thumb is looked for beside the hand this far (m on the glass)
    #: behind the far end (a flat thumb's shadow lies 8-20 cm behind the middle
    #: fingertip, 2-6 cm off the palm's edge). 0: the band's far end alone.
    hand_index_frac: float = 0.11
    hand_thumb_back_m: tuple[float, float] = (0.06, 0.20)
    #: The body model of a bent arm (docs/pointing.md): the shoulder lies on the upper
    #: arm's axis this far (m) from the elbow, and the elbow this far from the pointing tip.
    #: Adult anthropometry, not measured per user: shoulder-elbow about 0.30-0.37 m,
    #: elbow-fingertip about 0.43-0.48 m (from memory of anthropometric tables); the
    #: twin's arm is 0.30 and 0.27 + a hand of 0.17-0.19. An error of 3 cm moves the
    #: shoulder 3 cm along the upper arm: about 0.5 degree for an elbow bent 40 degrees.
    upper_arm_m: float = 0.30
    forearm_hand_m: float = 0.45
    #: ... and for a fist, the elbow to the top of the knuckles (forearm 0.25-0.29 m and the
    #: palm to the knuckles 0.09-0.10 m, from memory of the same tables; the twin's 0.27 and
    #: 0.094): a fist's tip is the front of its curled fingers, not a fingertip.
    forearm_fist_m: float = 0.36
    #: The elbow model (``pwb.pointing.body.elbow_ray``): a bent arm's elbow is where the
    #: upper arm's straight stretch ends in the side view, searched this far (side px)
    #: along it from the upper-arm point (the twin's upper arm is 40-100 px long there).
    elbow_search_px: float = 150.0
    #: ... and a model elbow that bends the arm by less than this (rad) is not one: the
    #: straight stretch ended at the wrist or the hand, the arm is straight.
    elbow_min_bend: float = 0.17
    #: The shoulder model is not built where the upper arm's measured axis turns from the
    #: line to the tip by more than the body model does at this elbow flexion (rad; 90
    #: degrees: 56 degrees between the upper arm and the shoulder-tip line; a pointing arm
    #: is flexed less, the twin's by 20-60 degrees, at most 40 between the two): such an
    #: axis was fitted to the forearm's shadow.
    elbow_max_flexion: float = 1.5708
    #: ... and the upper arm's direction runs from the upper-arm point to the elbow: at
    #: least this far (m) apart, where an elbow 3 cm off along the side view's line of
    #: sight (a straight stretch ended 5-20 px early) turns it by at most 15 degrees.
    elbow_min_baseline_m: float = 0.12
    #: A forearm-only shadow (``pwb.pointing.shoulder``): an anchor nearer the tip than
    #: ``forearm_hand_m`` plus this (m) lies on the forearm (a point of an upper arm bent
    #: by at most 90 degrees is at least ``forearm_hand_m`` from the tip); the side view's
    #: upper arm is searched this far (side px) from the forearm's end (the twin's is
    #: 40-100 px long), its stretch started this far (px) past the bend, and its
    #: apparent width is that of this radius (m) at its middle's depth (adult upper arms
    #: 27-32 cm round at mid length: radius 4.3-5.1 cm, from memory of anthropometric
    #: tables; the twin's tapers 4.5 -> 4.0).
    shoulder_anchor_margin_m: float = 0.05
    shoulder_search_px: float = 160.0
    shoulder_skip_px: float = 8.0
    shoulder_fore_start: tuple[float, ...] = (0.35, 0.2, 0.5)
    shoulder_trunk_skip_px: float = 15.0
    shoulder_local_px: float = 12.0
    shoulder_trunk_straight_px: tuple[float, ...] = (1.0, 2.0)
    upper_arm_radius_m: float = 0.0425
    shoulder_width_tol: float = 0.25
    shoulder_elbow_tol_m: float = 0.08
    #: ... and where the elbow the side view gives is not ``forearm_hand_m`` from the tip
    #: (within ``shoulder_elbow_tol_m``) or no shoulder fits it, the elbow on the line
    #: from the tip through the anchor, ``forearm_hand_m`` from the tip, where the anchor
    #: lies at most this much (m) farther from the tip than that: on the forearm or within
    #: half the upper arm of the elbow (the elbow's error grows with the anchor's distance
    #: from it: 16 cm off from an anchor 0.65 m from the tip; session 10). 0: refused,
    #: as before.
    shoulder_line_elbow_m: float = 0.15
    #: A body model's shoulder moved onto the side view's shoulder image
    #: (``pwb.pointing.seen_shoulder.snapped_shoulder_ray``): the upper arm's stretch is
    #: followed this far (side px) from the crossing before the turn into the trunk is
    #: searched, and an image farther than this (px) from the model shoulder's is another
    #: part's outline (on the development seeds' bent arms the model shoulder's image is
    #: 1.5 px from the true shoulder's (median), the side view's shoulder image 1.8 px).
    shoulder_upper_px: float = 80.0
    shoulder_snap_px: float = 18.0
    #: ... and the arm it models must bend by at least this (rad, 15 degrees): a straight
    #: arm's forearm seen end-on fakes a bend of 10-12 degrees where the trunk's midline
    #: puts the shoulder's image a few px off, and its upper-arm point's ray is right.
    shoulder_min_bend: float = 0.26
    #: The hand model, fist or flat hand (``docs/pointing.md``): a wide hand's shadow is
    #: probed across itself where the points this far (m) behind the 3D tip along the ray
    #: cast it: behind a fist's front (its knuckles) that is the wrist and forearm, ~5 cm
    #: wide, behind a flat hand's tips its palm, 8 cm and more, behind a pointing
    #: finger's tip its knuckles (the shadow magnifies all by ~1.1-1.2). Narrower than
    #: ``fist_max_width_m`` (on the glass) at every probe is a fist.
    fist_probe_m: tuple[float, ...] = (0.15, 0.17)
    fist_max_width_m: float = 0.075
    #: A fist's front corner (``pwb.pointing.limb.fist_corner``) is searched this close (m)
    #: to its top front in the side view (the fist's height, 6 cm, with a margin) and is
    #: kept when its 3D point lies at most ``fist_max_shift_m`` from that top front.
    fist_search_m: float = 0.08
    #: A corner closer than ``fist_min_shift_m`` to the top front is a finger's end, not a
    #: fist's front 5-6 cm tall: the tip stays where the views found it.
    fist_min_shift_m: float = 0.015
    #: ... and its rounding is a finger's radius (m; adult fingers are 1.6-2 cm thick).
    finger_radius_m: float = 0.009
    fist_max_shift_m: float = 0.09
    #: A fist's pointing tip (the front of the middle finger's middle joint) lies this far
    #: (m) below the top of its knuckles, square to the hand's axis: half the hand's
    #: thickness at the knuckles (adult hands 2.5-3 cm thick there) plus the middle
    #: finger's first phalanx, curled straight down (4.3-4.8 cm in adults); the twin's
    #: 1.3 + 4.6 cm (``pwb.pointing.hand.fist_ray``).
    fist_height_m: float = 0.059
    #: A fist rolled about its axis swings its joint across the hand about the centre of its
    #: cross-section (whose shadow the shadow's centreline runs through): the joint lies
    #: this far (m) below that centre, the fist's thickness (the twin's 6.8 cm, knuckles'
    #: top to the curled fingers' underside) halved, less the joint's 0.9 cm above its
    #: underside (``pwb.pointing.fist``, ``pwb.pointing.hand.fist_ray``).
    fist_roll_pivot_m: float = 0.025
    #: A fist's middle finger (whose middle joint is its pointing tip) lies this far (m)
    #: from the fist's middle toward its thumb: the four fingers' span is centred between
    #: the middle and the ring finger (the twin's hand: fingers' axes at 0, 2.0, 3.9 and
    #: 5.6 cm across, the span's centre 2.75 cm; adult hands: the middle finger sits on
    #: the third metacarpal, on the index side of the hand's middle). The light's line
    #: through the shadow's front centre holds the fist's middle; the joint is moved this
    #: far across, to the thumb's side (``pwb.pointing.hand.fist_ray``).
    fist_middle_offset_m: float = 0.0075
    #: The joint found from the fist's upper front corner (the knuckles' top, on the light's
    #: line through the shadow's front centre, moved down by the drop) lies this far (m)
    #: behind the joint's front beyond the rounding (``finger_radius_m``): the first
    #: phalanx curled 85 degrees leans its 4.6 cm forward by 0.4 cm
    #: (``pwb.pointing.hand.fist_ray``).
    fist_knuckle_lean_m: float = 0.004
    #: ... and that joint is averaged with the lower corner's with this weight: the two err
    #: apart (a thumb or a rolled finger below the joint moves the lower corner only) and by
    #: about as much (development seeds: 1.6 and 1.5 cm median), so equally.
    fist_top_weight: float = 0.5
    #: The user's pointing hand is a right hand (its thumb on the left of the hand's axis,
    #: palm down). A fist's shadow and side view do not show its thumb (it lies curled under
    #: the fingers), so which side the middle finger is on is this setting, not measured;
    #: a flat hand's thumb is seen (``pwb.pointing.flat_hand.thumb_side``). The twin's arm is
    #: a right arm.
    right_handed: bool = True
    #: A fist's roll measured from its shadow's front is kept within this (rad, 45 deg).
    fist_roll_max: float = 0.785
    #: A fist's shoulder (``pwb.pointing.seen_shoulder.grazing_shoulder_ray``) where its
    #: tip's side ray meets the shadow plane at less than this (rad, 10 deg; the ray's
    #: ``ray_plane_angle``): the knuckles' top slides along that ray, and the line from the
    #: upper-arm point through it, on which the model's shoulder lies 0.66 m back, turns
    #: with it (development fists: the models' shoulders 10-18 cm low at 1.3-9.4 degrees;
    #: the side view's shoulder image was right at all of them and 10-47 px off at 4 of
    #: the 6 poses between 13.5 and 20 degrees where it lay 8 px or more from the model's).
    #: The shoulder is then moved onto that image's side ray where the model's shoulder
    #: images at least ``fist_shoulder_min_px`` from it (the image's own scatter: 1 px
    #: median, 6.7 px at the 90th percentile from the true shoulder's on those fists).
    fist_grazing_angle: float = 0.175
    #: The least distance (px) between the model shoulder's side image and the shoulder
    #: image for :func:`~pwb.pointing.seen_shoulder.grazing_shoulder_ray` to move it (the
    #: image's own scatter, above).
    fist_shoulder_min_px: float = 8.0
    #: A shadow touching the desk's front edge over more than this (m) is two arms side by
    #: side merged into one region (one arm's shadow there is ~0.12 m: 9 cm of arm, magnified
    #: ~1.3 by the light at 2 m).
    max_border_width_m: float = 0.20
    #: ... measured across the shadow's straight stretch next to the border where the
    #: line to the tip is oblique to it (a bent arm: ``pwb.pointing.shadow_view``), its
    #: edges searched this far (px) either side of its middle (an arm's shadow is 20-25
    #: px wide at 320x240; two side by side are wider than the window).
    border_stretch_half_width_px: float = 30.0
    #: ... and where no such stretch is found there, or it is still wider, over this
    #: stretch (px from the border, along the line to the tip) farther in: a bent arm's
    #: shadow is wide where it enters (forearm and upper arm overlapping at the elbow)
    #: and one arm's width beyond. The width is then the stretch's own (its edge pairs
    #: on the glass), so it must be one limb: two arms side by side merged into one
    #: region are there either one run wider than a forearm's shadow (two arms converging,
    #: a wedge), a run whose width changes along it, or one arm with the other beside it.
    border_far_stretch_px: tuple[float, float] = (20.0, 60.0)
    #: ... one limb: at most a forearm's shadow wide (m: 7 cm of forearm magnified up to
    #: ~1.35 by the light) ...
    border_far_max_width_m: float = 0.095
    #: ... its width changing by at most this (px per px along it: a forearm tapers by
    #: ~0.1; two converging arms merged into one run by ~0.3-0.5) ...
    border_far_max_taper: float = 0.3
    #: ... and no shadow beside it: from this far (px) outside its edges to this far,
    #: on at most ``border_far_max_beside`` of its profiles.
    border_far_beside_px: tuple[float, float] = (3.0, 30.0)
    border_far_max_beside: float = 0.2
    #: 3D origin-to-fingertip distance outside this range (m) is not an arm.
    arm_length_m: tuple[float, float] = (0.10, 1.20)
    #: Kalman filter (constant velocity, per image coordinate): white-acceleration
    #: spectral density (px^2 / s^3, desk metres scaled by ``px_per_m``) and measurement
    #: noise (px). A hand moves at up to ~2 m/s, accelerates at ~10 m/s^2.
    kf_accel_px: float = 2.0e5
    kf_meas_px: float = 0.5
    #: Desk metres to "filter pixels" for the shadow's desk-frame points (5 mm per pixel).
    px_per_m: float = 200.0
    #: Prediction ahead of the newest exposure (s): the pipeline's measured latency from
    #: exposure to output (frame transfer + vision + network), which the filter hides.
    latency_s: float = 0.0
    #: A track not updated for this long (s) restarts from the next measurement.
    max_gap_s: float = 0.25
    #: Arm ids: a shadow arm continues the arm of the previous shadow frame whose origin
    #: and fingertip (summed distances on the glass, m) lie within this of its own; a hand
    #: at 2 m/s moves 7 cm between frames at 30 fps, the origin far less. Farther: a new arm.
    track_gate_m: float = 0.25
    #: Two arms whose 3D fingertips lie closer than this (m) were both found on the one
    #: arm the side camera sees: ambiguous. (Side fingertips may coincide: two tips on one
    #: line of sight, each triangulated in its own shadow plane, are both right.)
    min_tip_separation_m: float = 0.04
    #: Several users (``pwb.pointing.continuity``): an arm refused on its first side tip is
    #: tried at every exit of its light line, and the answer nearest its id's last 3D
    #: fingertip is kept when within this (m; a hand moves up to ~7 cm between frames at
    #: 30 fps: 2 m/s).
    tip_jump_m: float = 0.07


POINTING = Pointing()


@dataclass(frozen=True)
class ObjectTracking:
    """Segmentation, recognition and tracking of objects on the glass (issue 3, section 5).

    Intensities are *normalised*: 0 = the background image, 1 = the white image (the
    brightest any object can be), so one set of numbers serves the whole desk.
    """

    #: Global threshold on the normalised image. Objects resting on the glass read 0.4-1.0;
    #: a hand hovering 2 cm or more above the glass stays below about 0.3 (measured on the
    #: twin), and the per-blob Otsu threshold removes what passes.
    threshold: float = 0.3
    #: A pixel belongs to the desk's active area when white - background exceeds this
    #: fraction of the 99th percentile of that range (outside it, the glass edge and the
    #: frame beyond, nothing can be seen).
    active_range_fraction: float = 0.25
    #: Blobs smaller than this on the desk are noise or fingertips (m^2; the smallest
    #: library footprint is about 5000 mm^2).
    min_area_m2: float = 4e-4
    #: Holes smaller than this are ignored (m^2): the gap between the doll's two soles
    #: closes into a hole of ~50 mm^2 in some views; the ring's hole is 5000 mm^2.
    min_hole_m2: float = 4e-4
    #: Per-blob Otsu split accepted only when its dim class is darker than this fraction of
    #: the bright class (a reflection halo, not the blob's own edge pixels).
    otsu_dim_ratio: float = 0.6
    #: ... and holds at least this fraction of the blob's pixels.
    otsu_dim_fraction: float = 0.25
    #: ... and holds more pixels than this many times the blob's border pixels (the edge
    #: pixels of a sharp object are dim too; a halo is wider than one pixel).
    otsu_edge_factor: float = 2.0
    #: Sub-pixel contour level as a fraction of the blob's plateau intensity (half-way up a
    #: sharp edge blurred by pixel integration is its true position).
    contour_level: float = 0.5
    #: Radial signature: directions (every 5 degrees, the paper's 72).
    directions: int = 72
    #: A match is certain below this rms signature distance (m); certain matches are not
    #: added to the model. Measured on the twin at 5 mm pixels: 0.3-0.7 mm for most views of
    #: the right object, up to 1.2 mm (the doll).
    certain_rms_m: float = 1.5e-3
    #: Farthest an accepted match may be from its model far from any track (m). The closest
    #: pair of library shapes (box / watering can) differ by about 6.5 mm.
    accept_rms_m: float = 3.0e-3
    #: Near a track's last position the acceptance grows up to this (m)...
    accept_rms_near_m: float = 4.5e-3
    #: ... for blobs within this distance of the track's prediction (m), falling off as a
    #: Gaussian of this width.
    near_radius_m: float = 0.02
    #: Fraction of the directions left out of the fine signature distance (the worst ones):
    #: a ray grazing the tip of a concave arm jumps by the arm's length under noise.
    trim_fraction: float = 0.05
    #: The best class must beat the next one by this factor (ratio test), else unknown.
    ratio_to_second: float = 0.8
    #: Stored signatures per object (online refinement keeps the model bounded).
    max_templates: int = 32
    #: Stability: size and mean intensity must each change by less than these fractions
    #: over ``stable_frames`` consecutive frames before a blob is recognised.
    stable_area_tol: float = 0.03
    stable_intensity_tol: float = 0.03
    stable_frames: int = 3
    #: Association gate (m): 0.5 m/s at 30 fps moves 17 mm per frame; the prediction of the
    #: constant-velocity filter absorbs most of it.
    gate_m: float = 0.06
    #: Frames a track survives without a blob (a hand lifting it off, a merge) (30 fps).
    max_missed: int = 15
    #: Constant-velocity filter: measurement noise (m, rad) and acceleration noise
    #: (m/s^2, rad/s^2) of the Kalman filter.
    meas_sigma_m: float = 0.5e-3
    meas_sigma_rad: float = 0.01
    accel_sigma: float = 8.0
    ang_accel_sigma: float = 40.0
    #: Self-match of a learned signature under rotation below this (m): the footprint is
    #: round (or n-fold), its angle undefined (modulo 2 pi / n).
    symmetry_rms_m: float = 1.2e-3
    #: Light level re-measured at start: a fresh background whose median differs from the
    #: stored one by more than this factor means the lights changed; the stored images are
    #: rescaled by the measured gain (and a warning logged).
    light_gain_tol: float = 0.1
    #: Height above the glass at which the under camera sees a board lying on it (m). The
    #: camera looks at frosted glass, a diffuser, not through a window: what lies on the
    #: glass appears where it touches it, so a board a millimetre thick images at z = 0
    #: (assuming its 1 mm height would shrink the desk by 0.1 %: 0.8 mm at the edge).
    board_face_height_m: float = 0.0


OBJECTS = ObjectTracking()


@dataclass(frozen=True)
class TuioOutput:
    """TUIO encoding and the UDP transport (``pwb.output``)."""

    #: Where clients listen: TUIO's registered default port on the local machine.
    host: str = "127.0.0.1"
    port: int = 3333
    #: A ``set`` is sent only when an entity moved more than this on the desk (m) since
    #: the last ``set`` sent for it (the paper: "transmit updates only for objects whose
    #: position changed"). 2 mm: above the sub-pixel noise of a resting object (~1 mm at
    #: 5 mm per pixel), below what a user notices on the projected image.
    position_threshold_m: float = 2e-3
    #: Same for a turn (rad) of an object or blob, or of a pointing direction: 1 degree.
    angle_threshold_rad: float = 0.0175
    #: Same for a blob's width or height (m). (A 3D pointer's fingertip uses the
    #: position threshold in 3D.)
    size_threshold_m: float = 2e-3
    #: Full refresh (a ``set`` for every alive entity) at least every this many frames or
    #: seconds, whichever comes first: a client that missed a datagram (UDP) or joined
    #: late has the whole state again within a second.
    refresh_frames: int = 30
    refresh_s: float = 1.0
    #: Largest datagram: UDP's payload limit over IPv4 (65535 - 8 UDP - 20 IP bytes).
    #: Bundles above it are split by the encoder. For clients on another machine that
    #: cannot take IP fragments, 1472 (Ethernet MTU 1500 - 28) avoids fragmentation.
    max_datagram_bytes: int = 65507
    #: The datagram limit must carry at least this many sessions per profile in one
    #: ``alive`` list (an alive list is never split: see :mod:`pwb.output.tuio`); a smaller
    #: limit is refused at start. 8: the users' arms and a desk's worth of objects; a
    #: frame with more than a limit carries sends the sessions that fit and withholds the
    #: rest (counted in the session report).
    min_alive_sessions: int = 8
    #: Region of influence of a 3D pointer (/tuio2/p3d radius), m: about a fingertip's
    #: size plus the pointing position's uncertainty.
    pointer_radius_m: float = 0.02
    #: Sensor size sent in /tuio2/frm (the under-desk camera, the paper's 320x240).
    sensor_px: tuple[int, int] = (320, 240)
    #: A failing client (refused, unreachable) is logged at most once per this (s).
    error_log_interval_s: float = 5.0


TUIO_OUTPUT = TuioOutput()


@dataclass(frozen=True)
class Modes:
    """The interaction state machine (``pwb.modes``); times in seconds on the frame clock."""

    #: A shadow touching no border must persist this long before OBJECT mode: an object
    #: being set down, or a hand's shadow briefly cut off at a finger, must not switch.
    object_dwell_s: float = 0.5
    #: In OBJECT mode, no object for this long sends the desk back to GESTURE mode (an
    #: object lifted and put back elsewhere keeps OBJECT mode; the under-lights also
    #: need a few frames to settle after the switch).
    empty_dwell_s: float = 1.0
    #: A hand's reflection over the virtual button this long starts a capture (a touch,
    #: not a hand sweeping past).
    button_dwell_s: float = 0.5
    #: A capture not reported done within this gives up and returns to OBJECT mode: the
    #: paper's capture takes ~1 s and the reconstruction ~1 s more.
    capture_timeout_s: float = 10.0
    #: Virtual button: a square of this side (m) beside the new object (16 px at the
    #: paper's 5 mm per pixel, about a palm's width), this far from the object's
    #: footprint, and at least this far inside the desk's edge.
    button_size_m: float = 0.08
    button_gap_m: float = 0.03
    button_margin_m: float = 0.02


MODES = Modes()


@dataclass(frozen=True)
class Pipeline:
    """The live loop (``pwb.pipeline``)."""

    #: Background pixels darker than this (fraction of full scale) are outside the lit
    #: desk: no shadow can be measured there.
    lit_min: float = 0.02
    #: A switched light is waited out for the rig's ``settle_s`` plus this (s): frames
    #: exposed while it ramps are discarded.
    settle_margin_s: float = 0.005
    #: A shadow is where the frame falls below this fraction of the empty desk (same as
    #: the pointing stage's 50 % change level).
    shadow_level: float = 0.5
    #: Shadow regions smaller than this (pixels, 320x240: 25 cm^2) are noise, not an object.
    min_shadow_px: int = 100
    #: Over the virtual button, a pixel whose normalised reflection exceeds this shows a hand
    #: (a hand hovering 2-5 cm over frosted glass reflects 20-50 % of the white card).
    hand_level: float = 0.12
    #: ... and the button is pressed when this fraction of its pixels show one.
    hand_fraction: float = 0.5
    #: Reconnect attempts after the backend fails, with this wait times the attempt (s).
    max_reconnects: int = 3
    reconnect_wait_s: float = 0.5


PIPELINE = Pipeline()
