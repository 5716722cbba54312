"""A picture of a rig: the workbench from above and from the front, drawn from the rig file.

Everything is computed from :class:`pwb.rig.Rig`: camera frustums are the rays of
:meth:`pwb.types.CameraModel.rays` through the film corners, so the figure shows what the
cameras really see (a wrong ``fov_x`` or ``target`` shows up as a wrong frustum). Uses
matplotlib's Agg canvas directly, so it never touches pyplot's global backend.
"""

from __future__ import annotations

import logging
import os
import tempfile
from pathlib import Path

import numpy as np

from pwb.rig import Rig
from pwb.types import CameraModel

log = logging.getLogger(__name__)

#: Output size in pixels (width, height) at :data:`DPI`: fits a README column.
FIG_SIZE_PX = (1100, 500)
DPI = 110

# One colour per device, the same in both panels.
_C = {
    "desk": "#9ecae1", "desk_edge": "#3182bd", "ceiling": "#e6a700", "gesture": "#d62728",
    "under_cam": "#2ca02c", "under_light": "#98df8a", "side_cam": "#9467bd",
    "side_light": "#ff7f0e", "user": "#444444",
}


def film_corners(cam: CameraModel) -> np.ndarray:
    """(4, 2) ``(u, v)`` of the film's outer corners (pixel edges, not centres), in order
    top-left, top-right, bottom-right, bottom-left."""
    w, h = cam.width - 0.5, cam.height - 0.5
    return np.array([[-0.5, -0.5], [w, -0.5], [w, h], [-0.5, h]])


def frustum_ends(cam: CameraModel, *, reach: float, z_floor: float | None = None) -> np.ndarray:
    """(4, 3) world end points of the four corner rays of ``cam``.

    Each ray runs ``reach`` metres from the camera centre, or stops where it meets the plane
    ``z = z_floor`` first (a camera above the desk sees the glass, not through it).
    """
    c = cam.center_world
    d = cam.rays(film_corners(cam))
    s = np.full(len(d), float(reach))
    if z_floor is not None:
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (z_floor - c[2]) / d[:, 2]
        hit = np.isfinite(t) & (t > 0) & (t < s)
        s[hit] = t[hit]
    return c + d * s[:, None]


def _cone_edges(apex, target, half_angle_deg: float, normal, length: float) -> np.ndarray:
    """(2, 3) end points of a cone's outline as seen along ``normal`` (the view direction)."""
    d = np.asarray(target, float) - apex
    d /= np.linalg.norm(d)
    w = np.cross(normal, d)
    if np.linalg.norm(w) < 1e-9:  # looking straight down the beam: no outline to draw
        return np.empty((0, 3))
    w /= np.linalg.norm(w)
    a = np.radians(half_angle_deg)
    return np.array([apex + length * (np.cos(a) * d + s * np.sin(a) * w) for s in (-1, 1)])


def _camera_glyph(ax, p2, color, label, marker="s"):
    ax.plot(*p2, marker=marker, ms=8, color=color, mec="black", mew=0.6, ls="none",
            label=label, zorder=5)


