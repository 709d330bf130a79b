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
[:data:`P_MIN`, :data:`P_MAX`] = [0.2, 1]: the *stretched* regime of the
Kohlrausch function (0 < p <= 1; p > 1 is the "compressed" exponential). For
p <= 1 the fall-off is completely monotone -- convex, steepest at the face, no
inflection -- so the curve cannot put a shoulder-and-step into a gap between
readings. (Allowing p up to 5 let fits on four readings do just that -- p ≈ 4-5
with τ ≈ 35° when 25° was left out -- and made the compact option 21 % worse
than the clamped quadratic at p90 on solids, leave-one-angle-out.)

Global fit (:func:`fit`)
------------------------
For fixed (p, τ) the model is linear in (flop_k, D_k), so the weighted least
squares is closed form and the residual sum of squares is RSS = Syy - F with the
*profile*

    F(p, u) = Σ_k <φ_c, y_k>² / <φ_c, φ_c>,   φ_i = expm1(-s_i),  s_i = e^{p (ln θ_i - u)}

(u = ln τ; φ_c the weighted-centred φ, inner products weighted; F does not change
under an affine change of the basis, and expm1 keeps its digits when s is small).
Maximising F over the box (p, u), in normalised box coordinates:

1. A coarse grid of :data:`_GRID` cells; F at their centres; a local refinement
   (projected Newton with analytic derivatives and a line search) from the best.
2. Branch and bound with a second-order bound per cell (:func:`_cell_terms`): a
   Taylor model of φ over the cell, φ(c) + J ξ + ρ with the remainder ρ bounded
   from interval bounds of φ's Hessian in (p, u), turns "F <= γ on the cell" into
   a quadratic form in ξ over the cell's box, whose maximum is exact (corners,
   edges, interior critical point) plus a remainder term that is small where the
   fit is good. γ = best F + tolerance (:data:`CERTIFY_RTOL` · Syy +
   :data:`CERTIFY_RTOL_RSS` · RSS); cells proven below it are discarded, the others
   split in four, level by level; a cell centre that beats the best restarts the
   refinement there. The bound shrinks like the square of the cell, so cells at
   the optimum are discarded too once small enough: when no cell is left the
   result is proven within the tolerance of the global optimum over the whole box.
   Vectorised in numpy over samples and cells.
   Status ``"ok"``/``"at_bound"``: proven. ``"uncertain"``: the level or cell
   budget ran out first; ``gap`` bounds how much better the global optimum could
   be (RSS units).

Status values: ``ok``, ``at_bound`` (the optimum is on the edge of the admissible
box; still certified), ``flat`` (every channel constant: any τ, p fits; p = 1 and
τ = 30° reported), ``uncertain``. Float64 throughout; batched over samples.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np

from gonio_fit._arrays import frozen

if TYPE_CHECKING:  # jaxtyping's ArrayLike imports JAX (seconds)
    from jaxtyping import ArrayLike, Float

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
P_MAX = 1.0
STATUS_VALUES = ("ok", "at_bound", "flat", "uncertain")

#: Certified accuracy of the fit: RSS within this fraction of Syy of the global optimum.
CERTIFY_RTOL = 1e-9
#: ... and within this fraction of the fit's own RSS (no other basin is better by more).
CERTIFY_RTOL_RSS = 1e-4
_GRID = (8, 16)  # the coarse grid's cells in p and in ln τ
_MAX_LEVELS = 30
_STATS: list | None = None  # cells per level, when a list (for exploring)
_MAX_CELLS = 16384  # per sample and level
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
        self.logt = np.log(np.where(pos, theta, self.lo[:, None]))  # (B, n)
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
    """The basis φ = exp(-s) - 1, s = (θ/τ)^p, (B, K, n) at parameters p, u (B, K).
    (Any affine image of exp(-s) has the same profile; this one keeps its digits
    when s is small.)"""
    return np.expm1(-np.exp(p[..., None] * (d.logt[:, None, :] - u[..., None])))


def _centred(d: _Data, v):
    """v (B, K, n) minus its weighted mean over the readings."""
    return v - (np.sum(d.w[:, None, :] * v, axis=-1) / d.W[:, None])[..., None]


