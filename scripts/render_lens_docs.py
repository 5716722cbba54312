"""Render docs/hardware/lens_corners.png: the corners OpenCV's sample calibration drags.

    python scripts/render_lens_docs.py [--out docs/hardware]

On OpenCV's own photographs (Debian's opencv-doc, ``examples/data/left02.jpg`` and
``left13.jpg``): red, the corners of OpenCV's ``samples/cpp/calibration.cpp`` procedure
(``cornerSubPix`` half-width 11, its 23 x 23 px window drawn around the worst corner);
green, pwb's (:func:`pwb.calibration.corners.find_chessboard`). Shown enlarged 3x, the
pixels kept square (nearest neighbour).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
DATA = Path("/usr/share/doc/opencv-doc/examples/data")
INNER = (9, 6)
SCALE = 3
RED, GREEN = (40, 40, 230), (40, 200, 40)


def _opencv_corners(grey: np.ndarray) -> np.ndarray:
    ok, c = cv2.findChessboardCorners(grey, INNER, flags=cv2.CALIB_CB_ADAPTIVE_THRESH
                                      | cv2.CALIB_CB_FAST_CHECK | cv2.CALIB_CB_NORMALIZE_IMAGE)
    if not ok:
        raise SystemExit("OpenCV's finder did not find the board")
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 0.1)
    return cv2.cornerSubPix(grey, c, (11, 11), (-1, -1), crit).reshape(-1, 2)


def _panel(name: str) -> np.ndarray:
    from pwb.calibration.corners import find_chessboard

    grey = cv2.imread(str(DATA / name), cv2.IMREAD_GRAYSCALE)
    theirs, mine = _opencv_corners(grey), find_chessboard(grey, INNER)
    d = np.linalg.norm(theirs - mine, axis=1)
    off = np.where(d > 0.5)[0]
    lo = np.floor(mine[off].min(axis=0) - 28).astype(int).clip(0)
    hi = np.ceil(mine[off].max(axis=0) + 28).astype(int)
    crop = cv2.cvtColor(grey[lo[1]:hi[1], lo[0]:hi[0]], cv2.COLOR_GRAY2BGR)
    big = cv2.resize(crop, None, fx=SCALE, fy=SCALE, interpolation=cv2.INTER_NEAREST)

    def px(p):
        return tuple(int(round((v - o + 0.5) * SCALE)) for v, o in zip(p, lo, strict=True))

    worst = off[np.argmax(d[off])]
    a, b = px(theirs[worst] - 11.5), px(theirs[worst] + 11.5)
    cv2.rectangle(big, a, b, RED, 1)
    for c in mine:
        cv2.circle(big, px(c), 5, GREEN, 2)
    for c in theirs:
        cv2.circle(big, px(c), 5, RED, 2)
    title = np.full((26, big.shape[1], 3), 255, np.uint8)
    cv2.putText(title, f"{name}: {len(off)} corners differ by up to {d.max():.1f} px", (6, 18),
                cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    return np.vstack([title, big])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "hardware")
    args = ap.parse_args()
    if not (DATA / "left02.jpg").is_file():
        raise SystemExit(f"{DATA} is missing: install opencv-doc (scripts/setup.sh does)")
    panels = [_panel(n) for n in ("left02.jpg", "left13.jpg")]
    w = max(p.shape[1] for p in panels)
    rows = [cv2.copyMakeBorder(p, 0, 6, 0, w - p.shape[1], cv2.BORDER_CONSTANT,
                               value=(255, 255, 255)) for p in panels]
    key = np.full((30, w, 3), 255, np.uint8)
    cv2.putText(key, "red: OpenCV's sample (23x23 px window, drawn at the worst corner)",
                (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, RED, 1, cv2.LINE_AA)
    cv2.putText(key, "green: pwb", (w - 110, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, GREEN, 1,
                cv2.LINE_AA)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "lens_corners.png"
    if not cv2.imwrite(str(path), np.vstack([*rows, key]), [cv2.IMWRITE_PNG_COMPRESSION, 9]):
        raise SystemExit(f"could not write {path}")
    print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
