"""The C update alone against the exact labelled posterior p(C | params, data), by enumeration.

N = 4 scenes, S_max = 3 labels: all 3**4 = 81 labellings. Every continuous site is FIXED (also the
parameters of slots that happen to be empty), and only ``crp_gibbs`` is applied, with the marginal
table built exactly as ``update_discrete`` builds it (logsumexp of ``log_reference_table`` over
candidates + logsumexp of ``log_word_table`` over positions). Its stationary law must be

    p(C | params, x, w)  oc  p(C) prod_n p(x_n, w_n | C_n, params),

which the test computes independently from ``numpyro.infer.util.log_density(rescam_model, ...)`` at
every (C, pi, z) (81 * 2**4 * 2**4 points), pi and z summed out by logsumexp.

Sampling: M = 40000 independent chains, all started at C = (0, 0, 0, 0) and run for K sweeps; the
final labellings are iid draws from (start) P^K. K is justified in the test: the exact transition
matrix of a sequential scan (built from the exact target, independently of ``crp_gibbs``) gives
TV((start) P^K, target) < 1e-4, far below what M = 40000 draws can resolve (about sqrt(81 / M) / 2 ~ 0.02).

Test: Pearson chi-square over the 81 cells (cells with expected count < 5 pooled), level 0.001.
The seed is fixed, so the result is deterministic; the small level means that a correct kernel would
fail for only one seed in a thousand, while the power against real errors stays essentially 1: the
quick negative control below (empty-slot weight alpha instead of alpha / #empty) is rejected with
p < 1e-10.
"""

from __future__ import annotations

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.scipy.special import logsumexp as jlogsumexp
from scipy import special

from rescam.jaxsetup import configure_jax

configure_jax()

from rescam.inference import conditionals as cond  # noqa: E402
from rescam.models.distributions import ChineseRestaurantProcess  # noqa: E402
from rescam.models.rescam import Hyper  # noqa: E402

from _small_problems import (  # noqa: E402
    LATENTS,
    chi2_gof,
    enumerate_labellings,
    labelling_index,
    log_joint,
    partition_hyper,
)

N, S, J, T, V = 4, 3, 2, 2, 3
M_CHAINS = 40000
K_SWEEPS = 25
LEVEL = 1e-3


def _hyper(family: str) -> Hyper:
    return partition_hyper(family, S, V, alpha=1.0, concentration=0.5)


@pytest.fixture(scope="module")
def problem():
    """Fixed data and parameters chosen so that the posterior over C is spread (every labelling has
    an expected count >= a few) but far from the prior: the likelihood matters."""
    rng = np.random.default_rng(2024)
    e = 5.0
    dist_ = rng.uniform(0.5, 3.0, (N, J)).astype(np.float32)
    ang = np.array([[0.2, 3.0], [0.4, 5.0], [2.9, 1.0], [3.3, 4.4]], np.float32)
    x = np.stack([dist_, ang], -1)
    w = np.array([[0, 2], [0, 1], [1, 2], [1, 0]], np.int32)
    params = dict(
        mu=np.float32(1.5),
        lam=np.float32(1.0),
        nu=np.array([0.3, 3.0, -1.5], np.float32),
        kappa=np.array([1.5, 1.0, 0.5], np.float32),
        phi=np.array([[0.6, 0.2, 0.2], [0.2, 0.6, 0.2], [0.3, 0.3, 0.4]], np.float32),
        psi=np.array([0.3, 0.3, 0.4], np.float32),
    )
    cand_mask = np.ones((N, J), bool)
    word_mask = np.ones((N, T), bool)
    data = cond.Data(jnp.asarray(x[..., 0]), jnp.asarray(x[..., 1]), jnp.asarray(cand_mask), jnp.asarray(w),
                     jnp.asarray(word_mask))
    assert np.all(dist_ <= e)
    return dict(x=x, w=w, params=params, cand_mask=cand_mask, word_mask=word_mask, data=data)


def exact_target(problem, hyper) -> np.ndarray:
    """p(C | params, data) over the 81 labellings, from the model's log joint (pi, z enumerated)."""
    labs = enumerate_labellings(N, S)
    pis = np.array(list(itertools.product(range(J), repeat=N)), np.int32)
    zs = np.array(list(itertools.product(range(T), repeat=N)), np.int32)
    grid_c, grid_pi, grid_z = (a.reshape(-1, N) for a in np.broadcast_arrays(
        labs[:, None, None, :], pis[None, :, None, :], zs[None, None, :, :]))
    nb = grid_c.shape[0]
    batch = {k: jnp.broadcast_to(jnp.asarray(v), (nb,) + np.shape(v)) for k, v in problem["params"].items()}
    batch.update(C=jnp.asarray(grid_c), pi=jnp.asarray(grid_pi), z=jnp.asarray(grid_z))
    x, w = jnp.asarray(problem["x"]), jnp.asarray(problem["w"])
    cm, wm = jnp.asarray(problem["cand_mask"]), jnp.asarray(problem["word_mask"])
    lj = jax.jit(jax.vmap(lambda s: log_joint(s, x, w, cm, wm, hyper)))({k: batch[k] for k in LATENTS})
    lj = np.asarray(lj, np.float64).reshape(len(labs), -1)
    lp = special.logsumexp(lj, axis=1)
    return np.exp(lp - special.logsumexp(lp))


