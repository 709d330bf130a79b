"""The stretched-exponential colour curve and its globally optimal least-squares fit.

A compact alternative to the paper's clamped quadratic (Shimizu, Meyer &
Wingard, *Interactive Goniochromatic Color Design*, eq. 3), with the fall-off of
a Kohlrausch (stretched) exponential and one sharpness shared by L*, a*, b*::

    y_k(θ) = flop_k + (face_k - flop_k) · exp(s(15°) - s(θ)),   s(θ) = (θ / τ)^p

i.e. ``flop + D exp(-(θ/τ)^p)`` with the face handle defined as the value at
:data:`FACE_ANGLE_DEG` (15°, the first standard angle of a 45° instrument) rather
than extrapolated to 0°. ``τ`` (travel, degrees) and ``p`` (sharpness) are shared
by the three channels; face and flop are per channel. Outside the measured range
``[lo, hi]`` the curve is held at its end values (θ is clipped to the range), so
nothing runs away towards 0° or 180°.

Admissible set: ``τ`` in [:data:`TAU_MIN_DEG`, :data:`TAU_MAX_DEG`] and ``p`` in
[:data:`P_MIN`, :data:`P_MAX`].

Global fit (:func:`fit`)
------------------------
For fixed (p, τ) the model is linear in (flop_k, D_k), so the weighted least
squares is closed form and the residual sum of squares is RSS = Syy - F with the
*profile*

    F(p, τ) = Σ_k <φ_c, y_k>² / <φ_c, φ_c>,   φ_i = exp(-(a_i)),
    a_i = exp(p (ln θ_ref - ln τ)) · expm1(p ln(θ_i / θ_ref))

(φ normalised to 1 at the first angle θ_ref; centring and inner products use the
reading weights). Maximising F over the box (p, ln τ):

1. F on the centres of a 16 x 16 grid of cells; local refinement (Newton steps
   on a finite-difference stencil, with a shrinking trust region) from the best.
2. Branch and bound certifies it. ln a_i = -p ln τ + ln(θ_i^p - θ_ref^p) has
   d/d(ln τ) = -p and d/dp = h'(p) - ln τ with h'(p) = ln θ_ref + ln r/(1 - r^-p)
   falling in p (r = θ_i/θ_ref), so both derivatives have exact bounds over a
   cell and, by the mean value theorem, so has ln a_i -- hence φ_i, which falls
   with a_i: φ_i lies in an interval around φ_i(centre). F is the Rayleigh quotient
   e'Me of e = φ_c/|φ_c| with M = Σ_k y_k y_k'; any e' of the cell makes an
   angle with e whose sine is s <= min(1, |Δ_c|/|φ_c(centre)|), Δ_c the
   centred change of φ (bounded over the box of the δ_i), so
   F <= F(centre) + 2 s |Me - F e| + s² (λ_max(M) - F(centre)) (and F <= λ_max(M)).
   |Me - F e| is small where the fit is good, which keeps the bound tight.
   Cells whose bound is below the best F found plus a tolerance
   (:data:`CERTIFY_RTOL` · Syy) are discarded, others split in four, level by
   level; a cell centre that beats the best restarts the refinement there.
   Cells within :data:`BASIN_RADIUS` (box units) of the refined optimum are its
   own basin, left to the refinement.
   Status ``"ok"``: nothing outside that basin can beat the result by more than
   the tolerance. ``"uncertain"``: the level or cell budget ran out first;
   ``gap`` bounds how much better the global optimum could be (RSS units).

Status values: ``ok``, ``at_bound`` (the optimum is on the edge of the admissible
box; still certified), ``flat`` (every channel constant: any τ, p fits; p = 1 and
τ = 30° reported), ``uncertain``. Float64 throughout; batched over samples.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from jaxtyping import ArrayLike, Float

from gonio_fit._arrays import frozen

__all__ = [
    "FACE_ANGLE_DEG",
    "P_MAX",
    "P_MIN",
    "STATUS_VALUES",
    "TAU_MAX_DEG",
    "TAU_MIN_DEG",
    "StretchedFit",
    "evaluate",
    "fit",
]

FACE_ANGLE_DEG = 15.0
TAU_MIN_DEG = 5.0
TAU_MAX_DEG = 2000.0
P_MIN = 0.2
P_MAX = 5.0
STATUS_VALUES = ("ok", "at_bound", "flat", "uncertain")

#: Certified accuracy of the fit: RSS within this fraction of Syy of the global optimum.
CERTIFY_RTOL = 1e-9
#: ... and within this fraction of the fit's own RSS (no other basin is better by more).
CERTIFY_RTOL_RSS = 1e-4
#: Radius (in units of the normalised (p, ln τ) box) of the refined optimum's own basin.
BASIN_RADIUS = 0.05
_GRID = 16
_MAX_LEVELS = 14
_STATS: list | None = None  # cells per level, when a list (for exploring)
_MAX_CELLS = 20_000  # per sample and level
_U_MIN, _U_MAX = math.log(TAU_MIN_DEG), math.log(TAU_MAX_DEG)


def evaluate(theta_deg, face, flop, tau_deg, sharpness, lo_deg, hi_deg, xp=np):
    """y(θ) elementwise with broadcasting; θ clipped to [lo, hi] (ends held) after
    mirroring negative angles. ``xp`` is numpy or jax.numpy."""
    theta = xp.clip(xp.abs(theta_deg), lo_deg, hi_deg)
    s = (theta / tau_deg) ** sharpness
    s15 = (FACE_ANGLE_DEG / tau_deg) ** sharpness
    return flop + (face - flop) * xp.exp(s15 - s)


@dataclasses.dataclass(frozen=True)
class StretchedFit:
    """Fitted curves; ``face``/``flop`` (..., 3), the rest (...)."""

    face: np.ndarray
    flop: np.ndarray
    tau_deg: np.ndarray
    sharpness: np.ndarray
    lo_deg: np.ndarray
    hi_deg: np.ndarray
    rss: np.ndarray
    gap: np.ndarray
    status: np.ndarray

    @property
    def shape(self) -> tuple[int, ...]:
        return self.tau_deg.shape

    def __getitem__(self, index) -> StretchedFit:
        return StretchedFit(**{f.name: frozen(np.asarray(getattr(self, f.name))[index])
                               for f in dataclasses.fields(self)})

    def __call__(self, angles_deg: ArrayLike) -> Float[np.ndarray, "... m 3"]:
        """L*, a*, b* at ``angles_deg`` (m,): shape (..., m, 3)."""
        t = np.asarray(angles_deg, np.float64)[..., :, None]
        ex = lambda a: np.asarray(a)[..., None, None]  # noqa: E731
        return evaluate(t, self.face[..., None, :], self.flop[..., None, :], ex(self.tau_deg),
                        ex(self.sharpness), ex(self.lo_deg), ex(self.hi_deg))

    def to_json(self) -> dict:
        """One curve (batch shape ()) as JSON data."""
        if self.shape:
            raise ValueError("to_json() is for one curve; index the batch first")
        return {"model": "sexp", "face": self.face.tolist(), "flop": self.flop.tolist(),
                "tau_deg": float(self.tau_deg), "sharpness": float(self.sharpness),
                "range_deg": [float(self.lo_deg), float(self.hi_deg)],
                "rss": float(self.rss), "status": str(self.status)}


class _Data:
    """Per-sample data in the profile's terms (batch axis first)."""

    def __init__(self, theta, y, w):
        self.w = w  # (B, n)
        self.W = w.sum(axis=1)  # (B,)
        pos = w > 0
        self.lo = np.where(pos, theta, np.inf).min(axis=1)
        self.hi = np.where(pos, theta, -np.inf).max(axis=1)
        self.l_ref = np.log(self.lo)
        th = np.where(pos, theta, self.lo[:, None])
        self.logr = np.log(th / self.lo[:, None])  # >= 0
        self.ybar = np.einsum("bn,bnk->bk", w, y) / self.W[:, None]
        self.yc = y - self.ybar[:, None, :]  # (B, n, 3)
        self.ynorm = np.sqrt(np.einsum("bn,bnk->bk", w, self.yc**2))  # (B, 3)
        self.syy = np.sum(self.ynorm**2, axis=1)
        self.gram = np.einsum("bn,bnk,bnl->bkl", w, self.yc, self.yc)  # (B, 3, 3)
        self.lam = np.linalg.eigvalsh(self.gram)[:, -1] * (1 + 1e-12)  # largest F possible

    def take(self, idx):
        d = object.__new__(_Data)
        for k, v in vars(self).items():
            d.__dict__[k] = v[idx]
        return d


