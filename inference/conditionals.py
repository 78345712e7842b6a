"""Full conditionals of ReSCAM (eqs. 2-13), as small pure functions of one chain and one word list.

The sweep in :mod:`rescam.inference.kernel` composes them in this order:

1. :func:`draw_phi`, :func:`draw_psi` - Dirichlet, eqs. (11)-(12).
2. :func:`draw_mu_lam` - Normal-Gamma, eqs. (3)-(4).
3. :func:`draw_nu` - von Mises, eq. (5) (conjugate given kappa).
4. :func:`mh_kappa` - random-walk Metropolis-Hastings on log kappa, eq. (6) (the paper's MH step).
5. :func:`crp_gibbs` - C_n | C_-n, params, with pi_n and z_n summed out (blocked; sequential scan
   because the CRP couples the scenes).
6. :func:`draw_reference` / :func:`draw_word_position` - pi_n, z_n | C_n (independent across scenes).

Empty concept slots get exact prior draws in 1-4: they are the auxiliary tables of Neal (2000),
Algorithm 8, that a scene may open in step 5.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax
from jax.scipy.special import i0e, logsumexp
from numpyro.distributions import VonMises

from rescam.models.distributions import (
    LOG_2PI,
    inverse_cdf_categorical,
    log_i0,
    normal_logpdf,
    uniform_location_logpdf,
    von_mises_logpdf,
)
from rescam.models.rescam import Hyper

from .gamma import dirichlet_from_log_gamma, log_gamma

TINY = float(jnp.finfo(jnp.float32).tiny)


class Data(NamedTuple):
    """One word list's observations: x = (distance, angle) [N, J] each, words [N, T]."""

    distance: jax.Array
    angle: jax.Array
    cand_mask: jax.Array
    words: jax.Array
    word_mask: jax.Array


def log_candidate_rest(data: Data, mu, lam, e):
    """The part of log p(x'_n, pi_n = j | params) of eqs. (2), (7) that does not depend on the concept:
    N(l_nj | mu, 1/lam), the uniform terms of every other real candidate, and log 1/J_n -> [N, J]
    (-inf for padded candidates). The uniform term of j itself is left out of the scene's total, and a
    scene where another candidate lies beyond e cannot have j as reference (its uniform density is 0)."""
    l, m = data.distance, data.cand_mask
    unif = uniform_location_logpdf(l, e)
    out = m & ~jnp.isfinite(unif)
    finite_sum = jnp.sum(jnp.where(m & ~out, unif, 0.0), axis=1, keepdims=True)
    others_out = jnp.sum(out, axis=1, keepdims=True) - out
    rest = jnp.where(others_out > 0, -jnp.inf, finite_sum - jnp.where(out, 0.0, unif))
    log_prior = -jnp.log(jnp.sum(m, axis=1, keepdims=True))
    return jnp.where(m, normal_logpdf(l, mu, lam) + rest + log_prior, -jnp.inf)


def log_reference_table(data: Data, mu, lam, nu, kappa, e):
    """log p(x'_n, pi_n = j | C_n = s, params) of eqs. (2), (7) for all n, j, s -> [N, J, S]."""
    rest = log_candidate_rest(data, mu, lam, e)
    return rest[..., None] + von_mises_logpdf(data.angle[..., None], nu, kappa)


def concept_angle_loglik(data: Data, rest, c, kappa, angles):
    """log p(x'_n for n in concept s | nu_s = angles[m, s]) with pi summed out (eqs. 2, 7), per s.

    ``angles`` [M, S] -> [M, S]: each scene is scored at the angle of its own concept C_n."""
    a_n = angles[:, c]  # [M, N]
    k_n = kappa[c]
    # von_mises_logpdf with its normaliser taken once per scene, not per (angle, candidate), and
    # cos(theta - a) = cos theta cos a + sin theta sin a, so that the M x N x J cosines of the
    # grid proposal are products: a J = 20 fit 1.9x faster, a J = 3 fit 0.9x (float32 rounding
    # differs by ~1e-7; benchmarks/results/nu_target.md)
    log_norm = LOG_2PI + jnp.log(i0e(k_n))
    cos_diff = (jnp.cos(a_n)[..., None] * jnp.cos(data.angle)
                + jnp.sin(a_n)[..., None] * jnp.sin(data.angle))             # [M, N, J]
    cos_term = k_n[:, None] * (cos_diff - 1.0)
    per_scene = logsumexp(rest + cos_term, axis=-1) - log_norm
    return per_scene @ jax.nn.one_hot(c, angles.shape[1], dtype=per_scene.dtype)