def sequential_scan_tv(target: np.ndarray, start: int, sweeps: int) -> float:
    """TV distance to ``target`` after ``sweeps`` exact sequential-scan Gibbs sweeps (n = 0..N-1) from
    the labelling ``start``; each site update is the exact conditional of ``target``."""
    labs = enumerate_labellings(N, S)
    size = len(labs)
    p = np.zeros(size)
    p[start] = 1.0
    mats = []
    for n in range(N):
        m = np.zeros((size, size))
        for a in range(size):
            alts = np.repeat(labs[a][None], S, 0)
            alts[:, n] = np.arange(S)
            idx = labelling_index(alts, S)
            m[a, idx] = target[idx] / target[idx].sum()
        mats.append(m)
    sweep = np.linalg.multi_dot(mats)
    for _ in range(sweeps):
        p = p @ sweep
    return 0.5 * float(np.abs(p - target).sum())


def run_c_chains(problem, prior, key, sweeps=K_SWEEPS, chains=M_CHAINS) -> np.ndarray:
    """Final labellings of ``chains`` independent C-only chains (crp_gibbs, marginal as in update_discrete)."""
    p = problem["params"]
    ref = cond.log_reference_table(problem["data"], p["mu"], p["lam"], p["nu"], p["kappa"], 5.0)
    word = cond.log_word_table(problem["data"], p["phi"], p["psi"])
    marginal = jlogsumexp(ref, axis=1) + jlogsumexp(word, axis=1)

    def chain(k):
        def body(c, kk):
            return cond.crp_gibbs(kk, c, marginal, prior), None

        c, _ = jax.lax.scan(body, jnp.zeros(N, jnp.int32), jax.random.split(k, sweeps))
        return c

    return np.asarray(jax.jit(jax.vmap(chain))(jax.random.split(key, chains)))


class _CRPNoEmptyShare(ChineseRestaurantProcess):
    """Negative control: every empty slot gets the full alpha (forgets to share it among empty slots)."""

    def seat_log_weights(self, counts):
        occupied = counts > 0
        return jnp.where(occupied, jnp.log(jnp.maximum(counts, 1)), jnp.log(self.alpha))


@pytest.mark.parametrize("family", ["crp", "dirichlet"])
def test_c_update_matches_exact_posterior(problem, family):
    hyper = _hyper(family)
    target = exact_target(problem, hyper)
    assert target.min() * M_CHAINS > 3, "problem too peaked for the chi-square"
    tv = sequential_scan_tv(target, start=0, sweeps=K_SWEEPS)
    assert tv < 1e-4, f"K={K_SWEEPS} sweeps leave TV={tv:.2e} from the target"
    draws = run_c_chains(problem, hyper.partition_prior(N), jax.random.PRNGKey(17 if family == "crp" else 18))
    counts = np.bincount(labelling_index(draws, S), minlength=S**N)
    res = chi2_gof(counts, target)
    print(f"\n{family}: chi2={res.statistic:.1f} dof={res.dof} p={res.pvalue:.4f} max|z|={res.max_abs_z:.2f} "
          f"TV(P^K)={tv:.1e} min target={target.min():.2e}")
    assert res.pvalue > LEVEL, res


def test_negative_control_wrong_empty_slot_weight_is_rejected(problem):
    """Power: sharing alpha wrongly among empty slots (alpha each) must be rejected at level 0.001."""
    hyper = _hyper("crp")
    target = exact_target(problem, hyper)
    draws = run_c_chains(problem, _CRPNoEmptyShare(1.0, N, S), jax.random.PRNGKey(17))
    res = chi2_gof(np.bincount(labelling_index(draws, S), minlength=S**N), target)
    print(f"\nbroken CRP weights: chi2={res.statistic:.1f} dof={res.dof} p={res.pvalue:.2e}")
    assert res.pvalue < LEVEL, res


# ------------------------------------------------------------------------------------------------
# the partition priors' sample() against their log_prob()
# ------------------------------------------------------------------------------------------------
PRIOR_DRAWS = 100000


def _prior_gof(prior, draws):
    lp = np.asarray(prior.log_prob(jnp.asarray(enumerate_labellings(N, S))), np.float64)
    probs = np.exp(lp - special.logsumexp(lp))
    return chi2_gof(np.bincount(labelling_index(draws, S), minlength=S**N), probs)


def test_dirichlet_partition_sample_matches_log_prob():
    prior = _hyper("dirichlet").partition_prior(N)
    draws = np.asarray(prior.sample(jax.random.PRNGKey(0), (PRIOR_DRAWS,)))
    res = _prior_gof(prior, draws)
    assert res.pvalue > LEVEL, res


def test_crp_sample_matches_log_prob():
    """With N > s_max the truncation binds; sample() rejects draws the untruncated CRP would have
    seated at a new table when every slot is full, so it draws exactly from log_prob."""
    prior = _hyper("crp").partition_prior(N)
    draws = np.asarray(prior.sample(jax.random.PRNGKey(0), (PRIOR_DRAWS,)))
    res = _prior_gof(prior, draws)
    assert res.pvalue > LEVEL, res
