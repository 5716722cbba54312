"""Frames to mesh: the reconstruction stages wired together (no devices, no I/O).

Stage: reconstruction. ``reconstruct_from_frames`` takes one shadow frame per ceiling light
(and optionally side frames), normalises each, extracts its shadow polygon on the desk,
and intersects the view cones into a hull. The camera models are the seam where
calibration plugs in: today the rig's nominal models (the under camera's lens distortion is
the rig's known ``realism_distortion`` when the twin's realism is on); later the file that
``pwb.calibration`` writes.
"""

from __future__ import annotations

import functools
import time

import numpy as np

from pwb.config import RECONSTRUCTION, Reconstruction
from pwb.reconstruction.hull import HullResult, visual_hull
from pwb.reconstruction.polygons import ShadowPolygon, normalise_boxed, shadow_polygon
from pwb.types import CameraModel


def shadow_view(light: int, image: np.ndarray, model: CameraModel, *,
                background: np.ndarray | None = None, desk_z: float = 0.0,
                tol_m: float | None = None, cfg: Reconstruction = RECONSTRUCTION,
                ratios: dict | None = None) -> ShadowPolygon:
    """The :class:`ShadowPolygon` of one light's shadow frame (one view of
    :func:`shadow_views`).

    Parameters
    ----------
    ratios : dict, optional
        Where given and the view was traced blurred, the normalised frame and its shadow
        box (:func:`~pwb.reconstruction.polygons.normalise_boxed`) are kept in it,
        ``ratios[light] = (ratio, box)``, so that :func:`retrace_thin` traces the view
        again without normalising it again (a view traced fine is never traced again).
    """
    ratio, box = normalise_boxed(image, background, cfg=cfg)
    view = shadow_polygon(ratio, model, light, desk_z=desk_z, tol_m=tol_m, cfg=cfg, box=box)
    if ratios is not None and view.trace == "blurred":
        ratios[light] = (ratio, box)
    return view


def shadow_views(frames: dict[int, np.ndarray], model: CameraModel, *,
                 backgrounds: dict[int, np.ndarray] | None = None, desk_z: float = 0.0,
                 tol_m: float | None = None, cfg: Reconstruction = RECONSTRUCTION
                 ) -> list[ShadowPolygon]:
    """One :class:`ShadowPolygon` per light from its shadow frame.

    Parameters
    ----------
    frames : dict of int to (H, W) float
        Shadow frame of each ceiling light (index -> image).
    model : CameraModel
        Under-desk camera.
    backgrounds : dict of int to (H, W) float, optional
        Empty-desk frames per light (calibration); else the lit level is estimated.
    """
    views: list[ShadowPolygon] = []
    ratios: dict = {}
    for k, img in sorted(frames.items()):
        views.append(shadow_view(k, img, model, background=None if backgrounds is None
                                 else backgrounds.get(k), desk_z=desk_z, tol_m=tol_m,
                                 cfg=next_view_cfg(views, cfg), ratios=ratios))
    return retrace_thin(views, frames, model, backgrounds=backgrounds, desk_z=desk_z,
                        tol_m=tol_m, cfg=cfg, ratios=ratios)


def next_view_cfg(views, cfg: Reconstruction = RECONSTRUCTION) -> Reconstruction:
    """The settings for the next view of a capture (``views``: the views made so far, a
    list or a dict of them): once a view was traced fine (it had thin features), the rest
    go straight to the fine trace (``thin_feature_px=None``: no blurred trace, no check;
    see :func:`retrace_thin`)."""
    made = views.values() if isinstance(views, dict) else views
    if cfg.thin_feature_px is not None and any(v.trace == "fine" for v in made):
        return _fine_cfg(cfg)
    return cfg


@functools.lru_cache(maxsize=8)
def _fine_cfg(cfg: Reconstruction) -> Reconstruction:
    """``cfg`` without the thin check (every view traced fine), cached per ``cfg``."""
    from dataclasses import replace

    return replace(cfg, thin_feature_px=None)


def retrace_thin(views: list[ShadowPolygon], frames: dict[int, np.ndarray],
                 model: CameraModel, *, backgrounds: dict[int, np.ndarray] | None = None,
                 desk_z: float = 0.0, tol_m: float | None = None,
                 cfg: Reconstruction = RECONSTRUCTION, ratios: dict | None = None
                 ) -> list[ShadowPolygon]:
    """Where any view of a capture has thin features, every view of it traced fine.

    Thin parts belong to the object, not to one view: a view whose blurred trace moves no
    border point by more than ``cfg.thin_feature_px`` still has its tips rounded by the
    blur (measured on the twin's organic set: by 0.6-1.0 px, the tips' borders 0.1-0.15 px
    inside the exact shadow on average, and the hull missing up to 2 % of the object).
    The views traced ``"blurred"`` (:class:`ShadowPolygon`'s ``trace``) are traced again
    on the pixels when another view was traced ``"fine"``; a capture whose views are all
    blurred (a cone, a box: nothing thin anywhere) keeps them.

    Parameters
    ----------
    views : list of ShadowPolygon
        One per light, as :func:`shadow_view` made them.
    frames : dict of int to (H, W) float
        The same capture's shadow frames (light index -> image).
    ratios : dict, optional
        The normalised frames that :func:`shadow_view` kept (light -> ``(ratio, box)``):
        a view found there is traced again from them; others are normalised again.
    """
    if cfg.thin_feature_px is None or not any(v.trace == "fine" for v in views):
        return views
    if all(v.trace == "fine" for v in views):
        return views
    fine = _fine_cfg(cfg)
    ratios = {} if ratios is None else ratios

    def again(v: ShadowPolygon) -> ShadowPolygon:
        if v.light in ratios:
            ratio, box = ratios[v.light]
            return shadow_polygon(ratio, model, v.light, desk_z=desk_z, tol_m=tol_m,
                                  cfg=fine, box=box)
        return shadow_view(v.light, frames[v.light], model, background=None
                           if backgrounds is None else backgrounds.get(v.light),
                           desk_z=desk_z, tol_m=tol_m, cfg=fine)

    return [v if v.trace == "fine" else again(v) for v in views]