def nu_collapsed_mh(key, data: Data, sites: dict, hyper: Hyper, grid: int = 36, extra=None):
    """Independence Metropolis-Hastings on every nu_s with pi summed out (eqs. 2, 5, 7).

    The proposal is piecewise uniform over ``grid`` cells of the circle, each cell weighted by the
    collapsed target at its centre, so nu can jump to another direction in one step; the acceptance
    ratio uses the exact target, so the grid only shapes the proposal. Why: given pi, nu_s is tied to
    the candidates its scenes currently use, and with many candidates (J = 20) a concept could sit at
    a wrong direction explained by distractors. Summing pi out makes the move exact only if pi is
    redrawn before anything conditions on it: :func:`update_discrete` does that next.
    ``extra`` [N, J] is added to the per-candidate terms (ReSCAM+O: log omega_{C^O_n}(O_nj), eq. 17)."""
    c, kappa = sites["C"], sites["kappa"]
    s = kappa.shape[0]
    width = 2.0 * math.pi / grid
    rest = log_candidate_rest(data, sites["mu"], sites["lam"], hyper.e)
    if extra is not None:
        rest = rest + extra
    prior = hyper.cfg.priors.nu

    def target(angles):  # [M, S] -> [M, S]
        log_prior = von_mises_logpdf(angles, prior.loc, prior.concentration)
        return concept_angle_loglik(data, rest, c, kappa, angles) + log_prior

    centres = -math.pi + (jnp.arange(grid) + 0.5) * width
    log_q = jax.nn.log_softmax(target(jnp.broadcast_to(centres[:, None], (grid, s))), axis=0)  # [G, S]
    k1, k2, k3 = jax.random.split(key, 3)
    cell = inverse_cdf_categorical(jax.random.uniform(k1, (s,)), log_q.T)
    proposal = -math.pi + (cell + jax.random.uniform(k2, (s,))) * width
    current = jnp.mod(sites["nu"] + math.pi, 2.0 * math.pi) - math.pi
    cur_cell = jnp.clip(jnp.floor((current + math.pi) / width).astype(jnp.int32), 0, grid - 1)
    t = target(jnp.stack([current, proposal]))
    cols = jnp.arange(s)
    log_ratio = t[1] - t[0] + log_q[cur_cell, cols] - log_q[cell, cols]
    accept = jnp.log(jax.random.uniform(k3, (s,))) < log_ratio
    return dict(sites, nu=jnp.where(accept, proposal, current).astype(jnp.float32))


def log_word_table(data: Data, phi, psi):
    """log p(w_n, z_n = i | C_n = s, phi, psi) of eqs. (10), (13), up to the constant prod psi(w_n.)
    that does not depend on (i, s) -> [N, T, S]."""
    log_phi = jnp.log(jnp.maximum(phi, TINY))  # float32 Dirichlet draws may underflow to 0
    log_psi = jnp.log(jnp.maximum(psi, TINY))
    w, m = data.words, data.word_mask
    log_prior = -jnp.log(jnp.sum(m, axis=1, keepdims=True))
    table = log_phi.T[w] - (log_psi[w] - log_prior)[..., None]
    return jnp.where(m[..., None], table, -jnp.inf)


def crp_gibbs(key, c, marginal, partition_prior):
    """Sequential Gibbs for C (eq. 8): C_n ~ p(C_n | C_-n) p(x_n, w_n | C_n) for n = 1..N.

    ``marginal`` [N, S] is log p(x_n, w_n | C_n = s) with pi_n, z_n summed out. Under the CRP an
    occupied slot weighs n_-n,s and each empty slot alpha / #empty (Neal 2000, Algorithm 8)."""
    s = marginal.shape[1]
    us = jax.random.uniform(key, (c.shape[0],))
    counts = jnp.zeros(s, jnp.int32).at[c].add(1)

    def body(n, carry):
        c, counts = carry
        counts = counts.at[c[n]].add(-1)
        logits = partition_prior.seat_log_weights(counts) + marginal[n]
        new = inverse_cdf_categorical(us[n], logits)
        return c.at[n].set(new), counts.at[new].add(1)

    c, _ = lax.fori_loop(0, c.shape[0], body, (c.astype(jnp.int32), counts))
    return c