def _to_params(x):
    """Normalised box coordinates (..., 2) -> (p, u = ln τ)."""
    return P_MIN + x[..., 0] * (P_MAX - P_MIN), _U_MIN + x[..., 1] * (_U_MAX - _U_MIN)


def _phi(d: _Data, p, u):
    """φ (B, K, n) at parameters p, u (B, K)."""
    scale = np.exp(p * (d.l_ref[:, None] - u))  # (B, K)
    a = scale[..., None] * np.expm1(p[..., None] * d.logr[:, None, :])
    return np.exp(-a)


def _profile(d: _Data, phi):
    """F (B, K), centred φ (B, K, n), |φ_c| (B, K), <φ_c, y_k> (B, K, 3)."""
    w = d.w[:, None, :]
    phic = phi - (np.sum(w * phi, axis=-1) / d.W[:, None])[..., None]
    norm = np.sqrt(np.sum(w * phic**2, axis=-1))
    q = np.einsum("bkn,bnc->bkc", w * phic, d.yc)
    ok = norm > 1e-150
    safe = np.where(ok, norm, 1.0)
    F = np.where(ok, np.sum(q**2, axis=-1) / safe**2, 0.0)
    return F, phic, norm, q


def _F(d: _Data, x):
    p, u = _to_params(x)
    return _profile(d, _phi(d, p, u))[0]


