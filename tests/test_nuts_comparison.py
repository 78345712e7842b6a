"""ReSCAMGibbs against NUTS on an independent, hand-written marginal model.

Problem: N = 24 scenes, J = 2 candidates, T = 2 words, vocabulary 4, s_max = 2, partition prior
``dirichlet`` (concentration 1). Two well separated concepts (true nu = 1.0 and -1.5 rad, kappa = 20,
12 scenes each) with distinct location words (0 and 1); the other word is 2 or 3. beta^R = beta^psi =
1 here (instead of the paper's 0.1) so that NUTS has no near-boundary simplex geometry to fight; the
comparison is of two samplers of the same posterior, any prior will do.

The NUTS model is written from the paper's equations, not from ``rescam.models``: mixture weights
w ~ Dir(1, 1) kept explicit, mu, lam, nu (``CircularReparam``), kappa, phi, psi continuous, and
C_n, pi_n, z_n summed out analytically in a logsumexp mixture likelihood (``numpyro.factor``).
Integrating w gives exactly ``DirichletPartition`` (Dirichlet-multinomial) for C, so both samplers
target the same marginal posterior of (mu, lam, nu, kappa, phi, psi).

Label alignment (both samplers): in each draw, concept "A" is the label whose nu is circularly closest
to 1.0, "B" the other one.

Tolerance: for each of mu, lam, nu_A, nu_B, kappa_A, kappa_B, both the posterior mean and the
posterior sd must agree to |ours - nuts| <= k sqrt(mcse_ours^2 + mcse_nuts^2), MCSE from
``arviz.mcse`` (method "mean" / "sd", multi-chain ESS-based). Under a correct kernel the difference is
approximately N(0, mcse_ours^2 + mcse_nuts^2), so k = 4 (slow version; 12 comparisons, family-wise
false-alarm ~ 12 * 6e-5 < 1e-3) and k = 5 in the fast version, whose shorter chains give MCSE
estimates that are themselves uncertain by ~10-20% (k = 5 at a 20% underestimate is still 4 sigma).
Seeds are fixed. NUTS must also be healthy (no divergences, r_hat < 1.01 slow / 1.05 fast).
"""

from __future__ import annotations

import math
import time

import arviz as az
import jax
import jax.numpy as jnp
import numpy as np
import numpyro
import numpyro.distributions as dist
import pytest
from jax.scipy.special import logsumexp
from numpyro.infer import MCMC, NUTS, init_to_value
from numpyro.infer.reparam import CircularReparam

from rescam.jaxsetup import configure_jax

configure_jax()

from rescam.inference.kernel import ReSCAMGibbs  # noqa: E402
from rescam.models.rescam import Hyper  # noqa: E402

from _small_problems import small_config  # noqa: E402

N, J, T, V, S = 24, 2, 2, 4, 2
E_MAX = 5.0
NU_TRUE = np.array([1.0, -1.5])
KAPPA_TRUE = 20.0
MU_TRUE, LAM_TRUE = 1.0, 4.0
CONC = 1.0
BETA = 1.0

FAST = dict(nuts_warmup=400, nuts_samples=600, ours_warmup=300, ours_samples=3000, k=5.0, rhat=1.05)
SLOW = dict(nuts_warmup=1000, nuts_samples=10000, ours_warmup=500, ours_samples=60000, k=4.0, rhat=1.01)


def config():
    return small_config(**{
        "model.s_max": S,
        "model.distractor_max_distance": E_MAX,
        "priors.partition.family": "dirichlet",
        "priors.partition.concentration": CONC,
        "priors.words.beta_R": BETA,
        "priors.words.beta_psi": BETA,
    })