def draw_reference(key, ref_table, c):
    """pi_n | C_n (eqs. 2, 7): categorical over candidates, independent across scenes."""
    logits = jnp.take_along_axis(ref_table, c[:, None, None], axis=2)[..., 0]
    return inverse_cdf_categorical(jax.random.uniform(key, c.shape), logits)


def draw_word_position(key, word_table, c):
    """z_n | C_n (eqs. 10, 13): categorical over word positions, independent across scenes."""
    logits = jnp.take_along_axis(word_table, c[:, None, None], axis=2)[..., 0]
    return inverse_cdf_categorical(jax.random.uniform(key, c.shape), logits)


def _floor(p):
    """A Dirichlet(0.1) component can underflow to 0 in float32 even when normalised in log space; a
    probability of exactly 0 makes Dir(0.1).log_prob +inf, so probabilities are floored at the
    smallest normal float (mass < 1e-37)."""
    return jnp.maximum(p, TINY)


def _dirichlet(key, concentration):
    """Dirichlet draws along the last axis, from our vectorised log-Gamma sampler (gamma.py)."""
    return _floor(dirichlet_from_log_gamma(log_gamma(key, concentration)))


def location_words(data: Data, z):
    return jnp.take_along_axis(data.words, z[:, None], axis=1)[:, 0]


def phi_concentration(data: Data, c, z, num_concepts, vocab_size, beta):
    """Dirichlet parameters of phi_s | C, z, w: beta^R + counts of concept s's location words, eq. (11)."""
    counts = jnp.zeros((num_concepts, vocab_size), jnp.float32).at[c, location_words(data, z)].add(1.0)
    return beta + counts


def psi_concentration(data: Data, z, beta, vocab_size):
    """Dirichlet parameters of psi | z, w: beta^psi + counts of every other word, eq. (12)."""
    not_loc = data.word_mask & (jnp.arange(data.words.shape[1]) != z[:, None])
    return beta + jnp.zeros(vocab_size, jnp.float32).at[data.words].add(not_loc.astype(jnp.float32))


def draw_phi(key, data: Data, c, z, num_concepts, vocab_size, beta):
    """phi | C, z, w, eq. (11)."""
    return _dirichlet(key, phi_concentration(data, c, z, num_concepts, vocab_size, beta))


def draw_psi(key, data: Data, z, beta, vocab_size):
    """psi | z, w, eq. (12)."""
    return _dirichlet(key, psi_concentration(data, z, beta, vocab_size))


def reference_values(data: Data, pi):
    """(distance, angle) of each scene's current reference candidate."""
    d = jnp.take_along_axis(data.distance, pi[:, None], axis=1)[:, 0]
    a = jnp.take_along_axis(data.angle, pi[:, None], axis=1)[:, 0]
    return d, a


def normal_gamma_posterior(d, prior):
    """(mu_n, lambda_n, a_n, b_n) of the Normal-Gamma posterior of eqs. (3)-(4) given reference distances."""
    n = d.shape[0]
    mean = jnp.mean(d)
    lam_n = prior.lambda0 + n
    mu_n = (prior.lambda0 * prior.mu0 + n * mean) / lam_n
    a_n = prior.a0 + 0.5 * n
    b_n = prior.b0 + 0.5 * (jnp.sum((d - mean) ** 2) + prior.lambda0 * n * (mean - prior.mu0) ** 2 / lam_n)
    return mu_n, lam_n, a_n, b_n


def mu_given_lam(key, lam, mu_n, lam_n):
    return mu_n + jax.random.normal(key) / jnp.sqrt(lam_n * lam)


def draw_mu_lam(key, d, prior):
    """(mu, lam) | reference distances ~ Normal-Gamma posterior of eqs. (3)-(4)."""
    mu_n, lam_n, a_n, b_n = normal_gamma_posterior(d, prior)
    k1, k2 = jax.random.split(key)
    lam = jnp.exp(log_gamma(k1, a_n)) / b_n
    return mu_given_lam(k2, lam, mu_n, lam_n), lam