def _profile(d: _Data, phi):
    """F (B, K), |φ_c| (B, K), <φ_c, y_k> (B, K, 3)."""
    phic = _centred(d, phi)
    norm = np.sqrt(np.sum(d.w[:, None, :] * phic**2, axis=-1))
    q = (d.w[:, None, :] * phic) @ d.yc
    ok = norm > 1e-150
    safe = np.where(ok, norm, 1.0)
    F = np.where(ok, np.sum(q**2, axis=-1) / safe**2, 0.0)
    return F, norm, q


def _F(d: _Data, x):
    p, u = _to_params(x)
    return _profile(d, _phi(d, p, u))[0]


def _derivatives(d: _Data, x):
    """F (B,), its gradient (B, 2) and Hessian (B, 2, 2) in box coordinates at x (B, 2).

    With φ_p = -e^{-s} s m, φ_u = e^{-s} s p and the second derivatives of
    :func:`_cell_terms`; S = Σ_k <φ_c, y_k>², N = |φ_c|², F = S / N."""
    p, u = _to_params(x)
    m = d.logt - u[:, None]
    s = np.exp(p[:, None] * m)
    es = np.exp(-s) * s
    pp = p[:, None]
    sp, su = P_MAX - P_MIN, _U_MAX - _U_MIN
    basis = np.stack([np.expm1(-s), -es * m * sp, es * pp * su, es * m * m * (s - 1) * sp**2,
                      es * (1 + pp * m * (1 - s)) * sp * su, es * pp * pp * (s - 1) * su**2],
                     axis=1)  # (B, 6, n): φ, φ_p, φ_u, φ_pp, φ_pu, φ_uu
    c = _centred(d, basis)
    wc = d.w[:, None, :] * c
    q = wc @ d.yc  # (B, 6, 3)
    G = wc @ np.swapaxes(c, 1, 2)  # (B, 6, 6)
    N = G[:, 0, 0]
    F = np.sum(q[:, 0] ** 2, axis=-1) / N
    Sj = 2 * np.einsum("bk,bjk->bj", q[:, 0], q[:, 1:3])
    Nj = 2 * G[:, 0, 1:3]
    second = np.array([[3, 4], [4, 5]])
    Sjl = 2 * (np.einsum("bjk,blk->bjl", q[:, 1:3], q[:, 1:3])
               + np.einsum("bk,bjlk->bjl", q[:, 0], q[:, second]))
    Njl = 2 * (G[:, 1:3, 1:3] + G[:, 0][:, second])
    g = (Sj - F[:, None] * Nj) / N[:, None]
    H = (Sjl - Nj[:, :, None] * g[:, None, :] - g[:, :, None] * Nj[:, None, :]
         - F[:, None, None] * Njl) / N[:, None, None]
    return F, g, H


_STEPS = 2.0 ** -np.arange(12)  # the line search's fractions of a step


def _refine(d: _Data, x0, f0):
    """Local maximisation of F from x0 (B, 2): projected Newton (a coordinate at its
    bound with the gradient pointing out is held) with a backtracking line search;
    a gradient step where F is not locally concave."""
    x, f = x0.copy(), f0.copy()
    active = np.ones(len(x), bool)
    for _ in range(40):
        ia = np.flatnonzero(active)
        if ia.size == 0:
            break
        da = d if ia.size == len(x) else d.take(ia)
        xa = x[ia]
        _, g, H = _derivatives(da, xa)
        held = ((xa <= 0) & (g < 0)) | ((xa >= 1) & (g > 0))
        H = np.where(held[:, :, None] | held[:, None, :], 0.0, H) - held[:, :, None] * np.eye(2)
        g = np.where(held, 0.0, g)
        det = H[:, 0, 0] * H[:, 1, 1] - H[:, 0, 1] ** 2
        concave = (H[:, 0, 0] < 0) & (det > 0)
        sd = np.where(concave, det, 1.0)
        step = -np.stack([H[:, 1, 1] * g[:, 0] - H[:, 0, 1] * g[:, 1],
                          H[:, 0, 0] * g[:, 1] - H[:, 0, 1] * g[:, 0]], axis=1) / sd[:, None]
        step = np.where(concave[:, None], step,
                        0.05 * g / np.maximum(np.abs(g).max(axis=1, keepdims=True), 1e-300))
        cand = np.clip(xa[:, None, :] + _STEPS[None, :, None] * step[:, None, :], 0.0, 1.0)
        fc = _F(da, cand)
        up = fc > f[ia][:, None]
        first = np.argmax(up, axis=1)
        moved = up.any(axis=1)
        rows = np.arange(ia.size)
        xn = np.where(moved[:, None], cand[rows, first], xa)
        x[ia], f[ia] = xn, np.where(moved, fc[rows, first], f[ia])
        active[ia] = moved & (np.abs(xn - xa).max(axis=1) > 1e-11)
    return x, f


