"""Summaries of units of work: means over what was reconstructed, per object, and how
much was (a leaf of :mod:`pwb.design`: the evaluation and the rendered stage both use it).

Stage: design. A unit that was not reconstructed carries no score and is left out of every
mean; where nothing was reconstructed the means are None, never a zero error.
"""

from __future__ import annotations

import numpy as np

SCORES = ("mean_pct", "rms_pct", "max_pct", "mean_pct_diag", "rms_pct_diag", "max_pct_diag")


def summarise(results: list[dict], objects, prefix: str = "floor_") -> dict:
    """Means over the reconstructed units and per object; how many were reconstructed.

    Returns
    -------
    dict
        ``{prefix}mean_pct`` ... over every reconstructed (object, pose), ``cap_mm`` (mean
        cap over objects with a flat top), ``reconstructed_pct``, and ``per_object`` (each
        object's means, ``n_ok`` of ``n``, the per-pose values for spreads). Scores are None
        where nothing was reconstructed: never a zero error.
    """
    ok = [r for r in results if r.get("ok")]
    out: dict = {"units": len(results), "reconstructed": len(ok),
                 "reconstructed_pct": 100.0 * len(ok) / max(len(results), 1)}
    for s in SCORES:
        out[prefix + s] = float(np.mean([r[s] for r in ok])) if ok else None
    caps = [r["cap_mm"] for r in ok if r.get("flat_top_m2", 0) > 1e-4 and "cap_mm" in r]
    out["cap_mm"] = float(np.mean(caps)) if caps else None
    per = {}
    for name in objects:
        rs = [r for r in results if r["object"] == name]
        oks = [r for r in rs if r.get("ok")]
        e = {"n": len(rs), "n_ok": len(oks),
             "values": [r["mean_pct"] if r.get("ok") else None for r in rs],
             "reasons": [r.get("reason", "") for r in rs if not r.get("ok")]}
        for s in SCORES:
            e[s] = float(np.mean([r[s] for r in oks])) if oks else None
        if oks and "cap_mm" in oks[0]:
            e["cap_mm"] = float(np.mean([r["cap_mm"] for r in oks]))
            e["flat_top"] = bool(oks[0].get("flat_top_m2", 0) > 1e-4)
        side = [r["side"] for r in oks if isinstance(r.get("side"), dict)]
        if side:
            e["side"] = side[0]
        per[name] = e
    out["per_object"] = per
    return out
