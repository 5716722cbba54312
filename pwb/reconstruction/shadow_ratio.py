"""Shadow ratio: a shadow frame divided by its light's lit level (1 lit, 0 full shadow).

Stage: reconstruction, after capture, before the shadow borders are traced
(:mod:`pwb.reconstruction.shadow_trace`). A shadow frame is divided by the lit level of its
light: a background image captured on the empty desk, or, without one, a smooth model
(:func:`lit_level`) fitted robustly to the frame's lit pixels, so that one level (half the
lit level) marks every shadow border on the desk.

Conventions (``pwb.types``): images ``[row, col]``, pixels ``(u, v)`` with pixel centres at
integers.
"""

from __future__ import annotations

import functools

import numpy as np

from pwb.config import RECONSTRUCTION, Reconstruction
from pwb.reconstruction.shadow_trace import ShadowBox, shadow_box


@functools.lru_cache(maxsize=8)
def _lit_design(H: int, W: int, b: int, degree: int) -> np.ndarray:
    """Design matrix of the lit-level fit at the block centres, (blocks, terms), read-only."""
    hb, wb = H // b, W // b
    vc, uc = np.mgrid[0:hb, 0:wb]
    uu = ((uc.ravel() + 0.5) * b - 0.5) / (W - 1) * 2 - 1
    vv = ((vc.ravel() + 0.5) * b - 0.5) / (H - 1) * 2 - 1
    A = np.ascontiguousarray(_poly_terms(uu, vv, degree))
    A.flags.writeable = False
    return A


@functools.lru_cache(maxsize=8)
def _lit_design_t(H: int, W: int, b: int, degree: int) -> np.ndarray:
    """:func:`_lit_design` transposed, (terms, blocks), C-contiguous and read-only."""
    At = np.ascontiguousarray(_lit_design(H, W, b, degree).T)
    At.flags.writeable = False
    return At


@functools.lru_cache(maxsize=8)
def _lit_gram(H: int, W: int, b: int, degree: int) -> np.ndarray:
    """``A^T A`` (+ the fit's tiny ridge) over every block: the normal matrix before
    rejection, from which the rejected blocks' share is subtracted."""
    A = _lit_design(H, W, b, degree)
    G = A.T @ A + 1e-9 * np.eye(A.shape[1])
    G.flags.writeable = False
    return G


def _percentile_linear(x: np.ndarray, q: float) -> float:
    """``np.percentile(x, q)`` (linear interpolation) of a 1-D array by partial sort."""
    pos = q / 100.0 * (len(x) - 1)
    lo = int(np.floor(pos))
    hi = min(lo + 1, len(x) - 1)
    part = np.partition(x, [lo, hi])
    return float(part[lo] + (part[hi] - part[lo]) * (pos - lo))