def _refine(d: _Data, x0, f0):
    """Local maximisation of F from x0 (B, 2): Newton on a 3x3 finite-difference
    stencil with a trust region that shrinks when no candidate improves."""
    x = x0.copy()
    f = f0.copy()
    h = np.full(x.shape[0], 0.5 / _GRID)
    offs = np.array([(i, j) for i in (-1, 0, 1) for j in (-1, 0, 1)], float)  # (9, 2)
    for _ in range(80):
        active = h > 1e-9
        if not active.any():
            break
        ia = np.flatnonzero(active)
        da, xa, ha = d.take(ia), x[ia], h[ia]
        # Stencil kept inside the box: its centre moved in by h where needed.
        c = np.clip(xa, ha[:, None], 1 - ha[:, None])
        pts = c[:, None, :] + offs[None] * ha[:, None, None]
        fs = _F(da, pts.reshape(len(ia), 9, 2))  # (A, 9)
        f00, fxm, fxp, fym, fyp = fs[:, 4], fs[:, 1], fs[:, 7], fs[:, 3], fs[:, 5]
        g = np.stack([(fxp - fxm) / (2 * ha), (fyp - fym) / (2 * ha)], axis=1)
        hxx = (fxp - 2 * f00 + fxm) / ha**2
        hyy = (fyp - 2 * f00 + fym) / ha**2
        hxy = (fs[:, 8] - fs[:, 6] - fs[:, 2] + fs[:, 0]) / (4 * ha**2)
        det = hxx * hyy - hxy**2
        concave = (hxx < 0) & (det > 0)
        safe_det = np.where(concave, det, 1.0)
        step = -np.stack([hyy * g[:, 0] - hxy * g[:, 1], hxx * g[:, 1] - hxy * g[:, 0]],
                         axis=1) / safe_det[:, None]
        step = np.where(concave[:, None], step, g * ha[:, None] / np.maximum(
            np.abs(g).max(axis=1, keepdims=True), 1e-300))
        lim = 2 * ha[:, None]
        newton = np.clip(c + np.clip(step, -lim, lim), 0.0, 1.0)
        fn = _F(da, newton[:, None, :])[:, 0]
        cand = np.concatenate([pts, newton[:, None, :]], axis=1)  # (A, 10, 2)
        fc = np.concatenate([fs, fn[:, None]], axis=1)
        best = np.argmax(fc, axis=1)
        fbest = fc[np.arange(len(ia)), best]
        better = fbest > f[ia]
        xb = cand[np.arange(len(ia)), best]
        moved = np.abs(xb - xa).max(axis=1)
        x[ia] = np.where(better[:, None], xb, xa)
        f[ia] = np.where(better, fbest, f[ia])
        h[ia] = np.where(better, np.clip(moved, 1e-10, 0.5 / _GRID), ha * 0.25)
    return x, f