@dataclasses.dataclass(frozen=True)
class _CellTerms:
    """The γ-free parts of the bound on cells (N,) (see :func:`_cell_terms`)."""

    A: np.ndarray  # (N, 3, 3)
    B: np.ndarray  # (N, 3, 3)
    C: np.ndarray  # (N, 3, 3)
    r: np.ndarray  # (N,) bound of the remainder's norm
    F: np.ndarray  # (N,) F at the centres
    centre: np.ndarray  # (N, 2) normalised
    lam: np.ndarray  # (N,) largest F possible

    def __getitem__(self, index) -> _CellTerms:
        return _CellTerms(*(getattr(self, f.name)[index] for f in dataclasses.fields(self)))


def _cell_terms(d: _Data, cells) -> _CellTerms:
    """Terms of the bound of F over cells (N, 4) = (x_lo, x_hi, y_lo, y_hi) of the
    samples in d (one sample per cell).

    Second-order Taylor model of the basis over the cell, in (p, u = ln τ) about
    the centre c: φ(x) = φ(c) + J ξ + ρ with |ξ_j| <= h_j (the half widths) and
    |ρ_i| <= ½ ξ'|H_i|ξ, H_i bounded over the cell from
    φ = expm1(-s), s = e^{p m}, m = ln θ - u:
    H_pp = e^{-s} s (s-1) m², H_uu = e^{-s} s (s-1) p², H_pu = e^{-s} s (1 + p m (1-s)).
    With the centred t = T z, T = [φ_c(c), h_p J_p, h_u J_u], z = (1, ξ/h), the
    centred remainder e (|e| <= r) and M = Σ_k y_k y_k', for v = t + e:
    v'Mv - γ v'v = z'(A - γB)z + 2 e'(M - γ)t + e'(M - γ)e
                <= z'(A - γB)z + 2 r sqrt(z'C z) + (λ_max - γ)⁺ r²,
    A = Q Q', B = T'T, C = Q G Q' - 2γA + γ²B (= |(M - γ)t|², convex in ξ: largest
    at a corner), Q = T'Y, G the channels' Gram matrix (weighted inner products).
    F <= γ on the cell where the right side's maximum over the box is <= 0; near
    the optimum |(M - γ)t| is small, which keeps the bound tight.
    """
    centre = np.stack([cells[:, :2].mean(axis=1), cells[:, 2:].mean(axis=1)], axis=1)
    pc, uc = _to_params(centre)
    hp = 0.5 * (cells[:, 1] - cells[:, 0]) * (P_MAX - P_MIN)
    hu = 0.5 * (cells[:, 3] - cells[:, 2]) * (_U_MAX - _U_MIN)
    m = d.logt - uc[:, None]  # (N, n)
    s = np.exp(pc[:, None] * m)
    es = np.exp(-s)
    T = np.stack([np.expm1(-s), -hp[:, None] * es * m * s, hu[:, None] * es * pc[:, None] * s],
                 axis=1)  # (N, 3, n)
    T = _centred(d, T)
    wT = d.w[:, None, :] * T
    Q = wT @ d.yc  # (N, 3 basis, 3 channels)
    Qt = np.swapaxes(Q, 1, 2)
    A = Q @ Qt
    B = wT @ np.swapaxes(T, 1, 2)
    F = np.where(B[:, 0, 0] > 0, A[:, 0, 0] / np.where(B[:, 0, 0] > 0, B[:, 0, 0], 1.0), 0.0)
    # The remainder over the cell.
    p0, p1 = pc - hp, pc + hp
    m0, m1 = m - hu[:, None], m + hu[:, None]
    corners = np.stack([p0[:, None] * m0, p0[:, None] * m1, p1[:, None] * m0,
                        p1[:, None] * m1])
    s_lo, s_hi = np.exp(corners.min(axis=0)), np.exp(corners.max(axis=0))
    es_s = np.minimum(np.exp(-s_lo) * s_hi, math.exp(-1.0))  # s e^{-s} <= 1/e
    dev = np.maximum(np.abs(s_lo - 1), np.abs(s_hi - 1))  # max |s - 1|
    mabs = np.maximum(np.abs(m0), np.abs(m1))
    hpp = es_s * dev * mabs**2
    huu = es_s * dev * (p1**2)[:, None]
    hpu = es_s * (1 + p1[:, None] * mabs * dev)
    R = 0.5 * (hpp * (hp**2)[:, None] + 2 * hpu * (hp * hu)[:, None] + huu * (hu**2)[:, None])
    r = np.sqrt(np.sum(d.w * R**2, axis=1))
    C = Q @ d.gram @ Qt
    return _CellTerms(A, B, C, r, F, centre, d.lam)