def _draw_view(ax, rig: Rig, axes: tuple[int, int], *, top: bool) -> None:
    """Draw one projection; ``axes`` picks world coordinates (0=x, 1=y, 2=z) for the plot."""
    i, j = axes
    normal = np.zeros(3)
    normal[3 - i - j] = 1.0  # the dropped axis is the viewing direction
    desk = rig.desk
    hx, hy = desk.half_extent
    P = lambda pts: np.atleast_2d(pts)[:, [i, j]]  # noqa: E731

    # Desk glass.
    if top:
        ax.add_patch(_rect(-hx, -hy, 2 * hx, 2 * hy, fc=_C["desk"], ec=_C["desk_edge"], lw=1.5,
                           alpha=0.6, label="desk glass", zorder=1))
    else:
        ax.plot([-hx, hx], [desk.z, desk.z], color=_C["desk_edge"], lw=4, solid_capstyle="butt",
                label="desk glass", zorder=3)

    # Under-desk camera: its frustum to the glass.
    ucam = rig.under_camera.model()
    uc = ucam.center_world
    foot = frustum_ends(ucam, reach=1e3, z_floor=desk.z)
    if top:
        ring = np.vstack([foot, foot[:1]])
        ax.plot(*P(ring).T, color=_C["under_cam"], lw=1.2, ls="--", zorder=4,
                label="under camera footprint")
    else:
        for e in foot:
            ax.plot(*P(np.vstack([uc, e])).T, color=_C["under_cam"], lw=1.0, zorder=2)
        lo, hi = P(foot)[:, 0].min(), P(foot)[:, 0].max()
        ax.fill([P(uc)[0, 0], lo, hi], [P(uc)[0, 1], desk.z, desk.z], color=_C["under_cam"],
                alpha=0.12, zorder=1)
    _camera_glyph(ax, P(uc)[0], _C["under_cam"], "under camera (below)")
    ul = P(rig.under_light_positions)
    ax.plot(*ul.T, marker="o", ms=6, color=_C["under_light"], mec="black", mew=0.6, ls="none",
            label="under-desk IR lights", zorder=5)

    # Ceiling lights, with their indices.
    cl = rig.ceiling.positions
    if top:
        r = np.hypot(cl[:, 0], cl[:, 1])
        if np.ptp(r) < 1e-6 and np.ptp(cl[:, 2]) < 1e-6:  # a ring: draw it
            t = np.linspace(0, 2 * np.pi, 200)
            ax.plot(r[0] * np.cos(t), r[0] * np.sin(t), color=_C["ceiling"], lw=0.8, ls=":",
                    zorder=2)
    g = rig.ceiling.gesture_light
    ax.plot(*P(cl).T, marker="*", ms=12, color=_C["ceiling"], mec="black", mew=0.5, ls="none",
            label="ceiling IR lights, index", zorder=5)
    ax.plot(*P(cl[g]).T, marker="o", ms=16, mfc="none", mec=_C["gesture"], mew=1.5, ls="none",
            label=f"gesture light ({g})", zorder=4)
    for k, p in enumerate(P(cl)):
        off = (0, 9) if not top else 14 * p / max(np.linalg.norm(p), 1e-9)
        ax.annotate(str(k), p, xytext=off, textcoords="offset points", ha="center",
                    va="center", fontsize=8, zorder=6)

    # Side camera: the four corner rays out to the far desk corner. From the side they stop
    # on the glass; from above they are drawn unclipped so the horizontal field shows.
    scam = rig.side_camera.model()
    sc = scam.center_world
    corners = np.array([[sx * hx, sy * hy, desk.z] for sx in (-1, 1) for sy in (-1, 1)])
    reach = float(np.linalg.norm(corners - sc, axis=1).max())
    ends = frustum_ends(scam, reach=reach, z_floor=None if top else desk.z)
    pe = P(ends)
    ps = P(sc)[0]
    for e in pe:
        ax.plot(*np.vstack([ps, e]).T, color=_C["side_cam"], lw=1.0, zorder=3)
    ax.fill(*_fan(ps, pe).T, color=_C["side_cam"], alpha=0.10, zorder=1)
    axis_end = P(sc + reach * scam.rays(np.array([[scam.K[0, 2], scam.K[1, 2]]]))[0])[0]
    ax.plot(*np.vstack([ps, axis_end]).T, color=_C["side_cam"], lw=0.8, ls=":", zorder=3)
    _camera_glyph(ax, ps, _C["side_cam"], "side camera + frustum")

    # Side light: its aim and its cut-off cone.
    sl = rig.side_light
    cone = _cone_edges(sl.position, sl.target, sl.cutoff_deg, normal, reach * 0.7)
    pl = P(sl.position)[0]
    for e in P(cone):
        ax.plot(*np.vstack([pl, e]).T, color=_C["side_light"], lw=1.0, ls="--", zorder=3)
    aim = P(sl.target)[0]
    ax.annotate("", aim, xytext=pl, arrowprops=dict(arrowstyle="->", color=_C["side_light"],
                                                    lw=1.4), zorder=6)
    ax.plot(*pl, marker="D", ms=6, color=_C["side_light"], mec="black", mew=0.6, ls="none",
            label="side IR light + cut-off", zorder=6)

    if top:
        # The user stands at the front edge (y = -depth/2), facing +y.
        ux, uy = 0.0, -hy - 0.12
        ax.plot(ux, uy, marker="^", ms=11, color=_C["user"], ls="none", label="user", zorder=6)
        ax.annotate("user (front edge)", (ux, uy), xytext=(9, 0), textcoords="offset points",
                    ha="left", va="center", fontsize=8)