def _bounds(d: _Data, cells):
    """Upper bound of F over cells (N, 4) = (x_lo, x_hi, y_lo, y_hi) of the samples in d
    (one sample per cell), and F at their centres."""
    centre = np.stack([cells[:, :2].mean(axis=1), cells[:, 2:].mean(axis=1)], axis=1)
    p, u = _to_params(centre[:, None, :])
    phi = _phi(d, p, u)[:, 0]  # (N, n)
    F, phic, norm, q = (a[:, 0] for a in _profile(d, phi[:, None, :]))
    p_lo, u_lo = _to_params(cells[:, [0, 2]])
    p_hi, u_hi = _to_params(cells[:, [1, 3]])
    # ln a_i = -p u + ln(θ_i^p - θ_ref^p): d/du = -p, d/dp = h'(p) - u with
    # h'(p) = ln θ_ref + ln r / (1 - r^-p) falling in p. Mean value theorem from the centre.
    lr = d.logr
    moving = lr > 0
    safe_lr = np.where(moving, lr, 1.0)
    hprime = lambda pp: d.l_ref[:, None] + safe_lr / -np.expm1(-pp[:, None] * safe_lr)  # noqa: E731
    dp = np.maximum(np.abs(hprime(p_hi) - u_hi[:, None]), np.abs(hprime(p_lo) - u_lo[:, None]))
    spread = dp * (0.5 * (p_hi - p_lo))[:, None] + (p_hi * 0.5 * (u_hi - u_lo))[:, None]
    pc, uc = _to_params(centre)
    log_a = (pc * (d.l_ref - uc))[:, None] + np.log(np.expm1(pc[:, None] * safe_lr))
    phi_lo = np.exp(-np.exp(log_a + spread))
    phi_hi = np.exp(-np.exp(log_a - spread))
    # The centred perturbation: |Δ - c0| over the box with c0 the mean of the midpoints.
    mid = np.where(moving, 0.5 * (phi_lo + phi_hi) - phi, 0.0)
    rad = np.where(moving, 0.5 * (phi_hi - phi_lo), 0.0)
    c0 = np.sum(d.w * mid, axis=1, keepdims=True) / d.W[:, None]
    D = np.sqrt(np.sum(d.w * (np.abs(mid - c0) + rad) ** 2, axis=1))
    # sin of the angle between φ_c and any φ'_c of the cell <= |Δ_c| / |φ_c|.
    s = np.where(norm > 0, np.minimum(1.0, D / np.where(norm > 0, norm, 1.0)), 1.0)
    v = q / np.where(norm > 0, norm, 1.0)[:, None]  # <e, y_k>
    # |Me - F e|^2 = v'Gv - F^2 with M = sum_k y_k y_k' and G the channels' Gram matrix.
    g = np.sqrt(np.maximum(np.einsum("nk,nkl,nl->n", v, d.gram, v) - F**2, 0.0))
    # On span{e, f}, f ⊥ e: F cos²β + 2 f'Me sinβ cosβ + f'Mf sin²β with sinβ <= s.
    ub = F + 2.0 * s * g + s**2 * np.maximum(d.lam - F, 0.0)
    return np.minimum(ub, d.lam), F, centre