@functools.lru_cache(maxsize=8)
def _lit_basis(H: int, W: int, degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-row and per-column powers ``(V (H, d+1), U^T (d+1, W))``, float32, of the fit."""
    U = (np.linspace(-1, 1, W)[:, None] ** np.arange(degree + 1)[None]).astype(np.float32)
    V = (np.linspace(-1, 1, H)[:, None] ** np.arange(degree + 1)[None]).astype(np.float32)
    Ut = np.ascontiguousarray(U.T)
    for a in (Ut, V):
        a.flags.writeable = False
    return V, Ut


def _poly_terms(u: np.ndarray, v: np.ndarray, degree: int) -> np.ndarray:
    """(N, T) monomials u^i v^j, i + j <= degree, of coordinates scaled to [-1, 1]."""
    return np.stack([u ** i * v ** j for i in range(degree + 1) for j in range(degree + 1 - i)],
                    axis=1)


def _lit_coef(img: np.ndarray, cfg: Reconstruction) -> np.ndarray | None:
    """The robust fit of :func:`lit_level`: its polynomial's coefficients (in
    :func:`_poly_terms`' order), None where too few blocks are lit. The block means by
    OpenCV, the fit compiled (:func:`pwb.reconstruction.kernels.lit_fit`; the reference is
    :func:`_lit_coef_ref`)."""
    import cv2

    from pwb.reconstruction.kernels import lit_fit

    H, W = img.shape
    b = int(cfg.lit_fit_block_px)
    hb, wb = H // b, W // b
    blocks = cv2.resize(img[: hb * b, : wb * b], (wb, hb), interpolation=cv2.INTER_AREA)
    flat = blocks.ravel().astype(np.float64)
    coef, ok = lit_fit(flat, hb, wb, _lit_design_t(H, W, b, cfg.lit_fit_degree),
                       _lit_gram(H, W, b, cfg.lit_fit_degree), _percentile_linear(flat, 90),
                       float(cfg.lit_fit_reject), 4)
    return coef if ok else None


def _lit_coef_ref(img: np.ndarray, cfg: Reconstruction) -> np.ndarray | None:
    """Reference of :func:`_lit_coef` (numpy and OpenCV)."""
    import cv2

    H, W = img.shape
    b = int(cfg.lit_fit_block_px)
    hb, wb = H // b, W // b
    blocks = cv2.resize(img[: hb * b, : wb * b], (wb, hb), interpolation=cv2.INTER_AREA)
    flat = blocks.ravel().astype(np.float64)
    A = _lit_design(H, W, b, cfg.lit_fit_degree)
    G_all = _lit_gram(H, W, b, cfg.lit_fit_degree)
    rhs_all = A.T @ flat
    keep = flat > 0.5 * _percentile_linear(flat, 90)
    coef = None
    kernel = np.ones((3, 3), np.uint8)
    for _ in range(4):
        n_keep = int(np.count_nonzero(keep))
        if n_keep < A.shape[1] * 2:
            break
        # normal equations of a 15-term fit: microseconds, where LAPACK's lstsq can stall
        # for milliseconds on thread start-up beside the renderer's worker threads. Shadows
        # cover a minority of the blocks: subtracting theirs from the full sums is cheaper
        # than summing the kept ones.
        if 2 * n_keep >= len(keep):
            rej = ~keep
            Ar = A[rej]
            G = G_all - Ar.T @ Ar
            rhs = rhs_all - Ar.T @ flat[rej]
        else:
            Ak = A[keep]
            G = Ak.T @ Ak + 1e-9 * np.eye(A.shape[1])
            rhs = Ak.T @ flat[keep]
        coef = np.linalg.solve(G, rhs)
        fit = A @ coef
        dark = (flat <= cfg.lit_fit_reject * fit).reshape(hb, wb).astype(np.uint8)
        new_keep = ~cv2.dilate(dark, kernel).astype(bool).ravel()
        if np.array_equal(new_keep, keep):
            break
        keep = new_keep
    return coef


def _row_terms(coef: np.ndarray, H: int, W: int, degree: int
               ) -> tuple[np.ndarray, np.ndarray]:
    """The fit's separable form: ``sum_ij c_ij u^i v^j = (V C) U^T``; returns ``(V C)``
    (H, d+1) and ``U^T`` (d+1, W), float32."""
    C = np.zeros((degree + 1, degree + 1))
    t = 0
    for i in range(degree + 1):
        for j in range(degree + 1 - i):
            C[j, i] = coef[t]
            t += 1
    V, Ut = _lit_basis(H, W, degree)
    return V @ C.astype(np.float32), Ut


def lit_level(image: np.ndarray, *, cfg: Reconstruction = RECONSTRUCTION) -> np.ndarray:
    """Estimate the lit level of a shadow frame robustly, without a background image.

    The unshadowed desk under one point light is smooth (inverse-square fall-off, cosine,
    vignetting), so a low-order polynomial in ``(u, v)`` fitted to block means, with blocks
    darker than ``cfg.lit_fit_reject`` times the fit (and their neighbours, which may be
    partly shadowed) excluded and the fit repeated, follows it while ignoring shadows. The
    fit is evaluated at every pixel in its separable form (``V C U^T``, float32).

    Parameters
    ----------
    image : (H, W) float
        Shadow frame, 0..1.

    Returns
    -------
    lit : (H, W) float32
        The modelled lit level at every pixel (> 0).
    """
    img = np.asarray(image, np.float32)
    H, W = img.shape
    coef = _lit_coef(img, cfg)
    if coef is None:
        return np.full((H, W), max(float(np.percentile(img, 95)), 1e-6), np.float32)
    # separable evaluation at every pixel: sum_ij c_ij u^i v^j = V C U^T
    VC, Ut = _row_terms(coef, H, W, cfg.lit_fit_degree)
    lit = VC @ Ut  # float32 throughout: a third of the time
    return np.maximum(lit, 1e-6, out=lit)


def normalise_shadow(image: np.ndarray, background: np.ndarray | None = None, *,
                     cfg: Reconstruction = RECONSTRUCTION) -> np.ndarray:
    """Shadow frame divided by the lit level: 1 on the lit desk, 0 in full shadow.

    Parameters
    ----------
    image : (H, W) float
    background : (H, W) float, optional
        The empty desk under the same light (calibration). Without it the lit level comes
        from :func:`lit_level`.

    Returns
    -------
    ratio : (H, W) float32, clipped to [0, 1.5]
    """
    return normalise_boxed(image, background, cfg=cfg)[0]


def normalise_boxed(image: np.ndarray, background: np.ndarray | None = None, *,
                    cfg: Reconstruction = RECONSTRUCTION) -> tuple[np.ndarray, ShadowBox]:
    """:func:`normalise_shadow` and the box of its shadow
    (:func:`pwb.reconstruction.shadow_trace.shadow_box` at ``cfg.shadow_level``).

    Without a background the lit level's polynomial is evaluated, divided into the frame,
    clipped and the box found in one compiled pass
    (:func:`pwb.reconstruction.kernels.normalise_into`; the same figures as
    :func:`lit_level`'s to float32 rounding); the lit level is never stored.

    Returns
    -------
    ratio : (H, W) float32, clipped to [0, 1.5]
    box : ShadowBox
    """
    img = np.asarray(image, np.float32)
    if background is None:
        H, W = img.shape
        coef = _lit_coef(img, cfg)
        if coef is not None:
            from pwb.reconstruction.kernels import normalise_into

            VC, Ut = _row_terms(coef, H, W, cfg.lit_fit_degree)
            out = np.empty((H, W), np.float32)
            ext = normalise_into(np.ascontiguousarray(img), VC, Ut,
                                 max(float(cfg.min_lit_level), 1e-6),
                                 float(cfg.shadow_level), out)
            return out, ShadowBox.from_extent(*ext, (H, W))
    return _normalise_boxed_ref(img, background, cfg=cfg)


def _normalise_boxed_ref(image: np.ndarray, background: np.ndarray | None = None, *,
                         cfg: Reconstruction = RECONSTRUCTION
                         ) -> tuple[np.ndarray, ShadowBox]:
    """:func:`normalise_boxed` in numpy (:func:`lit_level` at every pixel, then
    :func:`~pwb.reconstruction.shadow_trace.shadow_box`): its path with a background or
    where the fit fails, and the reference of its compiled pass."""
    img = np.asarray(image, np.float32)
    if background is None:
        den = lit_level(img, cfg=cfg)  # ours: reused in place
        np.maximum(den, cfg.min_lit_level, out=den)
    else:
        den = np.maximum(np.asarray(background, np.float32), cfg.min_lit_level)
    np.divide(img, den, out=den)
    ratio = np.clip(den, 0.0, 1.5, out=den)
    return ratio, shadow_box(ratio, cfg.shadow_level)