def concept_angle_stats(c, theta, s):
    """Per concept: number of scenes and sums of (cos, sin) of the reference angles."""
    onehot = jax.nn.one_hot(c, s, dtype=jnp.float32)
    n_s = jnp.sum(onehot, axis=0)
    return n_s, onehot.T @ jnp.cos(theta), onehot.T @ jnp.sin(theta)


def draw_nu(key, stats, kappa, prior):
    """nu_s | kappa_s, data ~ vM(atan2(R_y, R_x), |R|), R = kappa0 u(nu0) + kappa_s sum_n u(theta_n), eq. (5)."""
    _, sum_cos, sum_sin = stats
    rx = prior.concentration * math.cos(prior.loc) + kappa * sum_cos
    ry = prior.concentration * math.sin(prior.loc) + kappa * sum_sin
    r = jnp.sqrt(rx**2 + ry**2)
    loc = jnp.arctan2(ry, rx)
    k1, k2 = jax.random.split(key)
    draw = VonMises(loc, jnp.maximum(r, 1e-6)).sample(k1)
    uniform = jax.random.uniform(k2, r.shape, minval=-math.pi, maxval=math.pi)
    return jnp.where(r < 1e-6, uniform, draw)  # no prior pull and no data: uniform circle


class KappaMHInfo(NamedTuple):
    accept_prob: jax.Array  # mean Metropolis acceptance probability over concepts and steps


def kappa_log_target(log_kappa, n_s, sum_cos_dev, kappa_prior):
    """log p(log kappa_s | nu_s, data): prior (eq. 6) with the log-Jacobian, plus the vM likelihood
    sum_n [kappa cos(theta_n - nu_s) - log I0(kappa)] of the scenes in concept s."""
    kappa = jnp.exp(log_kappa)
    return kappa_prior.log_prob(kappa) + log_kappa + kappa * sum_cos_dev - n_s * log_i0(kappa)


def mh_kappa(key, kappa, nu, stats, kappa_prior, step, num_steps):
    """Random-walk MH on log kappa_s (``num_steps`` steps, all concepts in parallel); empty concepts
    are drawn from the prior exactly."""
    n_s, sum_cos, sum_sin = stats
    sum_cos_dev = sum_cos * jnp.cos(nu) + sum_sin * jnp.sin(nu)  # sum_n cos(theta_n - nu_s)
    target = lambda lk: kappa_log_target(lk, n_s, sum_cos_dev, kappa_prior)  # noqa: E731

    def one_step(carry, key):
        lk, lp = carry
        k1, k2 = jax.random.split(key)
        prop = lk + step * jax.random.normal(k1, lk.shape)
        lp_prop = target(prop)
        log_ratio = jnp.where(jnp.isfinite(lp_prop), lp_prop - lp, -jnp.inf)
        accept = jnp.log(jax.random.uniform(k2, lk.shape)) < log_ratio
        return (jnp.where(accept, prop, lk), jnp.where(accept, lp_prop, lp)), jnp.minimum(
            1.0, jnp.exp(log_ratio)
        )

    k_mh, k_prior = jax.random.split(key)
    lk0 = jnp.log(kappa)
    (lk, _), acc = lax.scan(one_step, (lk0, target(lk0)), jax.random.split(k_mh, num_steps))
    occupied = n_s > 0
    prior_draw = kappa_prior.sample(k_prior, kappa.shape)
    new_kappa = jnp.where(occupied, jnp.exp(lk), prior_draw)
    mean_acc = jnp.sum(jnp.where(occupied, jnp.mean(acc, 0), 0.0)) / jnp.maximum(jnp.sum(occupied), 1)
    return new_kappa.astype(kappa.dtype), KappaMHInfo(mean_acc)