def _split(cells):
    xm = cells[:, :2].mean(axis=1)
    ym = cells[:, 2:].mean(axis=1)
    x0, x1, y0, y1 = cells.T
    kids = [(x0, xm, y0, ym), (xm, x1, y0, ym), (x0, xm, ym, y1), (xm, x1, ym, y1)]
    return np.concatenate([np.stack(k, axis=1) for k in kids])


def _global(d: _Data):
    B = d.W.shape[0]
    edges = np.linspace(0.0, 1.0, _GRID + 1)
    gx, gy = np.meshgrid(np.arange(_GRID), np.arange(_GRID), indexing="ij")
    gx, gy = gx.ravel(), gy.ravel()
    grid = np.stack([edges[gx], edges[gx + 1], edges[gy], edges[gy + 1]], axis=1)  # (G, 4)
    centres = np.stack([grid[:, :2].mean(axis=1), grid[:, 2:].mean(axis=1)], axis=1)
    Fg = _F(d, np.broadcast_to(centres, (B, *centres.shape)))
    k = np.argmax(Fg, axis=1)
    x, f = _refine(d, centres[k], Fg[np.arange(B), k])
    rss = d.syy - f
    tol = CERTIFY_RTOL * d.syy + CERTIFY_RTOL_RSS * rss
    owner = np.repeat(np.arange(B), grid.shape[0])
    cells = np.tile(grid, (B, 1))
    dropped = np.zeros(B)
    for _level in range(_MAX_LEVELS + 1):
        if _STATS is not None:
            _STATS.append(len(cells))
        ub, Fc, centre = _bounds(d.take(owner), cells)
        better = Fc > f[owner] + tol[owner]
        if better.any():
            # A cell centre beats the best so far: refine from the best such centre.
            order = np.lexsort((-Fc[better], owner[better]))
            ob, cb, fb = owner[better][order], centre[better][order], Fc[better][order]
            first = np.concatenate([[True], ob[1:] != ob[:-1]])
            xs, fs = _refine(d.take(ob[first]), cb[first], fb[first])
            x[ob[first]], f[ob[first]] = xs, np.maximum(fs, fb[first])
        lo = np.stack([cells[:, 0], cells[:, 2]], axis=1)
        hi = np.stack([cells[:, 1], cells[:, 3]], axis=1)
        near = np.all((lo <= x[owner] + BASIN_RADIUS) & (hi >= x[owner] - BASIN_RADIUS), axis=1)
        alive = ub > f[owner] + tol[owner]
        # Cells in the refined optimum's basin are kept (not split) and re-checked at
        # every level: should the optimum move, they are split like any other.
        split = alive & ~near
        gap = dropped.copy()
        np.maximum.at(gap, owner[split], ub[split] - f[owner[split]])
        # A sample over its cell budget stops here; its gap is kept as reported.
        over = np.bincount(owner[split], minlength=B) * 4 > _MAX_CELLS
        dropped = np.where(over, gap, dropped)
        split &= ~over[owner]
        if not split.any() or _level == _MAX_LEVELS:
            break
        park = alive & near
        cells = np.concatenate([_split(cells[split]), cells[park]])
        owner = np.concatenate([np.tile(owner[split], 4), owner[park]])
    return x, f, gap