def _box_max(K):
    """max over a, b in [-1, 1] of z'Kz, z = (1, a, b); K (N, 3, 3) symmetric."""
    k01, k02, k11, k12, k22 = K[:, 0, 1], K[:, 0, 2], K[:, 1, 1], K[:, 1, 2], K[:, 2, 2]

    def f(a, b):
        return K[:, 0, 0] + 2 * (k01 * a + k02 * b) + k11 * a * a + 2 * k12 * a * b + k22 * b * b

    def stationary(lin, quad):  # maximiser of quad t² + 2 lin t on [-1, 1] where quad < 0
        return np.where(quad < 0, np.clip(-lin / np.where(quad < 0, quad, -1.0), -1, 1), 1.0)

    best = np.maximum.reduce([f(a, b) for a in (-1.0, 1.0) for b in (-1.0, 1.0)])
    for e in (-1.0, 1.0):
        best = np.maximum(best, f(e, stationary(k02 + k12 * e, k22)))
        best = np.maximum(best, f(stationary(k01 + k12 * e, k11), e))
    det = k11 * k22 - k12**2
    inner = (k11 < 0) & (det > 0)
    sd = np.where(inner, det, 1.0)
    a = np.clip(-(k22 * k01 - k12 * k02) / sd, -1, 1)
    b = np.clip(-(k11 * k02 - k12 * k01) / sd, -1, 1)
    return np.where(inner, np.maximum(best, f(a, b)), best)


_CORNERS = np.array([(1.0, a, b) for a in (-1.0, 1.0) for b in (-1.0, 1.0)])  # (4, 3)


def _may_exceed(t: _CellTerms, gamma):
    """False where F <= γ (N,) on the whole cell, proven."""
    g = gamma[:, None, None]
    C = t.C - 2 * g * t.A + g**2 * t.B
    cross = np.sum((C @ _CORNERS.T) * _CORNERS.T, axis=1).max(axis=1)
    lhs = (_box_max(t.A - g * t.B) + 2 * t.r * np.sqrt(np.maximum(cross, 0.0))
           + np.maximum(t.lam - gamma, 0.0) * t.r**2)
    return (lhs > 0) & (gamma < t.lam)


def _upper_bound(t: _CellTerms, iterations: int = 60):
    """A proven upper bound of F on each cell (bisection on γ of :func:`_may_exceed`)."""
    lo, hi = t.F.copy(), t.lam.copy()
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        may = _may_exceed(t, mid)
        lo, hi = np.where(may, mid, lo), np.where(may, hi, mid)
    return hi


def _split(cells):
    xm = cells[:, :2].mean(axis=1)
    ym = cells[:, 2:].mean(axis=1)
    x0, x1, y0, y1 = cells.T
    kids = [(x0, xm, y0, ym), (xm, x1, y0, ym), (x0, xm, ym, y1), (xm, x1, ym, y1)]
    return np.concatenate([np.stack(k, axis=1) for k in kids])


