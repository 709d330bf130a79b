"""The emcee path: one ensemble per parameter block, with a proposal that is nearly
the posterior.

``emcee.EnsembleSampler(vectorize=True)`` (Foreman-Mackey et al. 2013), one
ensemble per channel (per-channel clamp: the channels are independent a
posteriori) or one for all three (shared clamp), 32 walkers, seeded. Moves: a
mixture (0.7 / 0.3) of an independence Metropolis-Hastings move whose proposal is
nearly the posterior (:class:`_CollapsedProposal`: theta_c from its marginal
posterior tabulated on a grid, (face, flop) from their exact conditional Gaussian;
exact MH ratio) and the affine-invariant stretch move (Goodman & Weare 2010).
Walkers start around the exact fit (drawn from that proposal). The stretch move
alone has an integrated autocorrelation time tau of ~30 steps here; the mixture
has tau ~ 1.5-2.5, also on flat and near-bound channels. Burn-in = 2 max tau,
thinning = max(1, min tau / 2) (emcee documentation, "Autocorrelation
analysis"). The chain (>= 120 steps) is extended in chunks of 60 until it is longer
than 50 tau (emcee's criterion for a reliable tau) and the effective sample size
n_walkers (N - burn) / tau reaches 1000, or 4000 steps; status ``short_chain`` /
``low_ess`` otherwise.

The log-probability (:func:`_log_posterior`, one function for numpy and
jax.numpy) runs in numpy. Measured side by side in one run of ``gonio bench bands
--quick`` (shared 2-core machine): 0.20 s per sample (three channels) with the
numpy log-prob against 0.48 s with the jitted JAX one (``log_prob="jax"``): emcee
calls it twice per step on 16 walkers, and JAX's dispatch costs more than the
arithmetic. emcee itself is imported on first use (it loads scipy.stats, about a
second).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time

import jax
import jax.numpy as jnp
import numpy as np

from gonio_fit import model
from gonio_fit._x64 import uses_x64, x64
from gonio_fit.uncertainty.noise import CHANNELS, LOG_SIGMA_PRIOR_SD

# emcee defaults: sized so that an interior sample (three channels) takes < 0.5 s
# with ESS >= 1000 (gonio bench bands).
N_WALKERS = 32
MIN_STEPS = 120
CHUNK_STEPS = 60
MAX_STEPS = 4000
ESS_TARGET = 1000
_T_INFLATE = 1.1
_INDEP_WEIGHT = 0.7


@dataclasses.dataclass
class _Block:
    """One sampled parameter block: C channels; tc per channel (C=1) or shared (C=3).

    Parameter vector: face (C), flop (C), theta_c (1), [log sigma (C)].
    """

    channels: tuple[int, ...]
    theta: np.ndarray  # (n,)
    y: np.ndarray  # (C, n)
    sigma: np.ndarray  # (C,) fixed sigma, or sigma_0 of the log-sigma prior
    fit_sigma: bool
    mu: np.ndarray  # (C,)
    scale: np.ndarray  # (C,)
    theta_max: float
    sigma_hat: np.ndarray  # (C,) sigma the proposal conditions on
    ls_sd: float  # proposal sd of log sigma (when sampled)

    @property
    def C(self) -> int:
        return len(self.channels)

    @property
    def ndim(self) -> int:
        return 2 * self.C + 1 + (self.C if self.fit_sigma else 0)

    @property
    def names(self) -> list[str]:
        ch = [CHANNELS[c] for c in self.channels]
        out = [f"{c}.face" for c in ch] + [f"{c}.flop" for c in ch]
        out.append("theta_c_deg" if self.C > 1 else f"{ch[0]}.theta_c_deg")
        if self.fit_sigma:
            out += [f"{c}.log_sigma" for c in ch]
        return out

    def log_prob(self, P: np.ndarray) -> np.ndarray:
        """Vectorised log posterior (up to a constant) of walkers P (W, ndim), numpy."""
        return _log_posterior(np, P, self.theta, self.y, self.mu, self.scale, self.sigma,
                              self.theta_max, self.fit_sigma)

    def jax_log_prob(self):
        """The same log posterior jitted with JAX (for the speed comparison).

        The kernel is compiled once per (walkers, C, n, fit_sigma) shape; data are
        arguments, so a new block does not recompile."""
        with x64():
            args = tuple(jnp.asarray(a) for a in (self.theta, self.y, self.mu, self.scale,
                                                   self.sigma, self.theta_max))

        @uses_x64
        def call(P):
            return np.asarray(_jax_log_posterior(jnp.asarray(P), *args, self.fit_sigma))

        return call

    def control_points(self, P: np.ndarray) -> np.ndarray:
        """(W, C, 3) face, flop, theta_c per channel."""
        C = self.C
        tc = np.repeat(P[:, 2 * C : 2 * C + 1], C, axis=1)
        return np.stack([P[:, :C], P[:, C : 2 * C], tc], axis=-1)


def _log_posterior(xp, P, theta, y, mu, scale, sigma, theta_max, fit_sigma: bool):
    """Log posterior of walkers P (W, ndim) of a block, in numpy or jax.numpy ``xp``."""
    C = y.shape[0]
    face, flop, tc = P[:, :C], P[:, C : 2 * C], P[:, 2 * C]
    ok = (tc > 0) & (tc <= theta_max)
    m = model.evaluate(theta, face[..., None], flop[..., None], tc[:, None, None])  # (W, C, n)
    r = y[None] - m
    rss = xp.sum(r * r, axis=-1)  # (W, C)
    z_face = (face - mu) / scale
    z_flop = (flop - mu) / scale
    lp = -0.5 * xp.sum(z_face * z_face + z_flop * z_flop, axis=1)
    if fit_sigma:
        ls = P[:, 2 * C + 1 :]
        ls0 = xp.log(sigma)
        ok = ok & xp.all(xp.abs(ls - ls0) < 20.0, axis=1)
        ls = xp.where(ok[:, None], ls, ls0)
        n = theta.shape[0]
        lp = lp + xp.sum(-0.5 * rss * xp.exp(-2.0 * ls) - n * ls, axis=1)
        lp = lp - 0.5 * xp.sum(((ls - ls0) / LOG_SIGMA_PRIOR_SD) ** 2, axis=1)
    else:
        lp = lp - 0.5 * xp.sum(rss / sigma**2, axis=1)
    return xp.where(ok, lp, -xp.inf)


_jax_log_posterior = jax.jit(functools.partial(_log_posterior, jnp),
                             static_argnames=("fit_sigma",))


class _CollapsedProposal:
    """Independence proposal that is nearly the posterior itself.

    For fixed theta_c the model is linear in (face, flop) with Gaussian priors, so
    (face, flop) | theta_c, sigma is Gaussian in closed form and theta_c's marginal
    posterior is known up to a constant (the collapsed, "variable projection" view
    of :mod:`gonio_fit._exact`). The proposal draws theta_c from that marginal,
    tabulated piecewise-constant on a grid over (0, theta_max] (dense around the
    Laplace mode), then (face, flop) from the conditional Gaussian (covariance
    inflated by :data:`_T_INFLATE`), then log sigma from a Gaussian when it is
    sampled. Its density is exact, so the MH ratio is exact; it only has to be
    close to the posterior for the chain to mix in a few steps.
    """

    def __init__(self, block: _Block, tc_hint: tuple[float, float] | None):
        self.block = block
        tmax = block.theta_max
        grid = [np.linspace(0.0, tmax, 1201)]
        if tc_hint is not None and math.isfinite(tc_hint[1]) and tc_hint[1] > 0:
            centre, sd = tc_hint
            grid.append(np.clip(np.linspace(centre - 8 * sd, centre + 8 * sd, 401), 0.0, tmax))
        # Data angles are where the marginal's curvature changes.
        grid.append(np.clip(block.theta, 0.0, tmax))
        edges = np.unique(np.concatenate(grid))
        self.edges = edges
        width = np.diff(edges)
        keep = width > 1e-12 * tmax
        self.lo, self.width = edges[:-1][keep], width[keep]
        mid = self.lo + 0.5 * self.width
        logml = self._conditional(mid, block.sigma_hat)[-1].sum(axis=-1)
        logp = logml + np.log(self.width)
        p = np.exp(logp - logp.max())
        # A little uniform mass keeps every cell reachable (heavier tails than the target).
        p = 0.97 * p / p.sum() + 0.03 * self.width / self.width.sum()
        self.p = p / p.sum()
        self.log_density = np.log(self.p / self.width)

    def _conditional(self, tc: np.ndarray, sigma: np.ndarray):
        """Per theta_c (K,): conditional mean (m1, m2) and precision (l11, l12, l22) of
        (face, flop) given theta_c and sigma (C,), and the log marginal of theta_c;
        every array (K, C)."""
        b = self.block
        # y = face s^2 + flop (1 - s^2): s^2 is the curve with face 1 and flop 0.
        x1 = model.evaluate(b.theta[None, :], 1.0, 0.0, tc[:, None])
        x0 = 1.0 - x1
        inv_s2 = 1.0 / sigma**2  # (C,)
        inv_p2 = 1.0 / b.scale**2
        l11 = np.sum(x1 * x1, axis=1)[:, None] * inv_s2 + inv_p2
        l12 = np.sum(x1 * x0, axis=1)[:, None] * inv_s2
        l22 = np.sum(x0 * x0, axis=1)[:, None] * inv_s2 + inv_p2
        r1 = (x1 @ b.y.T) * inv_s2 + b.mu * inv_p2
        r2 = (x0 @ b.y.T) * inv_s2 + b.mu * inv_p2
        det = l11 * l22 - l12 * l12
        m1 = (l22 * r1 - l12 * r2) / det
        m2 = (l11 * r2 - l12 * r1) / det
        yy = np.sum(b.y * b.y, axis=1) * inv_s2 + 2.0 * b.mu**2 * inv_p2
        logml = -0.5 * (yy - (m1 * r1 + m2 * r2)) - 0.5 * np.log(det)
        return m1, m2, l11, l12, l22, det, logml

    def _log_q(self, x: np.ndarray) -> np.ndarray:
        b, C = self.block, self.block.C
        tc = x[:, 2 * C]
        cell = np.clip(np.searchsorted(self.lo, tc, side="right") - 1, 0, len(self.lo) - 1)
        m1, m2, l11, l12, l22, det, _ = self._conditional(tc, b.sigma_hat)
        d1, d2 = x[:, :C] - m1, x[:, C : 2 * C] - m2
        # Gaussian with covariance inflate^2 * precision^-1 (constants cancel in the ratio).
        quad = (l11 * d1 * d1 + 2.0 * l12 * d1 * d2 + l22 * d2 * d2) / _T_INFLATE**2
        out = self.log_density[cell] - 0.5 * np.sum(quad - np.log(det), axis=1)
        if b.fit_sigma:
            z = (x[:, 2 * C + 1 :] - np.log(b.sigma_hat)) / (_T_INFLATE * b.ls_sd)
            out = out - 0.5 * np.sum(z * z, axis=1)
        return out

    def draw(self, random, k: int) -> np.ndarray:
        b, C = self.block, self.block.C
        cell = random.choice(len(self.p), size=k, p=self.p)
        tc = self.lo[cell] + random.uniform(0.0, 1.0, k) * self.width[cell]
        tc = np.clip(tc, 1e-12 * b.theta_max, b.theta_max)
        m1, m2, l11, l12, l22, det, _ = self._conditional(tc, b.sigma_hat)
        # Cholesky factor of the 2 x 2 covariance [[l22, -l12], [-l12, l11]] / det.
        c11 = np.sqrt(l22 / det)
        c21 = -l12 / det / c11
        c22 = np.sqrt(np.maximum(l11 / det - c21 * c21, 0.0))
        z1, z2 = random.standard_normal((k, C)), random.standard_normal((k, C))
        parts = [m1 + _T_INFLATE * c11 * z1, m2 + _T_INFLATE * (c21 * z1 + c22 * z2), tc[:, None]]
        if b.fit_sigma:
            z = random.standard_normal((k, C))
            parts.append(np.log(b.sigma_hat) + _T_INFLATE * b.ls_sd * z)
        return np.concatenate(parts, axis=1)

    def move(self):
        """This proposal as an emcee Metropolis-Hastings move."""
        import emcee

        def propose(x0, random):
            x = self.draw(random, len(x0))
            return x, self._log_q(x0) - self._log_q(x)

        return emcee.moves.MHMove(propose)


@dataclasses.dataclass(frozen=True)
class _ChainResult:
    draws: np.ndarray  # (S, ndim) after burn-in and thinning
    tau: np.ndarray
    acceptance: float
    ess: float
    n_steps: int
    burn: int
    thin: int
    status: str
    seconds: float


def _run_emcee(
    block: _Block,
    *,
    seed: int,
    n_walkers: int = N_WALKERS,
    min_steps: int = MIN_STEPS,
    max_steps: int = MAX_STEPS,
    ess_target: float = ESS_TARGET,
    log_prob: str = "numpy",
    tc_hint: tuple[float, float] | None = None,
) -> _ChainResult:
    import emcee

    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    fn = block.log_prob if log_prob == "numpy" else block.jax_log_prob()
    ndim = block.ndim
    proposal = _CollapsedProposal(block, tc_hint)
    # Walkers start around the exact fit: drawn from the proposal, which is centred
    # on it (theta_c's marginal peaks at the exact optimum's neighbourhood).
    p0 = proposal.draw(rng, n_walkers)
    moves = [(proposal.move(), _INDEP_WEIGHT), (emcee.moves.StretchMove(), 1.0 - _INDEP_WEIGHT)]
    sampler = emcee.EnsembleSampler(n_walkers, ndim, fn, vectorize=True, moves=moves)
    sampler.random_state = np.random.RandomState(rng.integers(2**31)).get_state()
    sampler.run_mcmc(p0, min_steps)
    while True:
        chain = sampler.get_chain()
        steps = chain.shape[0]
        tau = np.maximum(emcee.autocorr.integrated_time(chain, tol=0), 1.0)
        burn = min(int(math.ceil(2.0 * tau.max())), steps // 2)
        ess = n_walkers * (steps - burn) / tau.max()
        long_enough = steps >= 50.0 * tau.max()
        if (long_enough and ess >= ess_target) or steps >= max_steps:
            break
        sampler.run_mcmc(None, CHUNK_STEPS)
    thin = max(1, int(0.5 * tau.min()))
    draws = sampler.get_chain(discard=burn, thin=thin, flat=True)
    status = "ok" if long_enough else "short_chain"
    if status == "ok" and ess < ess_target:
        status = "low_ess"
    return _ChainResult(
        draws=draws, tau=tau, acceptance=float(np.mean(sampler.acceptance_fraction)),
        ess=float(ess), n_steps=steps, burn=burn, thin=thin, status=status,
        seconds=time.perf_counter() - t0,
    )

