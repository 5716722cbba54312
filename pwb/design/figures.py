"""The designer's figures (PNG): error maps, coverage, pointing, per-object bars, Pareto.

Stage: design, output. Drawn on matplotlib's Agg canvas (never pyplot's global backend),
written atomically. Desk maps are seen from above: x to the user's right, y away from the
user (the user stands at the bottom edge).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from pwb.recording import atomic_write_bytes

DPI = 100


def _fig(w_in: float, h_in: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w_in, h_in), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    atomic_write_bytes(path, buf.getvalue())
    return path


def _desk_axes(ax, half_xy, title):
    hx, hy = half_xy
    ax.set_xlim(-hx, hx)
    ax.set_ylim(-hy, hy)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x (m)", fontsize=8)
    ax.set_ylabel("y (m)  (user at the bottom)", fontsize=8)
    ax.tick_params(labelsize=7)


def plot_coverage(panels: list[tuple[str, object]], path) -> Path:
    """Lights covering each desk point, one panel per rig; hatched: not reconstructable.

    ``panels``: (title, :class:`~pwb.design.coverage.CoverageMap`) pairs.
    """
    n = len(panels)
    fig = _fig(4.6 * n, 3.8)
    vmax = max(int(c.counts.max()) for _, c in panels) or 1
    for i, (title, c) in enumerate(panels):
        ax = fig.add_subplot(1, n, i + 1)
        dx, dy = c.xs[1] - c.xs[0], c.ys[1] - c.ys[0]
        ext = (c.xs[0] - dx / 2, c.xs[-1] + dx / 2, c.ys[0] - dy / 2, c.ys[-1] + dy / 2)
        im = ax.imshow(c.counts, origin="lower", extent=ext, cmap="viridis", vmin=0,
                       vmax=vmax, interpolation="nearest")
        bad = (~c.reconstructable).astype(float)
        if bad.any():
            ax.contourf(c.xs, c.ys, bad, levels=[0.5, 1.5], hatches=["////"], colors="none")
            ax.contour(c.xs, c.ys, bad, levels=[0.5], colors="red", linewidths=0.8)
        _desk_axes(ax, (ext[1], ext[3]), f"{title}: {c.coverage_pct:.1f} % reconstructable\n"
                   f"(post {c.height_m * 100:.0f} cm tall; red hatch: < {c.min_views} lights)")
        fig.colorbar(im, ax=ax, shrink=0.8, label="lights covering")
    fig.tight_layout()
    return _save(fig, path)


def plot_error_maps(panels: list[tuple[str, list[dict], tuple]], path, key="mean_pct",
                    label="floor mean error (% of diameter)") -> Path:
    """Each (object, pose) unit at its desk position, coloured by its error; a black x
    where it was not reconstructed. ``panels``: (title, units, desk half extent)."""
    n = len(panels)
    fig = _fig(4.6 * n, 3.8)
    vals = [u[key] for _, us, _ in panels for u in us if u.get("ok")]
    vmax = float(np.percentile(vals, 95)) if vals else 1.0
    for i, (title, units, half) in enumerate(panels):
        ax = fig.add_subplot(1, n, i + 1)
        ok = [u for u in units if u.get("ok")]
        bad = [u for u in units if not u.get("ok")]
        if ok:
            sc = ax.scatter([u["pose"]["x"] for u in ok], [u["pose"]["y"] for u in ok],
                            c=[u[key] for u in ok], cmap="magma_r", vmin=0, vmax=vmax, s=40,
                            edgecolors="k", linewidths=0.3)
            fig.colorbar(sc, ax=ax, shrink=0.8, label=label)
        if bad:
            ax.scatter([u["pose"]["x"] for u in bad], [u["pose"]["y"] for u in bad],
                       marker="x", c="k", s=30, label="not reconstructed")
            ax.legend(fontsize=7, loc="upper right")
        _desk_axes(ax, half, f"{title}: {len(ok)}/{len(units)} reconstructed")
    fig.tight_layout()
    return _save(fig, path)


def plot_pointing(panels: list[tuple[str, dict, tuple]], path) -> Path:
    """Fingertips of the stored pointing arms; green: seen by both views."""
    n = len(panels)
    fig = _fig(4.6 * n, 3.8)
    for i, (title, pt, half) in enumerate(panels):
        ax = fig.add_subplot(1, n, i + 1)
        xy = np.asarray(pt["tips_xy"])
        cov = np.asarray(pt["covered"], bool)
        ax.scatter(xy[cov, 0], xy[cov, 1], c="tab:green", s=18, label="covered")
        ax.scatter(xy[~cov, 0], xy[~cov, 1], c="tab:red", marker="x", s=22,
                   label="not seen by both views")
        ax.legend(fontsize=7, loc="upper right")
        _desk_axes(ax, half, f"{title}: pointing {pt['pointing_pct']:.0f} % of "
                   f"{pt['poses']} arms")
    fig.tight_layout()
    return _save(fig, path)


def plot_object_bars(labels: list[str], per_object: list[dict], path, *,
                     rendered: list[dict] | None = None, key="mean_pct") -> Path:
    """Per-object mean error, one bar per rig (floor; rendered hatched beside it)."""
    names = list(per_object[0])
    n = len(labels)
    groups = n * (2 if rendered else 1)
    w = 0.8 / groups
    fig = _fig(max(6.0, 1.1 * len(names) + 2), 3.8)
    ax = fig.add_subplot(1, 1, 1)
    x = np.arange(len(names))
    for i, (lab, po) in enumerate(zip(labels, per_object, strict=True)):
        vals = [po[nm].get(key) if po.get(nm) else None for nm in names]
        err = [np.std([v for v in po[nm]["values"] if v is not None])
               if po.get(nm) and any(v is not None for v in po[nm]["values"]) else 0
               for nm in names]
        j = i * (2 if rendered else 1)
        ax.bar(x - 0.4 + w * (j + 0.5), [np.nan if v is None else v for v in vals], w,
               yerr=err, label=f"{lab} floor", color=f"C{i}", capsize=2)
        if rendered:
            rp = rendered[i] or {}
            rv = [rp.get(nm, {}).get(key) for nm in names]
            ax.bar(x - 0.4 + w * (j + 1.5), [np.nan if v is None else v for v in rv], w,
                   label=f"{lab} rendered", color=f"C{i}", alpha=0.5, hatch="//")
    ax.set_xticks(x)
    ax.set_xticklabels(names, rotation=20, fontsize=8)
    ax.set_ylabel("mean error (% of diameter)")
    ax.set_title("Per object: mean / pose spread (1 s.d.)", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, path)


def plot_pareto(front: list[dict], trials: list[dict], base: dict, objective: str,
                path) -> Path:
    """Every scored trial (error against lights), the Pareto front and the base rig."""
    fig = _fig(6.0, 4.0)
    ax = fig.add_subplot(1, 1, 1)
    pts = [(r["lights"], r["value"], r.get("feasible")) for r in trials
           if r.get("status") == "done" and r.get("value") is not None]
    if pts:
        a = np.array([(p[0], p[1]) for p in pts], float)
        f = np.array([bool(p[2]) for p in pts])
        ax.scatter(a[~f, 0], a[~f, 1], c="0.7", s=14, label="infeasible (constraints)")
        ax.scatter(a[f, 0], a[f, 1], c="tab:blue", s=16, label="feasible")
    if front:
        ax.plot([r["lights"] for r in front], [r["value"] for r in front], "-o", c="tab:red",
                label="Pareto front", ms=5)
    if base.get(objective) is not None:
        ax.scatter([base["lights"]], [base[objective]], marker="*", s=160, c="gold",
                   edgecolors="k", label="base rig", zorder=5)
    ax.set_xlabel("ceiling lights")
    ax.set_ylabel(objective.replace("_", " "))
    ax.set_xlim(3.5, 24.5)
    ax.set_title("Error against the number of lights (lower left is better)", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, path)
