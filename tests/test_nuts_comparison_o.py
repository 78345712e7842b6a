"""ReSCAMOGibbs against NUTS on an independent, hand-written marginal ReSCAM+O model (eqs. 17-23),
in the style of test_nuts_comparison.py (ReSCAM's).

Problem: N = 24 scenes, J = 2 candidates, T = 3 words, vocabulary 5, s_max = 2 with the
``dirichlet`` partition prior (concentration 1), K = 2 object categories, omega learned (Dir(1, 1)
rows). Two concepts (nu = 1.0 and -1.5 rad, kappa = 20, 12 scenes each) with location words 0 and
1; each scene's object category is random, its object word 2 (category 0) or 3 (category 1); the
third word is 2, 3 or 4 at random, so an object word can also stand where psi's word does. The
reference's recognition result is its category with probability 0.9; the other candidate's is
random. All Dirichlet concentrations are 1 (instead of the paper's 0.1 and alpha^O = 1), so that NUTS
has no near-boundary simplex geometry to fight; the comparison is of two samplers of one posterior.

The NUTS model is written from the paper's equations, not from ``rescam.models``: mixture weights
w ~ Dir(1, 1) kept explicit; mu, lam, nu (``CircularReparam``), kappa, phi, psi, nu^O, phi^O and omega
continuous; C_n, pi_n, C^O_n and (z^R_n, z^O_n) summed out by hand in one logsumexp per scene
(``numpyro.factor``). Integrating w gives exactly ``DirichletPartition`` for C, so both samplers
target the same marginal posterior of the continuous sites.

Label alignment (both samplers, per draw): concept "A" is the label whose nu is circularly closest
to 1.0; object category "X" is the label whose phi^O puts more mass on word 2 (the object
categories are only identified up to a permutation with learned omega).

Compared: mu, lam, nu_A, nu_B, kappa_A, kappa_B, phi^O_X(2), nu^O_X and omega_X(0) (the chance that
an object of category X is recognised as category 0): posterior mean and sd,
|ours - nuts| <= 4 sqrt(mcse_ours^2 + mcse_nuts^2) (MCSE from ``arviz.mcse``): under a correct kernel
each difference is about N(0, mcse_ours^2 + mcse_nuts^2), so the 18 comparisons have a family-wise
false-alarm rate of about 18 x 6e-5 ~ 1e-3. The seed is fixed. NUTS must be healthy (no
divergences, r_hat < 1.01). The test runs ReSCAMOGibbs as configured by default, so with the
role-exchange moves.
"""

from __future__ import annotations

import itertools
import math
import time

import jax
import jax.numpy as jnp
import numpy as np
import numpyro
import numpyro.distributions as dist
import pytest
from jax.scipy.special import logsumexp
from numpyro.infer import MCMC, NUTS, init_to_value

from rescam.jaxsetup import configure_jax

configure_jax()

from rescam.inference.kernel_o import ReSCAMOGibbs  # noqa: E402
from rescam.models.rescam import Hyper  # noqa: E402

from _small_problems import small_config  # noqa: E402
from test_nuts_comparison import (E_MAX, KAPPA_TRUE, LAM_TRUE, MU_TRUE, NU_TRUE, align,  # noqa: E402
                                  assert_agree, concept_priors, log_reference)

N, J, T, V, S, K = 24, 2, 3, 5, 2, 2
CONC = 1.0
OMEGA_TRUE = 0.9

SIZE = dict(nuts_warmup=1000, nuts_samples=10000, ours_warmup=500, ours_samples=60000, k=4.0, rhat=1.01)


def config():
    return small_config(**{
        "model.s_max": S, "model.distractor_max_distance": E_MAX,
        "priors.partition.family": "dirichlet", "priors.partition.concentration": CONC,
        "priors.words.beta_R": CONC, "priors.words.beta_psi": CONC,
        "priors.objects.categories": K, "priors.objects.alpha_O": CONC, "priors.objects.beta_O": CONC,
        "priors.objects.omega": CONC,
    })