def _rect(x, y, w, h, **kw):
    from matplotlib.patches import Rectangle

    return Rectangle((x, y), w, h, **kw)


def _fan(apex: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """(M, 2) polygon: the apex and the ray ends sorted by angle around it."""
    v = ends - apex
    order = np.argsort(np.arctan2(v[:, 1], v[:, 0]))
    ang = np.arctan2(v[order, 1], v[order, 0])
    # Start after the largest angular gap so the fan does not wrap through the back.
    gaps = np.diff(np.r_[ang, ang[0] + 2 * np.pi])
    start = (np.argmax(gaps) + 1) % len(order)
    order = np.roll(order, -start)
    return np.vstack([apex, ends[order]])


def _layout_equal(fig, axes, *, left_px, gap_px, bottom_px, top_px, right_px) -> None:
    """Place ``axes`` side by side at one height with 1:1 data aspect, sizing each to its
    limits; if they do not fit the width, shrink the height until they do."""
    w_px, h_px = fig.get_size_inches() * fig.dpi
    spans = []
    for ax in axes:
        x0, x1 = ax.get_xlim()
        y0, y1 = ax.get_ylim()
        spans.append((x1 - x0) / (y1 - y0))  # width per unit height
    h = h_px - bottom_px - top_px
    free_w = w_px - left_px - right_px - gap_px * (len(axes) - 1)
    h = min(h, free_w / sum(spans))
    x = left_px
    for ax, span in zip(axes, spans, strict=True):
        ax.set_position((x / w_px, bottom_px / h_px, span * h / w_px, h / h_px))
        ax.set_aspect("equal", adjustable="box")
        x += span * h + gap_px


def plot_rig(rig: Rig, out_png: str | os.PathLike) -> Path:
    """Draw ``rig`` from above (x-y) and from the user's side (x-z) into a PNG.

    The file is written atomically (a temporary file in the same folder, then
    ``os.replace``), so a reader never sees half a PNG.

    Parameters
    ----------
    rig : Rig
        The rig, e.g. from :func:`pwb.rig.load_rig`.
    out_png : path
        Where to write; parent folders are created.

    Returns
    -------
    Path
        ``out_png``.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    out = Path(out_png)
    w_px, h_px = FIG_SIZE_PX
    fig = Figure(figsize=(w_px / DPI, h_px / DPI), dpi=DPI)
    FigureCanvasAgg(fig)
    ax_top = fig.add_axes((0, 0, 1, 1))
    ax_side = fig.add_axes((0, 0, 1, 1))
    _draw_view(ax_top, rig, (0, 1), top=True)
    _draw_view(ax_side, rig, (0, 2), top=False)
    for ax, title, ylab in ((ax_top, "from above (looking down)", "y (m), away from user"),
                            (ax_side, "from the user's side (looking +y)", "z (m), up")):
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("x (m), user's right", fontsize=9)
        ax.set_ylabel(ylab, fontsize=9)
        ax.tick_params(labelsize=8)
        ax.grid(True, lw=0.4, alpha=0.5)
        ax.autoscale_view()
        ax.margins(0.07)
    _layout_equal(fig, [ax_top, ax_side], left_px=64, gap_px=64, bottom_px=48, top_px=26,
                  right_px=200)

    handles, labels = {}, {}
    for ax in (ax_top, ax_side):
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if not lab.startswith("_") and lab not in labels:
                handles[lab], labels[lab] = h, lab
    legend_x = ax_side.get_position().x1 + 10 / w_px
    leg = fig.legend(list(handles.values()), list(labels), loc="center left",
                     bbox_to_anchor=(legend_x, 0.5), fontsize=8, frameon=False, handlelength=1.6,
                     title=f"rig '{rig.name}'\n{Path(rig.path).name}", title_fontsize=9)
    leg._legend_box.align = "left"

    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.stem}-", suffix=".png", dir=out.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            fig.savefig(f, format="png", dpi=DPI)
        os.chmod(tmp, 0o644)  # mkstemp makes it 0600; a figure is for everyone to read
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    log.info("wrote %s", out)
    return out
