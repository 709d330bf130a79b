"""Exact least-squares fit of the clamped quadratic (the contract other modules rely on).

``fit(angles_deg, values, *, weights=None, clamp="per-channel", theta_max_deg=180.0)``
returns the global minimum of the weighted residual sum of squares over
(face, flop, theta_c) with theta_c in (0, theta_max_deg], found by variable
projection and the real roots of a quartic per interval between data angles
(see :mod:`gonio_fit._exact`). No starting point, no local minima.

Status values (a numpy array of str, one per curve):

``ok``
    unique minimiser with 0 < theta_c < theta_max.
``flat``
    the constant fit is optimal (or ties): face = flop = weighted mean; theta_c
    is reported as 0 (the model's "no travel"). Also a channel that is exactly
    constant inside a shared-clamp fit.
``non_unique``
    the optimum lies where only one distinct angle is below theta_c (between the
    first and second distinct angle): the RSS does not depend on theta_c there,
    and the minimiser with the smallest |face - flop| is returned, theta_c = the
    second distinct angle.
``at_bound``
    theta_c = theta_max_deg.

Precedence when several apply: flat, non_unique, at_bound, ok.

Inputs are upcast to float64 (float32 input is accepted; the fit is always done
in float64). Small batches (up to :data:`NUMPY_MAX_CURVES` curves, one colour
included) run the kernel in numpy and never import JAX; larger ones run its compiled
twin (the same source, :mod:`gonio_fit.fit._exact`) inside a scoped
``jax.enable_x64``: the caller's JAX precision is left alone.
Values and weights are rescaled by powers of two before the kernel and back
after (exact), so finite values up to 1.8e308 fit; an RSS beyond the float64 range is
reported as inf. theta_c is never below the model's floor
(:data:`gonio_fit.model.THETA_C_FLOOR_DEG`), so :func:`gonio_fit.model.evaluate`
reproduces the fitted curve.

Compiled kernels persist in JAX's compilation cache under the user cache directory
(:func:`gonio_fit._cache.cache_dir`), unless ``GONIO_FIT_CACHE=off`` or the caller set
``jax_compilation_cache_dir`` (or ``JAX_COMPILATION_CACHE_DIR``) already.

Negative aspecular angles, NaN/inf and curves with fewer than three
distinct positive-weight angles raise ``ValueError``: the caller (the importer)
decides what to do with them.
"""

from __future__ import annotations

import _thread
import functools
import math
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np

from gonio_fit._arrays import frozen
from gonio_fit.fit import _exact

if TYPE_CHECKING:  # jaxtyping's ArrayLike imports JAX
    from jaxtyping import ArrayLike

__all__ = ["NUMPY_MAX_CURVES", "STATUS_VALUES", "FitResult", "fit", "fit_one", "load_fit_one"]

STATUS_VALUES = ("ok", "flat", "non_unique", "at_bound")
_STATUS_CODES = np.array(STATUS_VALUES)

# Up to this many curves the kernel runs in numpy, in passes of _NUMPY_TILE curves
# spread over the cores: no JAX import, no compilation. A one-shot process pays
# 5-10 s to import JAX and load even a cached compiled kernel; numpy fits 30k curves
# in about that time on the loaded 2-core machine (`gonio bench fit` measures it).
NUMPY_MAX_CURVES = 1 << 16
_NUMPY_TILE = 1024

# On the JAX path curves are fitted in chunks of this many (and smaller batches
# padded up to a power of two) so that XLA compiles a handful of shapes, not one
# per batch size.
_CHUNK = 8192
_MIN_PAD = 4


@dataclass(frozen=True)
class FitResult:
    """Exact clamped-quadratic fit; every array has the batch shape of the input.

    For ``clamp="shared"`` the batch shape includes the channel axis (..., 3) and
    ``theta_c_deg`` is the same along it; ``bic_shared`` and ``bic_per_channel``
    (shape (...)) compare the two clamp choices (Gaussian BIC with one unknown
    noise variance, 7 against 9 parameters).
    """

    face: np.ndarray
    flop: np.ndarray
    theta_c_deg: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    rss: np.ndarray
    status: np.ndarray
    clamp: str = "per-channel"
    theta_max_deg: float = 180.0
    bic_shared: np.ndarray | None = field(default=None)
    bic_per_channel: np.ndarray | None = field(default=None)

    @property
    def shape(self) -> tuple[int, ...]:
        return self.face.shape

    def __getitem__(self, index) -> FitResult:
        """Index the batch axes, e.g. ``result[3]`` or ``result[..., 0]``."""
        pick = lambda a: None if a is None else frozen(np.asarray(a)[index])  # noqa: E731
        bic_index = index
        if self.clamp == "shared" and self.bic_shared is not None:
            bic_index = None
        return FitResult(
            face=pick(self.face),
            flop=pick(self.flop),
            theta_c_deg=pick(self.theta_c_deg),
            A=pick(self.A),
            B=pick(self.B),
            C=pick(self.C),
            rss=pick(self.rss),
            status=pick(self.status),
            clamp=self.clamp,
            theta_max_deg=self.theta_max_deg,
            bic_shared=None if bic_index is None else pick(self.bic_shared),
            bic_per_channel=None if bic_index is None else pick(self.bic_per_channel),
        )


