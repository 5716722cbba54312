"""Printed calibration targets for the twin: chessboards and a plain white card.

A target is a thin rigid board, textured on both faces (as a print on a transparency
would be), posed freely in 3D. Target frame: origin at the board centre, x along its
width, y along its height, z its normal; the board spans ``[-w/2, w/2] x [-h/2, h/2]``.

- ``chessboard``: ``squares = [cols, rows]`` squares of side ``square`` metres, plus a white
  margin of one square; inner corners at ``((i - cols/2) s, (j - rows/2) s)`` for
  ``i = 1..cols-1, j = 1..rows-1``, listed row by row (``j`` outer). The corner set is
  symmetric, so it does not depend on which way the texture is mapped.
- ``white``: a uniform card of the highest reflectance any object has, the paper's "bright
  white object passed over the desk" that records the white image.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pwb.errors import ConfigError

#: Reflectance of printed black and white (IR), and of the white card.
BLACK, WHITE = 0.04, 0.85
WHITE_CARD = 0.9
TEXELS_PER_SQUARE = 32


@dataclass(frozen=True)
class TargetSpec:
    """One target: its kind, size and pattern.

    Attributes
    ----------
    pattern : str
        ``"chessboard"`` or ``"white"``.
    squares : (cols, rows)
        Chessboard squares (ignored for white).
    square : float
        Square side (m); for ``white`` the card's width and height are ``size``.
    size : (width, height)
        Board size in metres.
    """

    pattern: str
    squares: tuple[int, int]
    square: float
    size: tuple[float, float]

    @classmethod
    def from_dict(cls, d: dict, path, where: str) -> TargetSpec:
        pattern = d.get("pattern", "chessboard")
        if pattern == "chessboard":
            sq = d.get("squares", [9, 6])
            s = d.get("square", 0.04)
            if not (isinstance(sq, list) and len(sq) == 2 and all(isinstance(v, int) and v >= 3
                                                                  for v in sq)):
                raise ConfigError(path, f"{where}.squares",
                                  f"must be [cols, rows] >= 3, got {sq!r}",
                                  "write squares = [9, 6]")
            if not isinstance(s, int | float) or s <= 0:
                raise ConfigError(path, f"{where}.square", f"must be a positive side in metres, "
                                  f"got {s!r}", "write square = 0.04")
            return cls("chessboard", (sq[0], sq[1]), float(s),
                       ((sq[0] + 2) * float(s), (sq[1] + 2) * float(s)))
        if pattern == "white":
            size = d.get("size", [0.30, 0.30])
            if not (isinstance(size, list) and len(size) == 2 and min(size) > 0):
                raise ConfigError(path, f"{where}.size", f"must be [width, height] m, got {size!r}",
                                  "write size = [0.3, 0.3]")
            return cls("white", (0, 0), 0.0, (float(size[0]), float(size[1])))
        raise ConfigError(path, f"{where}.pattern", f"unknown pattern {pattern!r}",
                          "use pattern = \"chessboard\" or \"white\"")

    def texture(self) -> np.ndarray:
        """(rows_px, cols_px) float32 reflectance image of the printed face."""
        if self.pattern == "white":
            return np.full((4, 4), WHITE_CARD, np.float32)
        cols, rows = self.squares
        n = TEXELS_PER_SQUARE
        jj, ii = np.mgrid[0 : rows + 2, 0 : cols + 2]
        board = np.where((ii + jj) % 2 == 0, BLACK, WHITE).astype(np.float32)
        board[0, :] = board[-1, :] = board[:, 0] = board[:, -1] = WHITE  # margin
        return np.kron(board, np.ones((n, n), np.float32))

    def corners_target(self) -> np.ndarray:
        """(N, 3) inner chessboard corners in the target frame (metres), row by row."""
        if self.pattern != "chessboard":
            return np.zeros((0, 3))
        cols, rows = self.squares
        s = self.square
        i, j = np.meshgrid(np.arange(1, cols), np.arange(1, rows))
        x = (i.ravel() - cols / 2) * s
        y = (j.ravel() - rows / 2) * s
        return np.stack([x, y, np.zeros_like(x)], axis=1)


def rotation_ypr(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """(3, 3) ``Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (radians)."""
    cy, sy, cp, sp, cr, sr = (np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch),
                              np.cos(roll), np.sin(roll))
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1.0]])
    Ry = np.array([[cp, 0, sp], [0, 1.0, 0], [-sp, 0, cp]])
    Rx = np.array([[1.0, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return Rz @ Ry @ Rx