def _grid_cells(n_p: int, n_u: int):
    ex, ey = np.linspace(0.0, 1.0, n_p + 1), np.linspace(0.0, 1.0, n_u + 1)
    gx, gy = np.meshgrid(np.arange(n_p), np.arange(n_u), indexing="ij")
    gx, gy = gx.ravel(), gy.ravel()
    return np.stack([ex[gx], ex[gx + 1], ey[gy], ey[gy + 1]], axis=1)


def _global(d: _Data):
    B = d.W.shape[0]
    grid = _grid_cells(*_GRID)
    G = grid.shape[0]
    owner = np.repeat(np.arange(B), G)
    cells = np.tile(grid, (B, 1))
    terms = _cell_terms(d.take(owner), cells)
    k = np.argmax(terms.F.reshape(B, G), axis=1)
    x, f = _refine(d, terms.centre.reshape(B, G, 2)[np.arange(B), k],
                   terms.F.reshape(B, G)[np.arange(B), k])
    gap = np.zeros(B)
    for level in range(_MAX_LEVELS + 1):
        if level:
            terms = _cell_terms(d.take(owner), cells)
        if _STATS is not None:
            _STATS.append(len(cells))
        tol = CERTIFY_RTOL * d.syy + CERTIFY_RTOL_RSS * np.maximum(d.syy - f, 0.0)
        better = terms.F > f[owner] + tol[owner]
        if better.any():
            # A cell centre beats the best so far: refine from the best such centre.
            order = np.lexsort((-terms.F[better], owner[better]))
            ob, cb, fb = owner[better][order], terms.centre[better][order], terms.F[better][order]
            first = np.concatenate([[True], ob[1:] != ob[:-1]])
            xs, fs = _refine(d.take(ob[first]), cb[first], fb[first])
            x[ob[first]], f[ob[first]] = xs, np.maximum(fs, fb[first])
            tol = CERTIFY_RTOL * d.syy + CERTIFY_RTOL_RSS * np.maximum(d.syy - f, 0.0)
        alive = _may_exceed(terms, f[owner] + tol[owner])
        # A sample over its cell budget, or out of levels, stops here with its gap.
        count = np.bincount(owner[alive], minlength=B)
        stop = (count * 4 > _MAX_CELLS) | (level == _MAX_LEVELS)
        give_up = alive & stop[owner]
        if give_up.any():
            ub = _upper_bound(terms[give_up])
            np.maximum.at(gap, owner[give_up], np.maximum(ub - f[owner[give_up]], 0.0))
        alive &= ~stop[owner]
        if not alive.any():
            break
        cells = _split(cells[alive])
        owner = np.tile(owner[alive], 4)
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
    F, norm, q = _profile(d, phi)
    # y = b0 + b1 φ with φ = exp(-s) - 1: flop = b0 - b1 (φ -> -1), face = b0 + b1 φ(15°).
    b1 = np.where(norm[:, 0, None] > 0, q[:, 0] / np.where(norm > 0, norm, 1.0)[:, 0, None] ** 2,
                  0.0)  # (B, 3)
    b1 = np.where(flat[:, None], 0.0, b1)
    phibar = np.sum(d.w * phi[:, 0], axis=1) / d.W
    b0 = d.ybar - b1 * phibar[:, None]
    flop = b0 - b1
    face = b0 + b1 * np.expm1(-((FACE_ANGLE_DEG / tau) ** p))[:, None]
    model = b0[:, None, :] + b1[:, None, :] * phi[:, 0, :, None]
    rss = np.einsum("bn,bnk->b", w, (y - model) ** 2)
    edge = (np.min(x, axis=1) <= 1e-9) | (np.max(x, axis=1) >= 1 - 1e-9)
    status = np.where(flat, "flat", np.where(gap > 0, "uncertain",
                                             np.where(edge, "at_bound", "ok")))
    rs = lambda a, *tail: frozen(np.asarray(a).reshape(tuple(lead) + tail))  # noqa: E731
    return StretchedFit(
        face=rs(face, 3), flop=rs(flop, 3), tau_deg=rs(tau), sharpness=rs(p),
        lo_deg=rs(d.lo), hi_deg=rs(d.hi), rss=rs(rss), gap=rs(gap), status=rs(status),
    )