def simulate(seed=0):
    rng = np.random.default_rng(seed)
    c = np.repeat(np.arange(S), N // S)
    c_o = rng.integers(0, K, N)
    pi = rng.integers(0, J, N)
    dist_ = rng.uniform(0, E_MAX, (N, J))
    ang = rng.uniform(0, 2 * np.pi, (N, J))
    dist_[np.arange(N), pi] = rng.normal(MU_TRUE, 1 / math.sqrt(LAM_TRUE), N)
    ang[np.arange(N), pi] = np.mod(NU_TRUE[c] + rng.vonmises(0.0, KAPPA_TRUE, N), 2 * np.pi)
    w = np.empty((N, T), np.int64)
    for n in range(N):
        z, z_o = rng.choice(T, 2, replace=False)
        w[n] = rng.choice([2, 3, 4])
        w[n, z], w[n, z_o] = c[n], 2 + c_o[n]
    category = rng.integers(0, K, (N, J))
    right = rng.random(N) < OMEGA_TRUE
    category[np.arange(N), pi] = np.where(right, c_o, 1 - c_o)
    x = np.stack([dist_, ang], -1).astype(np.float32)
    return x, w.astype(np.int32), category.astype(np.int32)


# ------------------------------------------------------------------------------------------------
# the independent model
# ------------------------------------------------------------------------------------------------
PAIRS = [(i, j, 3 - i - j) for i, j in itertools.permutations(range(T), 2)]  # (z^R, z^O, the other)


def hand_model(x, w, category, pr):
    """Paper eqs. (2)-(13), (17)-(23) with explicit mixture weights and every per-scene latent summed
    out by hand."""
    weights, lam, mu, nu, kappa, phi, psi = concept_priors(pr, CONC, V)
    nu_o = numpyro.sample("nu_O", dist.Dirichlet(jnp.full(K, CONC)))
    with numpyro.plate("categories", K):
        phi_o = numpyro.sample("phi_O", dist.Dirichlet(jnp.full(V, CONC)))
        omega = numpyro.sample("omega", dist.Dirichlet(jnp.full(K, CONC)))

    log_ref = log_reference(x, mu, lam, nu, kappa)                                  # [N, J, S]
    # eq. (17): the recognition result of the reference candidate j, for each category k
    log_obj = jnp.log(nu_o) + jnp.log(omega.T[category])                           # [N, J, K]
    log_scene = logsumexp(log_ref[..., :, None] + log_obj[..., None, :], axis=1)   # [N, S, K]
    lphi, lpho, lpsi = jnp.log(phi), jnp.log(phi_o), jnp.log(psi)
    pair_terms = jnp.stack([lphi[:, w[:, i]].T[:, :, None] + lpho[:, w[:, j]].T[:, None, :]
                            + lpsi[w[:, o]][:, None, None] for i, j, o in PAIRS])  # [6, N, S, K]
    log_words = logsumexp(pair_terms, axis=0) - jnp.log(len(PAIRS))
    per_scene = logsumexp(jnp.log(weights)[None, :, None] + log_scene + log_words, axis=(1, 2))
    numpyro.factor("mixture", jnp.sum(per_scene))


def summaries(s: dict) -> dict:
    """dict of [chains, draws] arrays of the compared quantities (module docstring)."""
    nu_a, nu_b, k_a, k_b = align(s["nu"], s["kappa"])
    x = np.argmax(s["phi_O"][..., 2], axis=-1)                                    # [chains, draws]
    take = lambda arr: np.take_along_axis(arr, x[..., None], -1)[..., 0]  # noqa: E731
    return dict(mu=s["mu"], lam=s["lam"], nu_A=nu_a, nu_B=nu_b, kappa_A=k_a, kappa_B=k_b,
                phi_O_X2=take(s["phi_O"][..., 2]), nu_O_X=take(s["nu_O"]), omega_X0=take(s["omega"][..., 0]))


def run_nuts(x, w, category, cfg, size, seed):
    init = init_to_value(values=dict(mu=MU_TRUE, lam=LAM_TRUE, kappa=jnp.full(S, KAPPA_TRUE),
                                     weights=jnp.full(S, 0.5), nu_unwrapped=jnp.asarray(NU_TRUE, jnp.float32)))
    mcmc = MCMC(NUTS(hand_model, init_strategy=init, target_accept_prob=0.9), num_warmup=size["nuts_warmup"],
                num_samples=size["nuts_samples"], num_chains=4, chain_method="vectorized", progress_bar=False)
    mcmc.run(jax.random.PRNGKey(seed), jnp.asarray(x), jnp.asarray(w), jnp.asarray(category), cfg.priors,
             extra_fields=("diverging",))
    s = {k: np.asarray(v, np.float64) for k, v in mcmc.get_samples(group_by_chain=True).items()}
    div = int(np.sum(np.asarray(mcmc.get_extra_fields(group_by_chain=True)["diverging"])))
    return summaries(s), div


def run_ours(x, w, category, cfg, size, seed):
    mcmc = MCMC(ReSCAMOGibbs(), num_warmup=size["ours_warmup"], num_samples=size["ours_samples"], num_chains=4,
                chain_method="vectorized", progress_bar=False)
    mcmc.run(jax.random.PRNGKey(seed), x=jnp.asarray(x), w=jnp.asarray(w), cand_mask=jnp.ones((N, J), bool),
             word_mask=jnp.ones((N, T), bool), category=jnp.asarray(category), hyper=Hyper(cfg, V))
    s = {k: np.asarray(v, np.float64) for k, v in mcmc.get_samples(group_by_chain=True).items()}
    return summaries(s)


def compare(size, seed):
    x, w, category = simulate(seed=0)
    cfg = config()
    t0 = time.time()
    nuts, div = run_nuts(x, w, category, cfg, size, seed)
    t1 = time.time()
    ours = run_ours(x, w, category, cfg, size, seed)
    print(f"\nNUTS {t1 - t0:.0f}s ({div} divergences), ReSCAMOGibbs {time.time() - t1:.0f}s")
    assert_agree(ours, nuts, div, size)


@pytest.mark.slow
def test_nuts_comparison_o():
    """4 x 10000 NUTS draws, 4 x 60000 Gibbs sweeps; tolerance 4 combined MCSE (module docstring).
    Slow-marked only: about 150 s, most of it compilation and NUTS (2026-12-21: every |z| <= 2.33,
    nu_O_X's mean; a 4 x 600 / 4 x 3000 run gave every |z| <= 3.02)."""
    compare(SIZE, seed=2)