def _validate(angles: np.ndarray, values: np.ndarray, weights: np.ndarray, theta_max: float):
    if not math.isfinite(theta_max) or theta_max <= 0:
        raise ValueError(f"theta_max_deg must be a positive finite number, got {theta_max!r}")
    if not np.all(np.isfinite(angles)):
        raise ValueError("angles_deg contains NaN or inf")
    if np.any(angles < 0):
        bad = np.unique(angles[angles < 0])
        raise ValueError(
            f"negative aspecular angles {bad.tolist()} cannot be fitted by the clamped model; "
            "leave them out (or fold them) before calling fit()"
        )
    if not np.all(np.isfinite(values)):
        idx = np.argwhere(~np.isfinite(values))[0]
        raise ValueError(f"values contain NaN or inf (first at index {tuple(idx.tolist())})")
    if not np.all(np.isfinite(weights)):
        raise ValueError("weights contain NaN or inf")
    if np.any(weights < 0):
        raise ValueError("weights must be >= 0")


def _distinct_counts(theta: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Distinct positive-weight angles per curve; theta, w (n, B) sorted along axis 0."""
    n, nb = theta.shape
    new = np.ones(theta.shape, bool)
    new[1:] = theta[1:] != theta[:-1]
    # A tie group counts when any member has positive weight.
    group = np.cumsum(new, axis=0) - 1 + np.arange(nb)[None] * n
    group_w = np.bincount(group.ravel(), weights=w.ravel(), minlength=n * nb)
    return np.count_nonzero(group_w.reshape(nb, n) > 0, axis=1)


def _layout(angles, values, weights, channel_axis: bool):
    """Sort by angle and move the batch axis last: theta (n, 1|B), y/w (..., n, B)."""
    n = values.shape[-1]
    lead = values.shape[:-2] if channel_axis else values.shape[:-1]
    nb = math.prod(lead)
    if angles.ndim > 1 and nb:
        rows = np.broadcast_to(angles, (*lead, n)).reshape(nb, n)
        if (rows == rows[:1]).all():  # the same angles for every curve: shared
            angles = rows[0]
    if angles.ndim == 1:
        order = np.argsort(angles, kind="stable")
        theta = angles[order][:, None]
        y = values[..., order]
        w = weights[..., order]
        # The distinct angles (np.unique would import numpy.ma, 25 ms, on the first call).
        bp = theta[np.concatenate(([True], theta[1:, 0] != theta[:-1, 0]))]
        shared_angles = True
    else:
        a = np.broadcast_to(angles, (*lead, n))
        order = np.argsort(a, axis=-1, kind="stable")
        theta = np.take_along_axis(a, order, -1).reshape(nb, n).T
        if channel_axis:
            y = np.take_along_axis(values, order[..., None, :], -1)
            w = np.take_along_axis(weights, order[..., None, :], -1)
        else:
            y = np.take_along_axis(values, order, -1)
            w = np.take_along_axis(weights, order, -1)
        bp = theta
        shared_angles = False
    if channel_axis:
        y = np.moveaxis(y.reshape(nb, 3, n), 0, -1)  # (3, n, B)
        w = np.moveaxis(w.reshape(nb, 3, n), 0, -1)
    else:
        y = y.reshape(nb, n).T
        w = w.reshape(nb, n).T
    return (
        np.ascontiguousarray(theta),
        np.ascontiguousarray(y),
        np.ascontiguousarray(w),
        np.ascontiguousarray(bp),
        shared_angles,
        lead,
    )


# Angle counts are padded up to one of these (weight-0 points at the largest angle,
# breakpoints at +inf, which add exact zeros to every sum): one compiled kernel per
# bucket, not per number of angles.
_ANGLE_BUCKETS = (4, 6, 8, 12, 16, 24, 32, 48, 64)


def _angle_bucket(n: int) -> int:
    for b in _ANGLE_BUCKETS:
        if n <= b:
            return b
    return 1 << (n - 1).bit_length()


def _pad_angles(theta: np.ndarray, bp: np.ndarray, *weighted: tuple[np.ndarray, int]):
    """Pad the angle axis (0 of theta and bp; ``axis`` of each ``(array, axis)``, values
    and weights padded with 0) to the angle bucket of theta's length."""
    n = theta.shape[0]
    size = _angle_bucket(max(n, bp.shape[0]))
    theta = np.concatenate([theta, np.repeat(theta[-1:], size - n, axis=0)])
    bp = np.concatenate([bp, np.full((size - bp.shape[0], bp.shape[1]), np.inf)])
    out = []
    for a, axis in weighted:
        pad = [(0, 0)] * a.ndim
        pad[axis] = (0, size - n)
        out.append(np.pad(a, pad))
    return theta, bp, out


def _padded_size(b: int) -> int:
    return max(_MIN_PAD, 1 << (b - 1).bit_length()) if b <= _CHUNK else _CHUNK


# XLA on CPU runs one call of the kernel on one core, so the chunks of a large
# batch run from a thread pool, one thread per core (measured 2.3-2.9x at 32k-100k
# curves on the project's 2-core machine; splitting batches below one chunk did
# not pay for its dispatch).
_COMPILED: set = set()  # (kernel, chunk width) pairs already run once


@functools.cache
def _pool():
    """The worker threads (a batch of more than one tile only: concurrent.futures imports
    logging, which a small fit never needs)."""
    import concurrent.futures

    return concurrent.futures.ThreadPoolExecutor(
        max_workers=os.cpu_count() or 1, thread_name_prefix="gonio-fit"
    )


def _batch_slice(args: list[np.ndarray], start: int, stop: int) -> list[np.ndarray]:
    """Curves start:stop of the batch (last) axis; scalars and width-1 arguments are
    shared by the whole batch."""
    return [a if a.ndim == 0 or a.shape[-1] == 1 else a[..., start:stop] for a in args]


def _run_numpy(name: str, args: list[np.ndarray], nb: int) -> list[np.ndarray]:
    """The kernel in numpy, in passes of _NUMPY_TILE curves (its (candidates, points,
    curves) intermediates stay small), several at once."""
    kernel = _exact.fit_per_channel if name == "per_channel" else _exact.fit_shared

    def tile(start: int):
        return kernel(*_batch_slice(args, start, start + _NUMPY_TILE))

    starts = range(0, nb, _NUMPY_TILE)
    if len(starts) == 1:
        return list(tile(0))
    # numpy releases the GIL inside its array loops: tiles run on every core.
    outs = list(_pool().map(tile, starts))
    return [np.concatenate(parts, axis=-1) for parts in zip(*outs, strict=True)]


def _run_compiled(name: str, args: list[np.ndarray], nb: int) -> list[np.ndarray]:
    """The compiled kernel in fixed-size chunks of the batch (last) axis.

    The angle axis is padded to its bucket and chunk widths are powers of two (few
    compiled shapes); several chunks run concurrently."""
    from gonio_fit.fit import _kernels

    if name == "per_channel":
        theta, y, w, bp, tmax = args
        theta, bp, (y, w) = _pad_angles(theta, bp, (y, 0), (w, 0))
        args = [theta, y, w, bp, tmax]
    else:
        theta, y, w, lam, bp, tmax = args
        theta, bp, (y, w) = _pad_angles(theta, bp, (y, 1), (w, 0))
        args = [theta, y, w, lam, bp, tmax]
    step = _CHUNK

    def run(start: int) -> list[np.ndarray]:
        stop = min(nb, start + step)
        size = _padded_size(stop - start)
        chunk = []
        for a in _batch_slice(args, start, stop):
            if a.ndim and 1 < a.shape[-1] < size:
                # Pad with copies of the chunk's first curve (always a valid fit).
                fill = np.repeat(a[..., :1], size - a.shape[-1], axis=-1)
                a = np.concatenate([a, fill], axis=-1)
            chunk.append(a)
        return [np.asarray(r)[..., : stop - start] for r in _kernels.call(name, *chunk)]

    starts = range(0, nb, step)
    if len(starts) == 1:
        outs = [run(0)]
    elif (name, step) not in _COMPILED:
        # The first chunk alone: the kernel compiles once, not once per thread.
        outs = [run(0), *_pool().map(run, starts[1:])]
        _COMPILED.add((name, step))
    else:
        outs = list(_pool().map(run, starts))
    return [np.concatenate(parts, axis=-1) for parts in zip(*outs, strict=True)]


def _run(name: str, args: list[np.ndarray], nb: int) -> list[np.ndarray]:
    """The exact kernel ``name`` on ``nb`` curves: numpy for small batches, compiled for
    large ones (the same fits, to round-off)."""
    if nb <= NUMPY_MAX_CURVES:
        return _run_numpy(name, args, nb)
    return _run_compiled(name, args, nb)


def _pow2(a: np.ndarray) -> np.ndarray:
    """A power of two within a factor 2 of |a| (1 where a is 0): dividing by it is exact."""
    _, e = np.frexp(np.where(a > 0, a, 1.0))
    return np.ldexp(1.0, e - 1)


def _value_scale(y: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Per curve (angle axis -2): a power of two near max |y| over the weighted points.

    The kernel sees values of order 1 and weights <= 1, so that no square overflows
    (finite values up to 1.8e308 fit) and no tiny magnitude underflows; the results
    are scaled back exactly."""
    return _pow2(np.max(np.where(w > 0, np.abs(y), 0.0), axis=-2))


def _bic(rss: np.ndarray, n_obs: np.ndarray, k: int) -> np.ndarray:
    floor = np.finfo(float).tiny
    return n_obs * np.log(np.maximum(rss, floor) / n_obs) + k * np.log(n_obs)


def fit(
    angles_deg: ArrayLike,
    values: ArrayLike,
    *,
    weights: ArrayLike | None = None,
    clamp: Literal["per-channel", "shared"] = "per-channel",
    theta_max_deg: float = 180.0,
) -> FitResult:
    """Exact weighted least-squares fit of the clamped quadratic.

    Parameters
    ----------
    angles_deg
        Aspecular angles, shape ``(n,)`` or broadcastable to ``values`` without the
        channel axis. Any order; repeated angles are replicates.
    values
        ``(..., n)`` independent curves, or ``(..., 3, n)`` L*, a*, b* for
        ``clamp="shared"``.
    weights
        Broadcastable to ``values``, >= 0; 0 ignores a point (pad ragged batches).
        For ``clamp="shared"`` the three channels' weights must be proportional
        (w_k = lambda_k w, e.g. 1/sigma_k^2 for one measurement pattern).
    clamp
        ``"per-channel"``: one theta_c per curve. ``"shared"``: one theta_c for L*,
        a*, b* minimising their summed (weighted) RSS.
    theta_max_deg
        Upper end of the admissible theta_c range (0, theta_max_deg].
    """
    theta_max = float(theta_max_deg)
    angles = np.asarray(angles_deg, dtype=np.float64)
    vals = np.asarray(values, dtype=np.float64)
    if vals.ndim == 0:
        raise ValueError("values must have an angle axis")
    if angles.ndim == 0:
        raise ValueError("angles_deg must be an array of angles")
    if clamp not in ("per-channel", "shared"):
        raise ValueError(f"clamp must be 'per-channel' or 'shared', got {clamp!r}")
    channel_axis = clamp == "shared"
    if channel_axis and (vals.ndim < 2 or vals.shape[-2] != 3):
        raise ValueError(f"clamp='shared' needs values of shape (..., 3, n), got {vals.shape}")
    n = vals.shape[-1]
    if angles.shape[-1] != n:
        raise ValueError(f"angles_deg has {angles.shape[-1]} angles but values have {n}")
    w = np.ones_like(vals) if weights is None else np.asarray(weights, dtype=np.float64)
    try:
        w = np.broadcast_to(w, vals.shape)
    except ValueError:
        raise ValueError(f"weights of shape {w.shape} do not broadcast to {vals.shape}") from None
    if angles.ndim > 1:
        try:
            target = vals.shape[:-2] + (n,) if channel_axis else vals.shape
            angles = np.broadcast_to(angles, target)
        except ValueError:
            raise ValueError(
                f"angles_deg of shape {angles.shape} does not broadcast to the curves"
            ) from None
    _validate(angles, vals, w, theta_max)

    theta, y, wl, bp, _, lead = _layout(angles, vals, w, channel_axis)
    nb = math.prod(lead)
    if nb == 0:
        empty = np.zeros(vals.shape[:-1])
        return FitResult(
            *(frozen(empty.copy()) for _ in range(7)),
            status=frozen(np.zeros(vals.shape[:-1], dtype="<U10")),
            clamp=clamp,
            theta_max_deg=theta_max,
        )

    if channel_axis:
        lam = wl.max(axis=1)  # (3, B)
        lam_safe = np.where(lam > 0, lam, 1.0)
        base = wl / lam_safe[:, None, :]
        if not np.allclose(base, base[0:1], rtol=1e-12, atol=0):
            raise ValueError(
                "clamp='shared' needs weights proportional across L*, a*, b* "
                "(w_k = lambda_k * w at every angle)"
            )
        w_common = base[0]
    else:
        w_common = wl
    theta_full = np.broadcast_to(theta, w_common.shape)
    counts = _distinct_counts(theta_full, w_common)
    if np.any(counts < 3):
        bad = int(np.argmax(counts < 3))
        where = np.unravel_index(bad, lead) if lead else ()
        raise ValueError(
            f"curve {tuple(int(i) for i in where)} has {int(counts[bad])} distinct angle(s) "
            "with positive weight; the clamped quadratic needs at least 3"
        )
    if theta.shape[-1] == 1 and (w_common == w_common[:, :1]).all():
        # One weight pattern for every curve (with shared angles): the kernel computes
        # what depends on angles and weights once for the batch.
        w_common = w_common[:, :1]
        if not channel_axis:
            wl = w_common

    tmax = np.asarray(theta_max)
    if channel_axis:
        ys = _value_scale(y, w_common[None])  # (3, B)
        lam_s = lam * ys * ys
        lam_s = lam_s / _pow2(lam_s.max(axis=0))
        face, flop, tc, A, B, C, rss, code = _run(
            "shared", [theta, y / ys[:, None], w_common, lam_s, bp, tmax], nb
        )
        # (3, B) -> (..., 3)
        reshape = lambda a: np.moveaxis(a, 0, -1).reshape(*lead, 3)  # noqa: E731
    else:
        ys = _value_scale(y, wl)  # (B,)
        wscale = _pow2(wl.max(axis=0))
        face, flop, tc, A, B, C, rss, code = _run(
            "per_channel", [theta, y / ys, wl / wscale, bp, tmax], nb
        )
        rss = rss * wscale
        reshape = lambda a: a.reshape(lead)  # noqa: E731
    with np.errstate(over="ignore"):  # an RSS beyond 1.8e308 is inf, honestly
        face, flop, A, B, C, rss = face * ys, flop * ys, A * ys, B * ys, C * ys, rss * ys * ys
    face, flop, tc, A, B, C, rss, code = (
        reshape(a) for a in (face, flop, tc, A, B, C, rss, code)
    )
    bic_s = bic_p = None
    if channel_axis:
        n_obs = np.count_nonzero(w > 0, axis=(-1, -2)).astype(float)
        # Per-sample angles (..., n) need a channel axis for the per-channel fit.
        per_angles = angles[..., None, :] if angles.ndim > 1 else angles
        per = fit(per_angles, vals, weights=w, clamp="per-channel", theta_max_deg=theta_max)
        weighted = lambda r: np.sum(r * lam.T.reshape(*lead, 3), axis=-1)  # noqa: E731
        bic_s = frozen(_bic(weighted(rss), n_obs, 7))
        bic_p = frozen(_bic(weighted(per.rss), n_obs, 9))
    return FitResult(
        face=frozen(face),
        flop=frozen(flop),
        theta_c_deg=frozen(tc),
        A=frozen(A),
        B=frozen(B),
        C=frozen(C),
        rss=frozen(rss),
        status=frozen(_STATUS_CODES[code]),
        clamp=clamp,
        theta_max_deg=theta_max,
        bic_shared=bic_s,
        bic_per_channel=bic_p,
    )


@functools.lru_cache(maxsize=16)
def _one_geometry(theta: bytes, theta_max: float) -> _exact.Geometry:
    """The kernel's angle-only part for fit_one's sorted unit-weight angles (the viewer
    refits the same angles over and over)."""
    t = np.frombuffer(theta)
    bp = t[np.concatenate(([True], t[1:] != t[:-1]))]
    return _exact.geometry(t[:, None], np.ones((t.size, 1)), bp[:, None], theta_max)


# fit_one's compiled path (gonio_fit.fit._scalar): None until load_fit_one loads it.
_fit_one_compiled = None
# _thread, not threading: a small fit loads no threading module (tests/test_fit_imports.py).
_LOAD_LOCK = _thread.allocate_lock()


def load_fit_one() -> bool:
    """Load :func:`fit_one`'s compiled path, after which ``fit_one`` runs it: the exact
    kernel in scalar loops compiled by numba (tens of µs a colour, against milliseconds
    for the kernel's numpy calls), for a caller that refits colours one by one. It may
    run on a background thread: ``fit_one`` keeps the numpy path until it returns. False
    when it cannot load (no numba for this platform): ``fit_one`` then stays on numpy.

    The machine code is kept in the user cache. The first time (or after an upgrade)
    numba compiles it, 10-20 s, in a separate process: its compiler is Python that
    would hold this process's GIL for all that time. Here it is then imported and
    loaded from the cache, 1-2 s (measured 1.3-1.9 s). With ``GONIO_FIT_CACHE=off`` it
    compiles here."""
    global _fit_one_compiled
    with _LOAD_LOCK:
        if _fit_one_compiled is None:
            from gonio_fit.fit import _scalar_cache

            if not _scalar_cache.compiled_elsewhere():
                return False
            try:
                from gonio_fit.fit import _scalar
            except ImportError:
                return False
            compiled = _scalar.fit_one
            _scalar.warm()
            # The one type fit_one calls it with is compiled: never compile again on
            # the caller's thread.
            compiled.disable_compile()
            _fit_one_compiled = compiled
    return True


def fit_one(angles_deg: ArrayLike, lab: ArrayLike, *, theta_max_deg: float = 180.0) -> FitResult:
    """Fast path for one colour: ``lab`` (3, n) L*, a*, b* at ``angles_deg`` (n,).

    Same result as ``fit`` (per-channel, unit weights), with the Python around the
    kernel cut to the minimum: this is the viewer's live refit (there on the numpy path:
    the viewer's warm-up says why). Once
    :func:`load_fit_one` has loaded it, the compiled scalar kernel; before, the array
    kernel in numpy (no JAX, no compilation), its angle-only part kept for the last few
    angle sets. The two agree to round-off (tests/test_fit_scalar.py).
    """
    compiled = _fit_one_compiled
    if compiled is not None:
        # Fresh C-ordered writable float64 arrays: the one type it was compiled for.
        angles = np.array(angles_deg, dtype=np.float64, order="C")
        vals = np.array(lab, dtype=np.float64, order="C")
        if angles.ndim == 1 and vals.shape == (3, angles.size):
            theta_max = float(theta_max_deg)
            ok, out = compiled(angles, vals, theta_max)
            if ok:  # else the numpy path below names the problem
                out.setflags(write=False)
                return FitResult(
                    face=out[0], flop=out[1], theta_c_deg=out[2], A=out[3], B=out[4],
                    C=out[5], rss=out[6], status=frozen(_STATUS_CODES[out[7].astype(np.intp)]),
                    clamp="per-channel", theta_max_deg=theta_max,
                )
    angles = np.asarray(angles_deg, dtype=np.float64)
    vals = np.asarray(lab, dtype=np.float64)
    if angles.ndim != 1 or vals.shape != (3, angles.size):
        return fit(angles_deg, lab, theta_max_deg=theta_max_deg)
    theta_max = float(theta_max_deg)
    # One cheap test for the common good case; the full check names the problem.
    if not (
        np.isfinite(vals).all() and np.isfinite(angles).all() and angles.min() >= 0
        and 0 < theta_max < math.inf
    ):
        _validate(angles, vals, np.ones(1), theta_max)
    order = np.argsort(angles, kind="stable")
    theta = angles[order]
    distinct = np.count_nonzero(theta[1:] != theta[:-1]) + 1
    if distinct < 3:
        raise ValueError(
            f"{distinct} distinct angle(s); the clamped quadratic needs at least 3"
        )
    # Channels on the batch axis.
    y = vals[:, order].T
    ys = _pow2(np.max(np.abs(y), axis=0))
    face, flop, tc, A, B, C, rss, code = _exact.fit_per_channel_values(
        _one_geometry(theta.tobytes(), theta_max), y / ys, theta_max
    )
    with np.errstate(over="ignore"):
        face, flop, A, B, C, rss = face * ys, flop * ys, A * ys, B * ys, C * ys, rss * ys * ys
    return FitResult(
        face=frozen(face), flop=frozen(flop), theta_c_deg=frozen(tc), A=frozen(A),
        B=frozen(B), C=frozen(C), rss=frozen(rss), status=frozen(_STATUS_CODES[code]),
        clamp="per-channel", theta_max_deg=theta_max,
    )
