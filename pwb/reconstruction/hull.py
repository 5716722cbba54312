"""The visual hull: view cones from the lights through their shadow polygons, intersected.

Stage: reconstruction, after the shadow polygons. Each usable view gives an exact polyhedral
cone (:mod:`pwb.reconstruction.cones`); their exact intersection, clipped to the slab above
the desk, is a watertight manifold polyhedron that contains the object. Optional extra cones
(the side camera's silhouette) cut it further.

Three exact ways to the same solid: the convex polytope of the shadows' convex hulls minus
their pockets (:mod:`pwb.reconstruction.pockets`; a Qhull half-space intersection and one
boolean per light that has pockets), taken when the shadows have at most
``Reconstruction.max_pockets`` pockets per view; else the polyhedron built edge by edge
(:mod:`pwb.reconstruction.pvh`, compiled, no boolean); else, where that cannot close its
mesh (degenerate shadows: several lights' cone faces through one edge, as exact shadows of
a mesh have; a hull that reaches the slab's top), every light's whole cone intersected by
manifold3d (one batch boolean).

Cost (thread CPU on one core, organic objects' 250-300 polygon vertices): the seven-cone
intersection takes ~30 ms, almost all inside manifold3d (~2 ms for the first pair of
pyramids, growing with the intermediate solid), and it does not get cheaper by: batch vs
sequential vs tree order, lights taken opposite-first, the polytope intersected first,
frusta cut at the polytope's top instead of pyramids, horizontal layers (2-8) unioned,
``refine_to_length`` (shorter triangles, more of them: slower), staggered or deeper bases,
a coarser manifold tolerance. Clipping every cone face against every other shadow in the
desk plane with shapely (the polyhedral visual hull's first step) costs more than the whole
boolean (57 ms for the dog). The cost follows the polygons' vertex count (the dog: 295 ->
209 vertices at a 2.5 mm tolerance, 33 -> 24 ms).

Measured in round two (issue 15; stored twin frames of the organic set, two poses each,
thread CPU on one pinned core of a shared machine): the cost grows as ``N^1.6`` in the
vertices per view (two ellipse pyramids of 50 / 100 / 200 / 400 sides: 2.0 / 5.4 / 16 /
56 ms, for results of 192-1592 triangles): every side face is a sliver from the desk to its
light, so every edge's box overlaps nearly every face's box of the other cone, and
manifold3d tests those pairs. What did help is fewer vertices at the same accuracy: the
simplification's vertices refitted to least-squares lines
(:func:`pwb.reconstruction.simplify._fitted_rings`) at twice the tolerance (0.3 px):
dog 476 -> 315 vertices, hull 54 -> 34 ms; hand 48 -> 32; letter A 55 -> 27; torus knot
274 -> 162 (pipeline / floor and missed volume no worse: ``pwb.config``). What did not help
(the same dog, intersection ~30 ms): pyramids with a ring of vertices at the
intersection's top (the upper triangles beyond every box) or frusta after the first pair's
intersection (37-59 ms); ``Manifold.simplify`` of the intermediate solid at 0.01-0.3 mm
(45-47 ms, sequential); ``set_tolerance`` 0.01-0.3 mm on the cones (30-31 ms); the
pockets path for deeply non-convex shadows (dog 133 ms, hand 132, letter A 90, torus knot
295). The torus knot (28 holes, four a view) spends ~22 ms on the outer borders'
intersection and ~130 ms subtracting the holes' frusta (their union alone ~110 ms: the
frusta of different lights cross as the cones do); its own borders' cones built with the
holes (extruded cross-sections) cost as much (211 ms), and so does subtracting each
light's holes from its own pyramid first (262 ms).

Round three (issue 15; the same stored twin frames, calibrated lights, thread CPU on one
pinned core of a shared, loaded machine): manifold3d's cost is not the slivers' boxes: two
vertical prisms of the same 200-gon rings (side faces' boxes a few mm wide) cost as much as
the two pyramids (16 vs 19 ms), and rotating all cones by any of four rotations changes the
seven-cone intersection by under 10 % (dog 35-39 ms, hand 29-32): a projective map that
turns the cones into prisms would not help. The torus knot's holes cost ~110-170 ms however
subtracted: batch, per light composed, per hole (28 booleans), their frusta clipped to the
solid's box or to the convex polytope first (173-192 ms with the outer intersection). What
did help is not using manifold3d's general boolean: the edge-based polyhedral visual hull
(:mod:`pwb.reconstruction.pvh`, EPVH after Franco and Boyer), the same solid (volumes within
1e-13 relative) and watertight on all 16 stored captures of the organic set, cone and
pyramid. Its steps, each measured: lines clipped against every ring edge of the other views
(dog 41 ms, no better than the booleans; 5,000 lines reach that stage), then only against
the ring edges that meet the projection of the line's face strip into that view (13 ms), the
face pairs of different views taken from those same candidates instead of a box test over
all pairs (8 ms), a top bound from the sections' boxes that keeps the strips short, the
faces ear-clipped in the kernel rather than by manifold3d's triangulation one call a face,
the planes built for all rings at once. The hull, seven views to a Manifold
(``visual_hull``, thread CPU, one pinned core, loaded machine): dog 54-60 -> 7.1 ms, rabbit
53-55 -> 6.6-8.4, hand 36-41 -> 6.6-7.0, figure 35-54 -> 6.4-6.9, letter A 28-33 -> 5.6-6.0,
torus knot 185-270 -> 19.4-19.8 (90 planes a view, its holes' faces like any other; 14 ms of
it the line clipping), pyramid 5.9-12.8 -> 1.8-1.9 where it is not convex enough for the
pockets. A per-line prefilter against each view's convex cone helped only while every line
met every edge (13 -> 9 ms), and cost more than it saved after (4.2 vs 4.8 ms): dropped.
Exact shadows of a mesh (the floor's) are degenerate for it (several lights' cone faces
through one edge of the mesh): their edges do not chain, and the booleans take over
(tests/pwb/reconstruction/test_recon_pvh.py). In the benchmark (``bench_reconstruction.py
--quick --organic-only``, the same poses on this branch and on its base, run side by side on
the two cores of the loaded machine), seven frames to a mesh in thread CPU, polygons
included: dog 90 -> 29 ms, rabbit 90 -> 30, hand 82 -> 27, figure 80 -> 30, letter A 68 ->
35, torus knot 308 -> 61 (``hull_cpu_ms_organic_max_per_ref`` 17.5 -> 3.0); the missed
volumes equal to the third decimal (the same solids); the Metro means differ by no more than
20,000 samples' noise (1-2 %, measured by reseeding), the triangulations differ.

Round four (issue 15, the torus knot: 28 holes, ~620 face planes; the same stored twin
frames, thread CPU on one pinned core of a shared, loaded machine, old and new run in
alternation): the same half-edges, in the same order, for less work. Each face's lines and
candidate edges end at the face's own top
(:func:`~pwb.reconstruction.pvh_prune_kernels.face_tops`: where its strip leaves another
view's section box) instead of the slab's (candidates -19 %); a line is clipped against
the view that emptied the previous line first, and a line of two faces against the shorter
of their two candidate lists; the candidates' scan skips runs of eight ring edges by
their box and tests the quad's sides without a division; the line clipper is inlined (no
call with thirty array arguments): ``hull_edges`` 13.1 -> 9.5 ms. The mesh is checked
closed and oriented in a kernel
(:func:`pwb.reconstruction.pvh_mesh_kernels.closed_oriented`) and handed over as it is,
float64, instead of through a Manifold (whose constructor took 3.7 ms for 3,700
triangles; still built where side cones are added or the check fails). The pockets are
counted for every view (holes first) before any is grown, so a shadow with too many
starts the edge-based hull at once (2.0 -> 0.15 ms). The hull stage 20.6 -> ~12 ms.
What did not help: a sorted-by-coordinate scan of the candidates (slower than the plain
scan), ``error_model="numpy"``, inlining the small helpers (LLVM does already). Seven
frames to a mesh in thread CPU (polygons included, the polygon stage's own speed-ups in
its modules): dog 21.4 -> 15.4 ms, rabbit 22.6 -> 15.0, hand 19.5 -> 12.8, figure 20.5 ->
13.9, letter A 23.3 -> 18.0, torus knot 43.4 -> 27.9; the meshes' volumes equal to 2e-8
(the old float32 vertices), the polygons to 2e-13 m. Round five (the knot's lines: 10,000
reach the views, 7,400 of them end empty after 1.9 views on average, 2,600 need all five
or six) tried, and dropped as no faster at the same half-edges: a first pass over the
views for one whose strip meets none of its edges and lies outside its shadow; trying the
two views that emptied the last lines first; the candidates' inside test remembered per
grid cell that no edge's box meets (13 % of the tests land in such a cell at 16 x 16).

Views that cannot be trusted (cut by the desk's edge, empty, degenerate, dark) are dropped
and named in the result; fewer than ``Reconstruction.min_views`` usable views refuse the
reconstruction with the reason (a result, not an exception: a fit that can fail).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from pwb.config import RECONSTRUCTION, Reconstruction
from pwb.reconstruction.cones import _m3, check_light_above, light_cone, light_pyramid
from pwb.reconstruction.pockets import hull_by_pockets, pocket_frustum
from pwb.reconstruction.polygons import ShadowPolygon, region_rings
from pwb.reconstruction.pvh import manifold_of, pvh_mesh
from pwb.reconstruction.pvh_mesh_kernels import closed_oriented

log = logging.getLogger(__name__)

#: Hole frusta end this far (m) above the cones' intersection (they need not reach the
#: light; ending above the solid they cut, they leave no face in its faces).
HOLE_TOP_M = 0.01


@dataclass(frozen=True)
class HullResult:
    """Outcome of a reconstruction.

    Attributes
    ----------
    mesh : trimesh.Trimesh or None
        World metres, watertight; None when refused.
    ok : bool
    reason : str
        Why it was refused (empty when ok).
    views_used : tuple of int
        Light indices whose cones were intersected.
    dropped : dict of int to tuple of str
        Views left out and why.
    extra_cones : int
        Cones added besides the lights' (the side silhouette).
    timings_ms : dict of str to float
    method : str
        How the cones were intersected: ``"pockets"`` (the convex polytope minus the
        shadows' pockets, :mod:`pwb.reconstruction.pockets`), ``"pvh"`` (the polyhedron
        built edge by edge, :mod:`pwb.reconstruction.pvh`) or ``"cones"`` (every cone,
        manifold3d's booleans).
    """

    mesh: object
    ok: bool
    reason: str = ""
    views_used: tuple[int, ...] = ()
    dropped: dict = field(default_factory=dict)
    extra_cones: int = 0
    timings_ms: dict = field(default_factory=dict)
    method: str = ""


def manifold_to_trimesh(m):
    """manifold3d.Manifold -> trimesh.Trimesh (float64 vertices, shared, watertight)."""
    import trimesh

    mesh = m.to_mesh()
    v = np.asarray(mesh.vert_properties, np.float64)[:, :3]
    f = np.asarray(mesh.tri_verts, np.int64)
    return trimesh.Trimesh(v, f, process=False)


def intersect_cones(cones: list, *, holes: list | None = None, desk_z: float = 0.0,
                    height_m: float = 1.0):
    """Exact ``(cap cones) - (cup holes)``, clipped to ``desk_z <= z <= desk_z + height_m``.

    The solids are manifold3d Manifolds. The light cones start on the desk already; the
    cuts at the desk and at the slab's top are plane trims, done only where the result
    reaches past them. ``holes`` items may also be callables ``top_z -> Manifold``: they
    are built once the intersection's top is known (frusta that end just above it, see
    :func:`_hole_solids`).
    """
    m3 = _m3()
    if not cones:
        raise ValueError("intersect_cones needs at least one solid")
    solid = cones[0] if len(cones) == 1 else m3.Manifold.batch_boolean(list(cones),
                                                                       m3.OpType.Intersect)
    box = solid.bounding_box()  # (x0, y0, z0, x1, y1, z1); evaluates the booleans
    if holes:
        top = min(box[5], desk_z + height_m) + HOLE_TOP_M
        holes = [h(top) if callable(h) else h for h in holes]
        solid = m3.Manifold.batch_boolean([solid, *holes], m3.OpType.Subtract)
        box = solid.bounding_box()
    lo, hi = box[2], box[5]
    if lo < desk_z:
        solid = solid.trim_by_plane((0.0, 0.0, 1.0), float(desk_z))
    if hi > desk_z + height_m:
        solid = solid.trim_by_plane((0.0, 0.0, -1.0), -float(desk_z + height_m))
    return solid


def m3_intersect(solids: list):
    """Exact intersection of manifold3d solids (one batch)."""
    m3 = _m3()
    return m3.Manifold.batch_boolean(list(solids), m3.OpType.Intersect)


def _hole_solids(hole_rings: list, L: np.ndarray, desk_z: float) -> list:
    """One light's hole cones, to subtract from the intersection.

    A single hole is its pyramid (apex at the light, reaching 1 cm below the desk). Several
    holes of one light would all meet at the light as pyramids, and the batch union of
    such solids is manifold3d's slowest case (the torus knot's 28 holes: ~175 ms); as
    frusta ending just above the intersection (:func:`pocket_frustum`) they are disjoint,
    so they are composed into one solid with no boolean, built once that top is known.
    """
    if len(hole_rings) == 1:
        return [light_pyramid(hole_rings[0][::-1], L, desk_z=desk_z, below_m=0.01)]

    def frusta(top_z, rings=tuple(hole_rings)):
        return _m3().Manifold.compose([pocket_frustum(h[::-1], L, desk_z=desk_z, top_z=top_z)
                                       for h in rings])
    return [frusta]


def _view_solids(views: list[ShadowPolygon], lights_world: np.ndarray, desk_z: float,
                 height_m: float) -> tuple[list, list]:
    """Each view's cone as solids to intersect and hole solids to subtract afterwards.

    A shadow of one polygon gives its outer border's pyramid (apex at the light) and its
    holes' solids (:func:`_hole_solids`; some are callables of the intersection's top, see
    :func:`intersect_cones`); a shadow of several polygons gives its slab-cut cone
    (:func:`light_cone`), holes included.
    """
    cones, holes = [], []
    for v in views:
        L = lights_world[v.light]
        parts = region_rings(v.region_desk)
        if len(parts) == 1:
            ext, hole_rings = parts[0]
            check_light_above(L, desk_z=desk_z, height_m=height_m)
            cones.append(light_pyramid(ext, L, desk_z=desk_z))
            if len(hole_rings):
                holes.extend(_hole_solids(list(hole_rings), L, desk_z))
        else:
            cones.append(light_cone(v.region_desk, L, desk_z=desk_z, height_m=height_m))
    return cones, holes


def visual_hull(views: list[ShadowPolygon], lights_world: np.ndarray, *, desk_z: float = 0.0,
                extra_cones: list | None = None, cfg: Reconstruction = RECONSTRUCTION
                ) -> HullResult:
    """Intersect the view cones of every usable shadow.

    Parameters
    ----------
    views : list of ShadowPolygon
        One per captured light; those with flags are dropped.
    lights_world : (L, 3) float
        Light positions (calibrated), indexed by ``ShadowPolygon.light``.
    extra_cones : list of manifold3d.Manifold, optional
        Further solids to intersect (the side camera's silhouette cone).

    Returns
    -------
    HullResult
    """
    t0 = time.perf_counter()
    lights_world = np.asarray(lights_world, float)
    usable = [v for v in views if v.usable]
    dropped = {v.light: v.flags for v in views if not v.usable}
    if len(usable) < cfg.min_views:
        why = "; ".join(f"light {k}: {', '.join(f)}" for k, f in sorted(dropped.items()))
        flags = {f for fl in dropped.values() for f in fl}
        if views and flags <= {"empty"}:
            fix = "No shadow in any view: place an object on the desk."
        elif "cut_by_desk_edge" in flags:
            fix = "Move the object towards the desk centre (its shadows leave the desk)."
        elif "dark" in flags:
            fix = "Replace the burnt-out lights, or capture with the ones that work."
        elif "arm_in_view" in flags:
            fix = "Keep arms off the desk during the capture, then capture again."
        else:
            fix = "Move the object towards the desk centre or check the lights."
        return HullResult(None, False,
                          f"only {len(usable)} usable views, need {cfg.min_views}"
                          + (f" ({why})" if why else "") + ". " + fix,
                          tuple(v.light for v in usable), dropped)
    t1 = time.perf_counter()
    solid, method = None, "cones"
    regions = [v.region_desk for v in usable]
    lights = [lights_world[v.light] for v in usable]
    if cfg.max_pockets > 0:
        solid, _ = hull_by_pockets(regions, lights, desk_z=desk_z, height_m=cfg.max_height_m,
                                   max_pockets=cfg.max_pockets * len(usable))
        method = "pockets"
    tri = None
    if solid is None:
        method = "pvh"
        got = pvh_mesh(regions, lights, desk_z=desk_z, height_m=cfg.max_height_m)
        if got is not None and not extra_cones and closed_oriented(got[1], len(got[0])):
            tri = got  # closed and oriented: a watertight mesh as it is (no Manifold built)
        elif got is not None:
            solid = manifold_of(*got)
    if solid is not None and extra_cones:
        solid = m3_intersect([solid, *extra_cones])
    if solid is None and tri is None:
        method = "cones"
        cones, holes = _view_solids(usable, lights_world, desk_z, cfg.max_height_m)
        solid = intersect_cones(cones + list(extra_cones or []), holes=holes, desk_z=desk_z,
                                height_m=cfg.max_height_m)
    t2 = time.perf_counter()
    if tri is not None:
        import trimesh

        pos, faces = tri[0], tri[1].astype(np.int64)
        a, b, c = pos[faces[:, 0]], pos[faces[:, 1]], pos[faces[:, 2]]
        empty = not np.einsum("ij,ij->", a, np.cross(b, c)) > 0  # six times the volume
        mesh = trimesh.Trimesh(pos, faces, process=False)
    else:
        empty = solid.is_empty() or solid.volume() <= 0
    if empty:
        return HullResult(None, False, "the view cones do not intersect: the shadows are "
                          "inconsistent (wrong light positions or a moving object); "
                          "recalibrate the lights (pwb calibrate-lights) and keep the object "
                          "still during the capture",
                          tuple(v.light for v in usable), dropped)
    if tri is None:
        mesh = manifold_to_trimesh(solid)
    t3 = time.perf_counter()
    return HullResult(mesh, True, "", tuple(v.light for v in usable), dropped,
                      len(extra_cones or []),
                      {"cones": (t1 - t0) * 1e3, "intersect": (t2 - t1) * 1e3,
                       "mesh": (t3 - t2) * 1e3}, method)
