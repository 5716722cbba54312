"""Print the benchmark figures of benchmarks/results/*.json as a Markdown table with targets.

Run: ``.venv/bin/python scripts/results_table.py`` (the README's "Measured" table).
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
    "frame_ms_320x240_5obj_median": (1.5, "<="), "frame_ms_320x240_5obj_p95": (1.5, "<="),
    "frame_ms_640x480_5obj_median": (3.0, "<="),
    "fingertip_err_cm_median": (1.0, "<="), "fingertip_err_cm_p95": (2.5, "<="),
    "direction_err_deg_median": (2.0, "<="), "direction_err_deg_p95": (5.0, "<="),
    "cursor_err_cm_median": (2.0, "<="), "frame_pair_ms_median": (1.0, "<="),
    "cone_mean_pct": (0.6, "<="), "cone_rms_pct": (0.9, "<="), "cone_max_pct": (3.5, "<="),
    "pyramid_mean_pct": (0.6, "<="), "pyramid_rms_pct": (0.9, "<="),
    "pyramid_max_pct": (3.5, "<="), "cylinder_side_mean_pct": (3.0, "<"),
    "cylinder_side_max_pct": (20.0, "<"), "hull_ms_cone_median": (30.0, "<="),
    "hull_ms_pyramid_median": (30.0, "<="),
    "frame_to_datagram_ms_median": (2.0, "<="), "frame_to_datagram_ms_p95": (5.0, "<="),
    "rss_growth_mb": (5.0, "<="), "latency_drift": (1.1, "<="),
    "faults_survived_ratio": (1.0, ">="), "frames_lost_beyond_faults": (0, "<="),
    "tuio_to_ws_ms_median": (2.0, "<="), "tuio_to_ws_ms_p95": (5.0, "<="),
}
ORDER = ["twin", "objects", "pointing", "reconstruction", "latency", "view", "faults"]
#: issue 16: every arm bend, hand shape and the two-user set (prefixed keys of pointing.json)
ARM_SETS = ("bent_", "flat_", "fist_", "two_arm_")
ARM_SET_TARGETS = {
    "direction_err_deg_median": (2.0, "<="), "direction_err_deg_p95": (5.0, "<="),
    "fingertip_err_cm_median": (1.5, "<="), "cursor_err_cm_median": (3.0, "<="),
    "valid_fraction": (0.95, ">="), "id_swaps": (0, "<="), "ambiguous_fraction": (0, "<="),
}


def verdict(key: str, value: float, figures: dict) -> str:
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
    print("| benchmark | figure | value | target |")
    print("|---|---|---|---|")
    for name in ORDER:
        path = ROOT / "benchmarks" / "results" / f"{name}.json"
        if not path.is_file():
            continue
        figures = json.loads(path.read_text())["figures"]
        for k, v in figures.items():
            if k.startswith(ARM_SETS) and not verdict(k, v, figures):
                continue  # the other arm sets' untargeted figures: in the JSON
            print(f"| {name} | `{k}` | {v:.4g} | {verdict(k, v, figures)} |")


if __name__ == "__main__":
    main()