def fit(
    angles_deg: ArrayLike,
    lab: Float[ArrayLike, "... n 3"],
    *,
    weights: ArrayLike | None = None,
) -> StretchedFit:
    """Globally optimal weighted least-squares fit of the stretched exponential.

    ``angles_deg`` (n,) or broadcastable to (..., n), all > 0 where the weight is
    positive (repeated angles are replicates); ``lab`` (..., n, 3); ``weights``
    broadcastable to (..., n), >= 0 (0 ignores a reading, e.g. padding). Each curve
    needs at least three distinct angles with positive weight.
    """
    y = np.asarray(lab, dtype=np.float64)
    if y.ndim < 2 or y.shape[-1] != 3:
        raise ValueError(f"lab must have shape (..., n, 3), got {y.shape}")
    lead, n = y.shape[:-2], y.shape[-2]
    theta = np.broadcast_to(np.asarray(angles_deg, np.float64), (*lead, n)).reshape(-1, n)
    w = np.ones((*lead, n)) if weights is None else np.asarray(weights, np.float64)
    w = np.broadcast_to(w, (*lead, n)).reshape(-1, n)
    y = y.reshape(-1, n, 3)
    if not (np.isfinite(theta).all() and np.isfinite(y).all() and np.isfinite(w).all()):
        raise ValueError("angles, lab and weights must be finite")
    if np.any(w < 0):
        raise ValueError("weights must be >= 0")
    if np.any((w > 0) & (theta <= 0)):
        raise ValueError("the stretched exponential needs aspecular angles > 0")
    srt = np.sort(np.where(w > 0, theta, np.nan), axis=1)
    distinct = np.sum(np.isfinite(srt[:, :1]), axis=1) + np.sum(
        np.isfinite(srt[:, 1:]) & (np.diff(srt, axis=1) > 0), axis=1)
    if np.any(distinct < 3):
        raise ValueError("each curve needs at least 3 distinct angles with positive weight")
    d = _Data(theta, y, w)
    B = theta.shape[0]
    flat = d.syy <= 1e-24 * (1.0 + np.sum(d.ybar**2, axis=1))
    x = np.tile([(1.0 - P_MIN) / (P_MAX - P_MIN), (math.log(30.0) - _U_MIN) / (_U_MAX - _U_MIN)],
                (B, 1))
    gap = np.zeros(B)
    fit_idx = np.flatnonzero(~flat)
    if fit_idx.size:
        xs, _, gs = _global(d.take(fit_idx))
        x[fit_idx], gap[fit_idx] = xs, gs
    p, u = _to_params(x)
    tau = np.exp(u)
    phi = _phi(d, p[:, None], u[:, None])  # (B, 1, n)
    F, phic, norm, q = _profile(d, phi)
    D = np.where(norm[:, 0, None] > 0, q[:, 0] / np.where(norm > 0, norm, 1.0)[:, 0, None] ** 2,
                 0.0)  # (B, 3)
    D = np.where(flat[:, None], 0.0, D)
    phibar = np.sum(d.w * phi[:, 0], axis=1) / d.W
    flop = d.ybar - D * phibar[:, None]
    phi15 = np.exp(-np.exp(p * (d.l_ref - u)) * np.expm1(p * np.log(FACE_ANGLE_DEG / d.lo)))
    face = flop + D * phi15[:, None]
    model = flop[:, None, :] + D[:, None, :] * phi[:, 0, :, None]
    rss = np.einsum("bn,bnk->b", w, (y - model) ** 2)
    edge = (np.min(x, axis=1) <= 1e-9) | (np.max(x, axis=1) >= 1 - 1e-9)
    status = np.where(flat, "flat", np.where(gap > 0, "uncertain",
                                             np.where(edge, "at_bound", "ok")))
    rs = lambda a, *tail: frozen(np.asarray(a).reshape(tuple(lead) + tail))  # noqa: E731
    return StretchedFit(
        face=rs(face, 3), flop=rs(flop, 3), tau_deg=rs(tau), sharpness=rs(p),
        lo_deg=rs(d.lo), hi_deg=rs(d.hi), rss=rs(rss), gap=rs(gap), status=rs(status),
    )