def reconstruct_from_frames(frames: dict[int, np.ndarray], model: CameraModel,
                            lights_world: np.ndarray, *,
                            backgrounds: dict[int, np.ndarray] | None = None,
                            side_frames: list[np.ndarray] | None = None,
                            side_model: CameraModel | None = None, desk_z: float = 0.0,
                            tol_m: float | None = None, flags: dict[int, tuple] | None = None,
                            cfg: Reconstruction = RECONSTRUCTION
                            ) -> tuple[HullResult, list[ShadowPolygon]]:
    """Shadow frames (and optional side frames) -> visual hull.

    Parameters
    ----------
    frames : dict of int to (H, W) float
    model : CameraModel
    lights_world : (L, 3) float
        Calibrated light positions.
    side_frames : list of (H, W) float, optional
        Side-camera frames (see :mod:`pwb.reconstruction.side`); needs ``side_model``.
    flags : dict of int to tuple of str, optional
        Capture-time problems per light (dark frame, arm in view): those views are dropped.

    Returns
    -------
    result : HullResult
        ``timings_ms`` gains ``polygons`` and ``total``.
    views : list of ShadowPolygon
    """
    t0 = time.perf_counter()
    views = shadow_views(frames, model, backgrounds=backgrounds, desk_z=desk_z, tol_m=tol_m,
                         cfg=cfg)
    polygons_ms = (time.perf_counter() - t0) * 1e3
    return reconstruct_from_views(views, lights_world, side_frames=side_frames,
                                  side_model=side_model, desk_z=desk_z, flags=flags,
                                  polygons_ms=polygons_ms, cfg=cfg)


def capture_views(views: dict[int, ShadowPolygon], frames: dict[int, np.ndarray],
                  model: CameraModel, lights_world: np.ndarray, *,
                  work_s: dict[int, float] | None = None, desk_z: float = 0.0,
                  cfg: Reconstruction = RECONSTRUCTION, ratios: dict | None = None, **kw
                  ) -> tuple[HullResult, list[ShadowPolygon]]:
    """A live capture's hull from the views made while its lights settled (``views``,
    light index -> :class:`ShadowPolygon`, each made with :func:`next_view_cfg`): any view
    not made yet is made now, in light order, each with :func:`next_view_cfg` of all the
    views made before it (so none is traced blurred after one was traced fine);
    :func:`retrace_thin` then traces the blurred ones again where another had thin
    features (from ``ratios``, the normalised frames :func:`shadow_view` kept, where the
    caller passed it them), then :func:`reconstruct_from_views` (``kw``: its side frames,
    side model and flags). ``timings_ms["polygons"]`` is the work done while the lights
    settled (``work_s``, seconds per light) plus this call's."""
    t0 = time.perf_counter()
    ratios = {} if ratios is None else ratios
    made = dict(views)
    for k in sorted(frames):
        if made.get(k) is None:
            made[k] = shadow_view(k, frames[k], model, desk_z=desk_z,
                                  cfg=next_view_cfg(made, cfg), ratios=ratios)
    out = retrace_thin([made[k] for k in sorted(frames)], frames, model, desk_z=desk_z,
                       cfg=cfg, ratios=ratios)
    polygons_s = sum((work_s or {}).values()) + time.perf_counter() - t0
    return reconstruct_from_views(out, lights_world, desk_z=desk_z,
                                  polygons_ms=1e3 * polygons_s, cfg=cfg, **kw)


def reconstruct_from_views(views: list[ShadowPolygon], lights_world: np.ndarray, *,
                           side_frames: list[np.ndarray] | None = None,
                           side_model: CameraModel | None = None, desk_z: float = 0.0,
                           flags: dict[int, tuple] | None = None, polygons_ms: float = 0.0,
                           cfg: Reconstruction = RECONSTRUCTION
                           ) -> tuple[HullResult, list[ShadowPolygon]]:
    """The second half of :func:`reconstruct_from_frames`: shadow polygons already
    extracted (:func:`shadow_views`, or one view at a time while a capture waits for the
    next light: :func:`pwb.reconstruction.polygons.shadow_polygon` of
    :func:`~pwb.reconstruction.polygons.normalise_shadow`, in light order) -> visual hull.

    ``polygons_ms`` is reported as ``timings_ms["polygons"]`` and counted in ``total``.
    """
    from dataclasses import replace

    t1 = time.perf_counter()
    if flags:
        views = [replace(v, flags=tuple(v.flags) + tuple(flags.get(v.light, ()))) for v in views]
    extra = []
    if side_frames:
        from pwb.reconstruction.side import side_cone

        if side_model is None:
            raise ValueError("side_frames need side_model (the side camera's CameraModel)")
        cone = side_cone(side_frames, side_model, cfg=cfg)
        if cone is not None:
            extra.append(cone)
    t2 = time.perf_counter()
    res = visual_hull(views, lights_world, desk_z=desk_z, extra_cones=extra, cfg=cfg)
    t3 = time.perf_counter()
    tm = dict(res.timings_ms)
    tm.update(polygons=polygons_ms, side=(t2 - t1) * 1e3, total=polygons_ms + (t3 - t1) * 1e3)
    return replace(res, timings_ms=tm), views