def distance_mode(data: Data, e, grid: int = 48):
    """(mu, sd) maximising the distance-only profile likelihood of eq. (2),
    sum_n log sum_j N(l_nj | mu, sd^2) / U(l_nj | 0, e), over a grid. Used only to start chains in
    the basin where the reference distances are tight: with many candidates (J = 20) a chain started
    from random references can settle where mu, lam describe distractors (found in benchmarks)."""
    d, m = data.distance, data.cand_mask
    mus = jnp.linspace(0.0, jnp.max(jnp.where(m, d, 0.0)), grid)
    sds = jnp.geomspace(0.02, e / 2.0, 16)
    mu, sd = mus[:, None, None, None], sds[None, :, None, None]
    ll = normal_logpdf(d, mu, 1.0 / sd**2) - jnp.where(uniform_location_logpdf(d, e) > -jnp.inf,
                                                        uniform_location_logpdf(d, e), 0.0)
    score = jnp.sum(logsumexp(jnp.where(m, ll, -jnp.inf), axis=-1), axis=-1)  # [grid, 16]
    i, j = jnp.unravel_index(jnp.argmax(score), score.shape)
    return mus[i], sds[j]


def draw_initial_reference(key, data: Data, e):
    """pi_n drawn from the distance-only conditional at :func:`distance_mode` (a chain's start)."""
    mu, sd = distance_mode(data, e)
    logits = normal_logpdf(data.distance, mu, 1.0 / sd**2)
    logits = jnp.where(data.cand_mask, logits, -jnp.inf)
    return inverse_cdf_categorical(jax.random.uniform(key, logits.shape[:1]), logits)


def update_parameters(key, data: Data, sites: dict, hyper: Hyper, step):
    """Steps 1-4 of the sweep: every continuous site given the discrete latents (C, pi, z).

    phi, psi and lam are drawn through ONE :func:`~rescam.inference.gamma.log_gamma` call on their
    concatenated shape parameters (the draws of :func:`draw_phi`, :func:`draw_psi` and
    :func:`draw_mu_lam` in one vectorised rejection sampler: fewer ops to compile and run)."""
    pr, s, v = hyper.cfg.priors, hyper.s_max, hyper.vocab_size
    c, pi, z = sites["C"], sites["pi"], sites["z"]
    k = jax.random.split(key, 4)
    d, theta = reference_values(data, pi)
    mu_n, lam_n, a_n, b_n = normal_gamma_posterior(d, pr.distance)
    shapes = jnp.concatenate([
        phi_concentration(data, c, z, s, v, pr.words.beta_R).ravel(),
        psi_concentration(data, z, pr.words.beta_psi, v),
        jnp.reshape(a_n, (1,)).astype(jnp.float32),
    ])
    lg = log_gamma(k[0], shapes)
    phi = _floor(dirichlet_from_log_gamma(lg[: s * v].reshape(s, v)))
    psi = _floor(dirichlet_from_log_gamma(lg[s * v : s * v + v]))
    lam = jnp.exp(lg[-1]) / b_n
    mu = mu_given_lam(k[1], lam, mu_n, lam_n)
    stats = concept_angle_stats(c, theta, s)
    nu = draw_nu(k[2], stats, sites["kappa"], pr.nu)
    kappa, info = mh_kappa(
        k[3], sites["kappa"], nu, stats, hyper.kappa_prior(), step, hyper.cfg.inference.kappa_mh_steps
    )
    f32 = lambda a: jnp.asarray(a, jnp.float32)  # noqa: E731  keep the scan carry's dtypes fixed
    new = dict(sites, mu=f32(mu), lam=f32(lam), nu=f32(nu), kappa=f32(kappa), phi=f32(phi), psi=f32(psi))
    return new, info


def update_discrete(key, data: Data, sites: dict, hyper: Hyper):
    """Steps 5-7 of the sweep, everything with pi summed out until pi is redrawn: nu by the collapsed
    MH move, C by sequential CRP Gibbs with (pi, z) summed out, then pi and z given C."""
    k0, k1, k2, k3 = jax.random.split(key, 4)
    sites = nu_collapsed_mh(k0, data, sites, hyper)
    ref_table = log_reference_table(data, sites["mu"], sites["lam"], sites["nu"], sites["kappa"], hyper.e)
    word_table = log_word_table(data, sites["phi"], sites["psi"])
    marginal = logsumexp(ref_table, axis=1) + logsumexp(word_table, axis=1)
    c = crp_gibbs(k1, sites["C"], marginal, hyper.partition_prior(data.words.shape[0]))
    pi = draw_reference(k2, ref_table, c)
    z = draw_word_position(k3, word_table, c)
    return dict(sites, C=c, pi=pi, z=z)
