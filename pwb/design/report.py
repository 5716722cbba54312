"""Reports: ``results.json``, the PNG figures and a self-contained ``report.html``.

Stage: design, output. :func:`write_compare` evaluates one or more rigs on the same
objects and poses (same seed) and writes everything a designer reads; with two or more rigs
it adds each rig's difference from the first, per (object, pose) pair, and whether the
mean difference exceeds the spread of the poses (twice its standard error).
:func:`confirm_best` is a sweep's confirmation: the base rig and the best layouts,
rendered, on poses the sweep never used.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

import numpy as np

from pwb.design.evaluate import evaluate_rig
from pwb.recording import atomic_write_bytes, atomic_write_json


def paired_difference(a_units: list[dict], b_units: list[dict], key="mean_pct") -> dict:
    """B minus A over the (object, pose) pairs both reconstructed.

    Returns
    -------
    dict
        ``mean``, ``sd``, ``n``, ``se`` (sd / sqrt(n)), ``rel_pct`` (mean / A's mean),
        ``exceeds_spread`` (|mean| > 2 se), ``a_mean``, ``b_mean``; per object the same
        under ``per_object``.
    """
    def idx(units):
        return {(u["object"], u["pose"]["index"]): u for u in units if u.get("ok")}

    ia, ib = idx(a_units), idx(b_units)

    def stats(keys):
        if not keys:
            return {"n": 0, "mean": None, "exceeds_spread": False}
        d = np.array([ib[k][key] - ia[k][key] for k in keys])
        a = float(np.mean([ia[k][key] for k in keys]))
        sd = float(d.std(ddof=1)) if len(d) > 1 else float("nan")
        se = sd / np.sqrt(len(d)) if len(d) > 1 else float("nan")
        return {"n": len(d), "mean": float(d.mean()), "sd": sd, "se": se, "a_mean": a,
                "b_mean": a + float(d.mean()), "rel_pct": 100 * float(d.mean()) / a if a else None,
                "exceeds_spread": bool(len(d) > 1 and abs(d.mean()) > 2 * se)}

    shared = sorted(set(ia) & set(ib))
    out = stats(shared)
    out["per_object"] = {o: stats([k for k in shared if k[0] == o])
                         for o in sorted({k[0] for k in shared})}
    out["only_a"] = len(set(ia) - set(ib))
    out["only_b"] = len(set(ib) - set(ia))
    return out


def _img(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode()
    return f'<img src="data:image/png;base64,{data}" alt="{html.escape(path.name)}">'


def _fmt(v, nd=3):
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return html.escape(str(v))


def _table(head: list[str], rows: list[list]) -> str:
    h = "".join(f"<th>{html.escape(c)}</th>" for c in head)
    body = "".join("<tr>" + "".join(f"<td>{_fmt(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{h}</tr>{body}</table>"


def _public(res: dict) -> dict:
    out = {k: v for k, v in res.items() if not k.startswith("_")}
    out["coverage"] = res["_coverage"].to_dict()
    out["pointing"] = {k: v for k, v in res["_pointing"].items()}
    out["cost"] = res["_cost"]
    return out


def write_compare(rigs: list, out: str | Path, *, objects, poses: int, seed: int,
                  samples: int, render: bool, engine, coverage_height: float = 0.30,
                  calibration_root=None, title: str | None = None) -> dict:
    """Evaluate ``rigs`` on the same objects and poses; write the report folder ``out``.

    Returns
    -------
    dict
        ``results`` (per rig), ``comparison`` (each rig against the first), ``files`` and
        ``summary_lines`` for the console.
    """
    from pwb.design import figures
    from pwb.rigplot import plot_rig

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results = [evaluate_rig(r, objects=objects, poses=poses, seed=seed, samples=samples,
                            render=render, engine=engine, coverage_height=coverage_height,
                            calibration_root=calibration_root) for r in rigs]
    from pwb.rig import load_rig

    labels = [r["rig"]["name"] for r in results]
    if len(set(labels)) < len(labels):
        labels = [f"{n} ({Path(r).name})" for n, r in zip(labels, rigs, strict=True)]
    half = [load_rig(r).desk.half_extent for r in rigs]
    files = {"coverage": figures.plot_coverage(
        [(lab, r["_coverage"]) for lab, r in zip(labels, results, strict=True)],
        out / "coverage.png")}
    files["error_map"] = figures.plot_error_maps(
        [(lab, r["floor_units"], h) for lab, r, h in zip(labels, results, half, strict=True)],
        out / "error_map.png")
    files["pointing"] = figures.plot_pointing(
        [(lab, r["_pointing"], h) for lab, r, h in zip(labels, results, half, strict=True)],
        out / "pointing.png")
    rend = [r.get("rendered", {}).get("per_object") for r in results] if render else None
    files["objects"] = figures.plot_object_bars(labels, [r["per_object"] for r in results],
                                                out / "objects.png", rendered=rend)
    if render:
        files["rendered_map"] = figures.plot_error_maps(
            [(lab, r["rendered"]["results"], h)
             for lab, r, h in zip(labels, results, half, strict=True)],
            out / "rendered_map.png", label="rendered mean error (% of diameter)")
    for k, r in enumerate(rigs):
        files[f"rig_{k}"] = plot_rig(load_rig(r), out / f"rig_{k}.png")
    comparison = []
    for k in range(1, len(results)):
        c = {"a": labels[0], "b": labels[k],
             "floor": paired_difference(results[0]["floor_units"], results[k]["floor_units"]),
             "coverage_pct": results[k]["coverage_pct"] - results[0]["coverage_pct"],
             "pointing_pct": results[k]["pointing_pct"] - results[0]["pointing_pct"]}
        if render:
            c["rendered"] = paired_difference(results[0]["rendered"]["results"],
                                              results[k]["rendered"]["results"])
        comparison.append(c)
    payload = {"objects": list(objects), "poses": poses, "seed": seed, "samples": samples,
               "render": render, "rigs": [str(r) for r in rigs],
               "results": [_public(r) for r in results], "comparison": comparison}
    atomic_write_json(out / "results.json", payload)
    lines = _summary_lines(labels, results, comparison, render)
    _write_html(out / "report.html", title or ("pwb design: " + " vs ".join(labels)),
                labels, results, comparison, files, render, payload, lines)
    return {"results": results, "comparison": comparison, "files": files,
            "summary_lines": lines, "labels": labels}


def _summary_lines(labels, results, comparison, render) -> list[str]:
    lines = []
    for lab, r in zip(labels, results, strict=True):
        s = (f"{lab}: floor mean {_fmt(r['floor_mean_pct'])} % (rms {_fmt(r['floor_rms_pct'])}, "
             f"max {_fmt(r['floor_max_pct'], 2)}), reconstructed {r['reconstructed']}/"
             f"{r['units']}, coverage {r['coverage_pct']:.1f} %, pointing "
             f"{r['pointing_pct']:.0f} %, {r['lights']} lights, capture "
             f"{r['capture_s']:.2f} s")
        if render:
            s += f", rendered mean {_fmt(r['rendered']['rendered_mean_pct'])} %"
        lines.append(s)
    for c in comparison:
        for stage in ("floor", "rendered"):
            d = c.get(stage)
            if not d or d["mean"] is None:
                continue
            lines.append(f"{c['b']} - {c['a']} ({stage}): {d['mean']:+.3f} % points "
                         f"({_fmt(d['rel_pct'], 1)} %) over {d['n']} shared poses, "
                         f"{'exceeds' if d['exceeds_spread'] else 'within'} the pose spread "
                         f"(2 s.e. = {2 * d['se']:.3f})")
    return lines


CSS = ("body{font-family:sans-serif;max-width:1400px;margin:1em auto;padding:0 1em}"
       "table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #bbb;"
       "padding:2px 6px;font-size:13px;text-align:right}th{background:#eee}"
       "img{max-width:100%;border:1px solid #ddd;margin:4px 0}.note{color:#555;font-size:13px}")


def _write_html(path, title, labels, results, comparison, files, render, payload, lines):
    h = [f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
         f"</title><style>{CSS}</style></head><body><h1>{html.escape(title)}</h1>"]
    h.append(f"<p class='note'>{len(payload['objects'])} objects x {payload['poses']} poses "
             f"(seed {payload['seed']}, anywhere they fit on the desk, any yaw); Metro "
             f"{payload['samples']} samples per direction; errors in % of the object's "
             "diameter (the paper's Table 1), '_diag' in % of its bounding-box diagonal."
             "</p><ul>" + "".join(f"<li>{html.escape(x)}</li>" for x in lines) + "</ul>")
    head = ["rig", "lights", "floor mean %", "rms %", "max %", "mean % diag",
            "reconstructed", "coverage %", "pointing %", "capture s", "hull ms"]
    if render:
        head += ["rendered mean %", "rendered rms %", "rendered reconstructed"]
    rows = []
    for lab, r in zip(labels, results, strict=True):
        row = [lab, r["lights"], r["floor_mean_pct"], r["floor_rms_pct"], r["floor_max_pct"],
               r["floor_mean_pct_diag"], f"{r['reconstructed']}/{r['units']}",
               r["coverage_pct"], r["pointing_pct"], r["capture_s"], r["hull_ms_median"]]
        if render:
            rr = r["rendered"]
            row += [rr["rendered_mean_pct"], rr["rendered_rms_pct"],
                    f"{rr['reconstructed']}/{rr['units']}"]
        rows.append(row)
    h.append("<h2>Summary</h2>" + _table(head, rows))
    h.append("<h2>Rigs</h2>" + "".join(_img(files[f"rig_{k}"]) for k in range(len(labels))))
    h.append("<h2>Floor error over the desk</h2><p class='note'>Each dot is one (object, "
             "pose) at its position; x: not reconstructed (too few shadows inside the "
             "camera's view).</p>" + _img(files["error_map"]))
    if render:
        h.append("<h2>Rendered pipeline error over the desk</h2>" + _img(files["rendered_map"]))
    h.append("<h2>Per object</h2>" + _img(files["objects"]))
    names = payload["objects"]
    prow = []
    for n in names:
        row = [n]
        for r in results:
            e = r["per_object"][n]
            row += [e["mean_pct"], f"{e['n_ok']}/{e['n']}"]
        prow.append(row)
    h.append(_table(["object"] + [x for lab in labels for x in (f"{lab} mean %", "ok")], prow))
    h.append("<h2>Coverage</h2><p class='note'>For a post of the given height at each point: "
             "how many lights cast its whole shadow inside the under-desk camera's view; "
             "hatched where fewer than the hull's minimum views do (it cannot be "
             "reconstructed there).</p>" + _img(files["coverage"]))
    brow = []
    for n in names:
        row = [n]
        for r in results:
            e = r["per_object"][n]
            side = e.get("side") or {}
            row += [e.get("cap_mm"), side.get("cap_mm"), side.get("mean_pct")]
        brow.append(row)
    h.append("<h2>Blind spot</h2><p class='note'>Cap: how far the hull rises above the "
             "object's top (mm; the paper's flat-top problem); with the side camera's exact "
             "silhouette cutting it (first pose), and the floor error then.</p>" +
             _table(["object"] + [x for lab in labels for x in
                                  (f"{lab} cap mm", "with side mm", "with side mean %")],
                    brow))
    h.append("<h2>Pointing coverage</h2><p class='note'>The twin's stored pointing arms: "
             "green where the gesture light's arm shadow reaches the desk's front edge with "
             "the fingertip in view and the side camera sees the fingertip with the arm "
             "leaving its left border.</p>" + _img(files["pointing"]))
    crow = [[lab, r["_cost"]["lights"], r["_cost"]["frames_per_light"],
             r["_cost"]["capture_s"], r["_cost"]["settle_total_s"],
             r["_cost"].get("hull_ms_median"), "x".join(map(str, r["_cost"]["under_resolution"]))]
            for lab, r in zip(labels, results, strict=True)]
    h.append("<h2>Cost</h2>" + _table(["rig", "lights", "frames/light", "capture s",
                                       "settle s", "hull ms (median)", "camera"], crow))
    if comparison:
        rows = []
        for c in comparison:
            for stage in ("floor", "rendered"):
                d = c.get(stage)
                if d and d["mean"] is not None:
                    rows.append([f"{c['b']} - {c['a']}", stage, d["mean"], d["rel_pct"],
                                 d["n"], 2 * d["se"], d["exceeds_spread"]])
        h.append("<h2>Differences</h2><p class='note'>Paired over the (object, pose) units "
                 "both rigs reconstructed; 'exceeds' when |mean| > 2 standard errors of the "
                 "pose-to-pose spread.</p>" +
                 _table(["pair", "stage", "mean diff (% pts)", "relative %", "pairs",
                         "2 s.e.", "exceeds spread"], rows))
    h.append("<p class='note'>Written by <code>pwb design</code>; the numbers are in "
             "results.json beside this file.</p></body></html>")
    atomic_write_bytes(path, "".join(h).encode())


def confirm_best(spec, out, summary: dict, engine, *, calibration_root=None) -> dict:
    """Render the base rig and the best layouts on poses the sweep never used."""
    rigs = [spec.base] + [Path(r["rig"]) for r in summary["best"][:spec.confirm["top"]]]
    cf = spec.confirm
    res = write_compare(rigs, Path(out) / "confirm", objects=spec.objects, poses=cf["poses"],
                        seed=cf["seed"], samples=cf["samples"], render=True, engine=engine,
                        coverage_height=spec.coverage_height,
                        calibration_root=calibration_root,
                        title=f"Sweep {spec.name}: confirmation on unseen poses")
    conf = []
    base = res["results"][0]
    for lab, r in zip(res["labels"][1:], res["results"][1:], strict=True):
        def ratio(k, stage=None, r=r):
            a = base[stage][k] if stage else base[k]
            b = r[stage][k] if stage else r[k]
            return None if a is None or b is None else b / a
        conf.append({"rig": lab, "floor_ratio": ratio("floor_mean_pct"),
                     "rendered_ratio": ratio("rendered_mean_pct", "rendered")})
    atomic_write_json(Path(out) / "confirm.json", {"confirm": conf,
                                                  "comparison": res["comparison"]})
    lines = res["summary_lines"] + [
        f"confirmed {c['rig']}: floor x{_fmt(c['floor_ratio'])}, rendered "
        f"x{_fmt(c['rendered_ratio'])} of the base rig" for c in conf]
    return {**res, "confirm": conf, "summary_lines": lines, "json": json.dumps(conf)}