def simulate(seed=0):
    rng = np.random.default_rng(seed)
    c = np.repeat(np.arange(S), N // S)
    pi = rng.integers(0, J, N)
    dist_ = rng.uniform(0, E_MAX, (N, J))
    ang = rng.uniform(0, 2 * np.pi, (N, J))
    dist_[np.arange(N), pi] = rng.normal(MU_TRUE, 1 / math.sqrt(LAM_TRUE), N)
    ang[np.arange(N), pi] = np.mod(NU_TRUE[c] + rng.vonmises(0.0, KAPPA_TRUE, N), 2 * np.pi)
    z = rng.integers(0, T, N)
    w = rng.choice([2, 3], size=(N, T))
    w[np.arange(N), z] = c  # location word 0 for concept A, 1 for concept B
    x = np.stack([dist_, ang], -1).astype(np.float32)
    return x, w.astype(np.int32)


# ------------------------------------------------------------------------------------------------
# the independent model
# ------------------------------------------------------------------------------------------------
def log_reference(x, mu, lam, nu, kappa):
    """log p(x_n, pi_n = j | C_n = s) by hand (eqs. 2, 7): N(l | mu, 1/lam) vM(theta | nu_s, kappa_s)
    for the reference j, the uniform density for the other candidate (J = 2: it is 1 - j), and
    1/J -> [N, J, S]."""
    l, t = x[..., 0], x[..., 1]  # [N, J]
    log_norm = -0.5 * jnp.log(2 * jnp.pi / lam) - 0.5 * lam * (l - mu) ** 2  # [N, J]
    log_vm = (kappa * jnp.cos(t[..., None] - nu) - jnp.log(2 * jnp.pi)
              - (jnp.log(jax.scipy.special.i0e(kappa)) + kappa))  # [N, J, S]; log I0 = log i0e + kappa
    log_unif = jnp.where((l >= 0) & (l <= E_MAX), -jnp.log(E_MAX * 2 * jnp.pi), -jnp.inf)  # [N, J]
    return log_norm[..., None] + log_vm + log_unif[:, ::-1, None] - jnp.log(J)


def concept_priors(pr, beta: float, vocab_size: int):
    """The concept-level sites of the hand-written models, from the paper's priors (eqs. 3-6, 11-12)
    with the explicit mixture weights w ~ Dir(CONC) of C: (weights, lam, mu, nu, kappa, phi, psi)."""
    weights = numpyro.sample("weights", dist.Dirichlet(jnp.full(S, CONC)))
    lam = numpyro.sample("lam", dist.Gamma(pr.distance.a0, pr.distance.b0))
    mu = numpyro.sample("mu", dist.Normal(pr.distance.mu0, 1.0 / jnp.sqrt(pr.distance.lambda0 * lam)))
    with numpyro.plate("concepts", S):
        with numpyro.handlers.reparam(config={"nu": CircularReparam()}):
            nu = numpyro.sample("nu", dist.VonMises(pr.nu.loc, pr.nu.concentration))
        kappa = numpyro.sample("kappa", dist.LogNormal(pr.kappa.loc, pr.kappa.scale))
        phi = numpyro.sample("phi", dist.Dirichlet(jnp.full(vocab_size, beta)))
    psi = numpyro.sample("psi", dist.Dirichlet(jnp.full(vocab_size, beta)))
    return weights, lam, mu, nu, kappa, phi, psi


def hand_model(x, w, pr):
    """Paper eqs. (2)-(13) with explicit mixture weights and C, pi, z summed out by hand."""
    weights, lam, mu, nu, kappa, phi, psi = concept_priors(pr, BETA, V)

    log_loc = logsumexp(log_reference(x, mu, lam, nu, kappa), axis=1)  # [N, S]
    # location word at position i from phi_s, the other (T = 2) from psi
    lphi, lpsi = jnp.log(phi), jnp.log(psi)
    word_terms = lphi[:, w].transpose(1, 2, 0) + lpsi[w[:, ::-1]][..., None] - jnp.log(T)  # [N, T, S]
    log_words = logsumexp(word_terms, axis=1)  # [N, S]
    numpyro.factor("mixture", jnp.sum(logsumexp(jnp.log(weights) + log_loc + log_words, axis=1)))


def align(nu, kappa):
    """Per draw: (nu_A, nu_B, kappa_A, kappa_B), A = the label whose nu is closest to NU_TRUE[0]."""
    d = np.abs(np.angle(np.exp(1j * (nu - NU_TRUE[0]))))
    a = np.argmin(d, axis=-1)
    b = 1 - a
    take = lambda arr, i: np.take_along_axis(arr, i[..., None], -1)[..., 0]  # noqa: E731
    return take(nu, a), take(nu, b), take(kappa, a), take(kappa, b)


def summaries(mu, lam, nu, kappa):
    """dict of [chains, draws] arrays of the compared quantities."""
    nu_a, nu_b, k_a, k_b = align(nu, kappa)
    return dict(mu=mu, lam=lam, nu_A=nu_a, nu_B=nu_b, kappa_A=k_a, kappa_B=k_b)


def run_nuts(x, w, cfg, size, seed):
    pr = cfg.priors
    init = init_to_value(values=dict(
        mu=MU_TRUE, lam=LAM_TRUE, kappa=jnp.full(S, KAPPA_TRUE), weights=jnp.full(S, 0.5),
        nu_unwrapped=jnp.asarray(NU_TRUE, jnp.float32),
    ))
    mcmc = MCMC(NUTS(hand_model, init_strategy=init, target_accept_prob=0.9), num_warmup=size["nuts_warmup"],
                num_samples=size["nuts_samples"], num_chains=4, chain_method="vectorized", progress_bar=False)
    mcmc.run(jax.random.PRNGKey(seed), jnp.asarray(x), jnp.asarray(w), pr, extra_fields=("diverging",))
    s = mcmc.get_samples(group_by_chain=True)
    div = int(np.sum(np.asarray(mcmc.get_extra_fields(group_by_chain=True)["diverging"])))
    return summaries(*(np.asarray(s[k], np.float64) for k in ("mu", "lam", "nu", "kappa"))), div


def run_ours(x, w, cfg, size, seed):
    cand_mask, word_mask = jnp.ones((N, J), bool), jnp.ones((N, T), bool)
    mcmc = MCMC(ReSCAMGibbs(), num_warmup=size["ours_warmup"], num_samples=size["ours_samples"], num_chains=4,
                chain_method="vectorized", progress_bar=False)
    mcmc.run(jax.random.PRNGKey(seed), x=jnp.asarray(x), w=jnp.asarray(w), cand_mask=cand_mask, word_mask=word_mask,
             hyper=Hyper(cfg, V), extra_fields=("n_occupied",))
    s = mcmc.get_samples(group_by_chain=True)
    occ = np.asarray(mcmc.get_extra_fields(group_by_chain=True)["n_occupied"])
    return summaries(*(np.asarray(s[k], np.float64) for k in ("mu", "lam", "nu", "kappa"))), occ


def compare(size, seed):
    x, w = simulate(seed=0)
    cfg = config()
    t0 = time.time()
    nuts, div = run_nuts(x, w, cfg, size, seed)
    t1 = time.time()
    ours, occ = run_ours(x, w, cfg, size, seed)
    t2 = time.time()
    print(f"\nNUTS {t1 - t0:.0f}s ({div} divergences), ReSCAMGibbs {t2 - t1:.0f}s; "
          f"ours: fraction of draws with both concepts occupied {np.mean(occ == 2):.4f}")
    assert_agree(ours, nuts, div, size)


def assert_agree(ours: dict, nuts: dict, div: int, size: dict) -> None:
    """Posterior mean and sd of every quantity within size["k"] combined MCSE, and NUTS healthy
    (module docstring); prints the comparison."""
    failures = []
    for name in nuts:
        a, b = ours[name], nuts[name]
        for stat, fn, method in (("mean", np.mean, "mean"), ("sd", np.std, "sd")):
            # float(np.squeeze(.)): ArviZ returns a 1-element array for a bare (chain, draw) array
            mo, mn = (float(np.squeeze(az.mcse(v, method=method))) for v in (a, b))
            diff = fn(a) - fn(b)
            z = diff / math.sqrt(mo**2 + mn**2)
            print(f"  {name:>8} {stat:>4}: ours {fn(a):9.4f} (mcse {mo:.4f}, ess {float(np.squeeze(az.ess(a))):6.0f})  "
                  f"nuts {fn(b):9.4f} (mcse {mn:.4f}, ess {float(np.squeeze(az.ess(b))):6.0f})  z={z:+.2f}")
            if abs(z) > size["k"]:
                failures.append(f"{name} {stat}: z={z:.2f}")
    rhat = {k: float(np.squeeze(az.rhat(v))) for k, v in nuts.items()}
    print("  NUTS r_hat:", {k: round(v, 4) for k, v in rhat.items()})
    assert div == 0, f"NUTS had {div} divergences: reference not trustworthy"
    assert max(rhat.values()) < size["rhat"], rhat
    assert not failures, failures


def test_nuts_comparison_fast():
    """4 x 600 NUTS draws, 4 x 3000 Gibbs sweeps; tolerance 5 combined MCSE (see module docstring)."""
    compare(FAST, seed=1)


@pytest.mark.slow
def test_nuts_comparison_slow():
    """4 x 10000 NUTS draws, 4 x 60000 Gibbs sweeps; tolerance 4 combined MCSE."""
    compare(SLOW, seed=2)
