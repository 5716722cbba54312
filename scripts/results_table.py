"""Print the benchmark figures of benchmarks/results/*.json as a Markdown table with targets.

Run: ``.venv/bin/python scripts/results_table.py`` (the README's "Measured" table). Figures
of ``benchmarks/results/NAME.json`` (the full runs) first, then those only the latest
``--quick`` run in ``benchmarks/results/quick/NAME.json`` has, marked "(quick)".
"""

from __future__ import annotations

import json
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# figure -> (target, "<=" or ">="); from the issues' statements
TARGETS = {
    "shadow_frame_ms_320x240": (15, "<="), "capture7_ms_320x240": (150, "<="),
    "reflection_frame_ms_320x240": (150, "<="),
    "recognition_accuracy": (0.995, ">="), "false_objects": (0, "<="),
    "position_err_mm_median": (1.0, "<="), "position_err_mm_p95": (3.0, "<="),
    "angle_err_deg_median": (1.0, "<="), "angle_err_deg_p95": (3.0, "<="),
    "id_swaps": (0, "<="), "frame_ms_320x240_1obj_median": (1.0, "<="),
    "frame_ms_320x240_5obj_median": (1.0, "<="),  # issue 15 point 4 (was 1.5)
    "frame_ms_320x240_5obj_p95": (1.5, "<="),
    "frame_ms_640x480_5obj_median": (3.0, "<="),
    "fingertip_err_cm_median": (1.0, "<="), "fingertip_err_cm_p95": (2.5, "<="),
    "direction_err_deg_median": (2.0, "<="), "direction_err_deg_p95": (5.0, "<="),
    # frame_pair_ms_median: issue 15 point 4's margin (was 1.0)
    "cursor_err_cm_median": (2.0, "<="), "frame_pair_ms_median": (0.5, "<="),
    "cone_mean_pct": (0.6, "<="), "cone_rms_pct": (0.9, "<="), "cone_max_pct": (3.5, "<="),
    "pyramid_mean_pct": (0.6, "<="), "pyramid_rms_pct": (0.9, "<="),
    "pyramid_max_pct": (3.5, "<="), "cylinder_side_mean_pct": (3.0, "<"),
    "cylinder_side_max_pct": (20.0, "<"), "hull_ms_cone_median": (30.0, "<="),
    "hull_ms_pyramid_median": (30.0, "<="),
    "frame_to_datagram_ms_median": (2.0, "<="), "frame_to_datagram_ms_p95": (5.0, "<="),
    "rss_growth_mb": (5.0, "<="), "latency_drift": (1.1, "<="),
    "faults_survived_ratio": (1.0, ">="), "frames_lost_beyond_faults": (0, "<="),
    "tuio_to_ws_ms_median": (2.0, "<="), "tuio_to_ws_ms_p95": (5.0, "<="),

    # issue 15 / 16: peers, organic objects
    "hull_ms_organic_max": (30.0, "<="), "hull_ms_24_lights": (60.0, "<="),
    "organic_floor_ratio_max_320x240": (1.15, "<="),
    "organic_floor_ratio_max_640x480": (1.08, "<="),
    "organic_missed_volume_pct_max": (0.1, "<="), "hull_speedup_vs_carve_1mm": (100.0, ">="),
    "button_to_mesh_frames": (16.0, "<="), "live_fps": (30.0, ">="),
    # issue 13: the designer
    "ray_scaling_2v1": (1.7, ">="), "ray_overhead_frac": (0.05, "<="),
    "floor_ratio_best7_reference": (0.75, "<="), "rendered_ratio_best7_reference": (0.8, "<="),
}
#: Targets that are a comparison with a peer in the same run: figure -> (peer, "<" or ">").
PEER_TARGETS = {"hu_recognition_accuracy": ("recognition_accuracy", "<"),
                "carve_1mm_cone_mean_pct": ("cone_mean_pct", ">"),
                "pythonosc_bundle_us": ("pwb_bundle_us", ">")}
ORDER = ["twin", "objects", "pointing", "reconstruction", "latency", "view", "faults", "design"]
#: issue 16: every arm bend, hand shape and the two-user set (prefixed keys of pointing.json)
ARM_SETS = ("bent_", "flat_", "fist_", "two_arm_")
ARM_SET_TARGETS = {
    "direction_err_deg_median": (2.0, "<="), "direction_err_deg_p95": (5.0, "<="),
    "fingertip_err_cm_median": (1.5, "<="), "cursor_err_cm_median": (3.0, "<="),
    "valid_fraction": (0.95, ">="), "id_swaps": (0, "<="), "ambiguous_fraction": (0, "<="),
}


def verdict(key: str, value: float, figures: dict) -> str:
    if key in PEER_TARGETS and PEER_TARGETS[key][0] in figures:
        peer, op = PEER_TARGETS[key]
        ok = value < figures[peer] if op == "<" else value > figures[peer]
        word = "below" if op == "<" else "above"
        return (f"peer {word} pwb's `{peer}` = {figures[peer]:.4g}: "
                + ("met" if ok else "**not met**"))
    if key == "cone_mean_pct_640x480" and "cone_floor_mean_pct_640x480" in figures:
        lim = 1.5 * figures["cone_floor_mean_pct_640x480"]
        return f"≤ 1.5 × floor = {lim:.3g}: " + ("met" if value <= lim else "**not met**")
    if key == "pipeline_latency_delta_ms":
        return "abs ≤ 0.2: " + ("met" if abs(value) <= 0.2 else "**not met**")
    if key == "ws_to_page_ms_median" and "animation_frame_ms" in figures:
        lim = figures["animation_frame_ms"]
        return f"≤ one animation frame ({lim:.3g}): " + ("met" if value <= lim else "**not met**")
    targets = TARGETS
    for prefix in ARM_SETS:
        if key.startswith(prefix):
            key, targets = key[len(prefix):], ARM_SET_TARGETS
            break
    if key not in targets:
        return ""
    t, op = targets[key]
    ok = {"<=": value <= t, "<": value < t, ">=": value >= t}[op]
    return f"{op.replace('<=', '≤').replace('>=', '≥')} {t:g}: " + ("met" if ok else "**not met**")


def main() -> None:
    print("| benchmark | figure | value | ÷ ref_ms | target |")
    print("|---|---|---|---|---|")
    for name in ORDER:
        path = ROOT / "benchmarks" / "results" / f"{name}.json"
        if not path.is_file():
            continue
        figures = json.loads(path.read_text())["figures"]
        quick_path = ROOT / "benchmarks" / "results" / "quick" / f"{name}.json"
        quick = json.loads(quick_path.read_text())["figures"] if quick_path.is_file() else {}
        # figures the full run does not have yet come from the latest --quick run, marked
        rows = [(k, v, figures, "") for k, v in figures.items()]
        rows += [(k, v, quick, " (quick)") for k, v in quick.items() if k not in figures]
        for k, v, src, mark in rows:
            if k.endswith("_per_ref") or (k.startswith(ARM_SETS) and not verdict(k, v, src)):
                continue  # per-ref figures: their column; untargeted arm-set figures: the JSON
            rel = src.get(f"{k}_per_ref")
            rel_s = "" if rel is None else f"{rel:.4g}"
            print(f"| {name} | `{k}`{mark} | {v:.4g} | {rel_s} | {verdict(k, v, src)} |")
    print("\nref_ms: the reference workload timed in the same run (OpenCV blur + threshold + "
          "contours on a fixed 320x240 frame, one manifold3d boolean; see "
          "benchmarks/_common.py); ÷ ref_ms is the timing over it, comparable across "
          "machines.")


if __name__ == "__main__":
    main()
