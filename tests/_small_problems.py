"""Shared helpers for the statistical tests of the ReSCAM kernel (conditionals, exact CRP, SBC, NUTS).

Nothing here is a test. Everything stochastic takes an explicit key / seed.

* small configs and masks (:func:`small_config`, :func:`full_masks`),
* the model's log joint at given sites (:func:`log_joint`), vmappable,
* goodness-of-fit: :func:`chi2_gof` (multinomial counts vs exact probabilities, small cells pooled),
* SBC (Talts et al. 2018): :func:`sbc_ranks` (rank with randomised ties), :func:`rank_uniformity`
  (chi-square and KS of the ranks), :func:`sbc_report` (several statistics, Bonferroni),
* :func:`make_sbc_runner` - one compiled program that runs the kernel on R simulated data sets at once
  (``jax.vmap`` over replications of ``kernel.init`` / ``kernel.sample``; one chain per replication).

The prior simulation, log joint, true statistics and SBC runner default to ``rescam_model`` and
:func:`sbc_statistics`; ``model`` / ``latents`` / ``extra`` (names of further per-replication
model keyword arguments, e.g. ReSCAM+O's ``category``) / ``statistics`` let another model of the
same masks and data (x, w) reuse them (tests/test_sbc_o.py). The defaults run exactly the programs
they ran before these arguments existed.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from numpyro.infer.util import log_density
from scipy import stats

from rescam.config import load_config
from rescam.models.rescam import SITES, Hyper, rescam_model

LATENTS = SITES  # mu, lam, nu, kappa, phi, psi, C, pi, z


# ------------------------------------------------------------------------------------------------
# problems
# ------------------------------------------------------------------------------------------------
def small_config(**overrides):
    """The paper's defaults with dotted ``overrides`` (e.g. ``{"model.s_max": 6}``)."""
    return load_config(overrides=dict(overrides))


def partition_hyper(family: str, s_max: int, vocab_size: int, alpha: float, concentration: float, **extra):
    """Hyper of a small problem with the ``crp`` (``alpha``) or ``dirichlet`` (``concentration``)
    partition prior; ``extra`` are further dotted config overrides."""
    over = {"model.s_max": s_max, "priors.partition.family": family, **extra}
    if family == "crp":
        over["priors.partition.alpha"] = alpha
    else:
        over["priors.partition.concentration"] = concentration
    return Hyper(small_config(**over), vocab_size)


def full_masks(n: int, j: int, t: int):
    return jnp.ones((n, j), bool), jnp.ones((n, t), bool)


def model_kwargs(x, w, cand_mask, word_mask, hyper: Hyper, **extra) -> dict:
    return dict(x=x, w=w, cand_mask=cand_mask, word_mask=word_mask, hyper=hyper, **extra)


def log_joint(sites: dict, x, w, cand_mask, word_mask, hyper: Hyper, model=rescam_model, latents=LATENTS,
              **extra):
    """log p(x, w, sites) of ``model`` (default ``rescam_model``; numpyro.infer.util.log_density) at the
    ``latents`` of ``sites``; ``extra`` are further model keyword arguments (observed covariates). Vmappable."""
    params = {k: sites[k] for k in latents}
    return log_density(model, (), model_kwargs(x, w, cand_mask, word_mask, hyper, **extra), params)[0]


def enumerate_labellings(n: int, s: int) -> np.ndarray:
    """All s**n labellings C in {0..s-1}^n, lexicographic (C[0] most significant) -> [s**n, n]."""
    return np.array(list(itertools.product(range(s), repeat=n)), dtype=np.int32)


def labelling_index(c: np.ndarray, s: int) -> np.ndarray:
    """Index of each labelling (rows of ``c``) in :func:`enumerate_labellings` order."""
    c = np.asarray(c)
    n = c.shape[-1]
    return (c * (s ** np.arange(n - 1, -1, -1))).sum(-1)


# ------------------------------------------------------------------------------------------------
# goodness of fit
# ------------------------------------------------------------------------------------------------
@dataclass
class GofResult:
    statistic: float
    dof: int
    pvalue: float
    max_abs_z: float  # largest |observed - expected| / sqrt(expected) over the pooled cells


def chi2_gof(counts, probs, min_expected: float = 5.0) -> GofResult:
    """Pearson chi-square of multinomial ``counts`` against exact ``probs``.

    Cells are sorted by expected count and the smallest are pooled into one cell until it reaches
    ``min_expected`` (the usual validity condition of the chi-square approximation)."""
    counts = np.asarray(counts, float)
    probs = np.asarray(probs, float)
    probs = probs / probs.sum()
    n = counts.sum()
    exp = n * probs
    order = np.argsort(exp)
    exp, counts = exp[order], counts[order]
    cum = np.cumsum(exp)
    k = int(np.searchsorted(cum, min_expected))  # cells 0..k pooled
    k = min(k, len(exp) - 2)
    if k > 0:
        exp = np.concatenate([[exp[: k + 1].sum()], exp[k + 1 :]])
        counts = np.concatenate([[counts[: k + 1].sum()], counts[k + 1 :]])
    stat = float(np.sum((counts - exp) ** 2 / exp))
    dof = len(exp) - 1
    return GofResult(stat, dof, float(stats.chi2.sf(stat, dof)), float(np.max(np.abs(counts - exp) / np.sqrt(exp))))


# ------------------------------------------------------------------------------------------------
# SBC
# ------------------------------------------------------------------------------------------------
def sbc_ranks(true, draws, rng: np.random.Generator) -> np.ndarray:
    """Rank of ``true`` [R] among ``draws`` [R, L]: #(draws < true) plus a uniform share of the ties.

    Under a correct sampler (and draws exchangeable with the truth) the rank is uniform on {0..L}; the
    random tie-break keeps that true for discrete statistics (Talts et al. 2018, section 4.1)."""
    true = np.asarray(true, np.float64)[:, None]
    draws = np.asarray(draws, np.float64)
    less = np.sum(draws < true, axis=1)
    ties = np.sum(draws == true, axis=1)
    return less + rng.integers(0, ties + 1)


@dataclass
class UniformityResult:
    name: str
    hist: np.ndarray
    chi2: float
    pvalue: float  # chi-square of the binned ranks
    ks_pvalue: float  # KS of (rank + U) / (L + 1) against U(0, 1) (exact uniform under the null)


def rank_uniformity(ranks, num_draws: int, bins: int, rng: np.random.Generator, name: str = "") -> UniformityResult:
    """Chi-square test that ranks in {0..num_draws} are uniform, with ``bins`` equal bins
    (``(num_draws + 1) % bins == 0`` so every bin holds the same number of rank values), and a KS test
    on the jittered ranks."""
    ranks = np.asarray(ranks)
    if (num_draws + 1) % bins:
        raise ValueError("num_draws + 1 must be a multiple of bins")
    hist = np.bincount(ranks * bins // (num_draws + 1), minlength=bins)
    res = stats.chisquare(hist)
    u = (ranks + rng.uniform(size=ranks.shape)) / (num_draws + 1)
    ks = stats.kstest(u, "uniform").pvalue
    return UniformityResult(name, hist, float(res.statistic), float(res.pvalue), float(ks))


def sbc_report(true: dict, draws: dict, num_draws: int, bins: int, seed: int = 0) -> list[UniformityResult]:
    rng = np.random.default_rng(seed)
    return [rank_uniformity(sbc_ranks(true[k], draws[k], rng), num_draws, bins, rng, k) for k in true]


def format_report(results: list[UniformityResult]) -> str:
    return "\n".join(
        f"  {r.name:>10}: chi2={r.chi2:7.2f} p={r.pvalue:.4f} ks_p={r.ks_pvalue:.4f} hist={r.hist.tolist()}"
        for r in results
    )


# ------------------------------------------------------------------------------------------------
# prior simulation
# ------------------------------------------------------------------------------------------------
def simulate_prior(key, hyper: Hyper, cand_mask, word_mask, num: int, model=rescam_model):
    """``num`` draws of all sites and data (x, w) from ``model``'s prior (default ``rescam_model``) via
    ``numpyro.infer.Predictive`` (jitted so the persistent cache keeps it). The truncated CRP's
    ``sample`` is exact (rejection inside it), see test_crp_exact.py."""
    from numpyro.infer import Predictive

    @jax.jit
    def sim(k):
        return Predictive(model, num_samples=num)(k, cand_mask=cand_mask, word_mask=word_mask, hyper=hyper)

    return {k: np.asarray(v) for k, v in sim(key).items()}


# ------------------------------------------------------------------------------------------------
# SBC statistics (label-invariant functions of the state and the data)
# ------------------------------------------------------------------------------------------------
def sbc_statistics(sites: dict, log_joint_value, w, s_max: int) -> dict:
    """Statistics of one state (jnp, one replication): invariant under relabelling the concepts.

    mu, lam; nu, kappa, phi[., w_00] of the concept of scene 0; psi[0]; whether scenes 0 and 1 share a
    concept; the number of occupied concepts; the log joint."""
    c = sites["C"]
    c0 = c[0]
    return dict(
        mu=sites["mu"],
        lam=sites["lam"],
        nu_c0=sites["nu"][c0],
        kappa_c0=sites["kappa"][c0],
        phi_c0_w00=sites["phi"][c0, w[0, 0]],
        psi_0=sites["psi"][0],
        same_01=(c[0] == c[1]).astype(jnp.float32),
        n_occupied=jnp.sum(jnp.zeros(s_max, jnp.int32).at[c].add(1) > 0).astype(jnp.float32),
        log_joint=log_joint_value,
    )


def default_statistics(sites: dict, log_joint_value, data: dict, hyper: Hyper) -> dict:
    """:func:`sbc_statistics` in the form ``true_statistics`` / ``make_sbc_runner`` call a statistics
    function: ``data`` holds ``w`` and the ``extra`` model keyword arguments of one replication."""
    return sbc_statistics(sites, log_joint_value, data["w"], hyper.s_max)


def true_statistics(prior: dict, hyper: Hyper, cand_mask, word_mask, *, model=rescam_model, latents=LATENTS,
                    extra: tuple = (), statistics=default_statistics) -> dict:
    """``statistics`` of every prior draw (``prior`` as from :func:`simulate_prior`, plus the ``extra``
    model keyword arguments of each replication, [R, ...])."""
    def lj_one(s, x, w, *ev):
        return log_joint(s, x, w, cand_mask, word_mask, hyper, model, latents, **dict(zip(extra, ev)))

    ev = [jnp.asarray(prior[k]) for k in extra]
    lj = jax.jit(jax.vmap(lj_one))({k: prior[k] for k in latents}, prior["x"], prior["w"], *ev)

    def one(s, l, w, *ev):
        return statistics(s, l, dict(w=w, **dict(zip(extra, ev))), hyper)

    out = jax.vmap(one)({k: jnp.asarray(prior[k]) for k in latents}, lj, jnp.asarray(prior["w"]), *ev)
    return {k: np.asarray(v) for k, v in out.items()}


def make_sbc_runner(kernel, hyper: Hyper, cand_mask, word_mask, num_warmup: int, num_draws: int, thin: int,
                    *, extra: tuple = (), statistics=default_statistics, from_truth: bool = False):
    """A jitted f(keys [R], x [R, N, J, 2], w [R, N, T], *extra values [R, ...]) -> dict of
    [R, num_draws] statistics: per replication one chain of ``kernel`` (init, ``num_warmup`` sweeps with
    step adaptation, then ``num_draws`` draws kept every ``thin`` sweeps); also returns the kappa
    acceptance rate [R, L]. ``extra`` names further model keyword arguments (e.g. ``("category",)``).

    ``from_truth``: f takes one more argument, the true sites {name: [R, ...]}, and each chain starts
    there instead of at ``init``'s draw. With ``num_warmup = 0`` the chain is then a fixed kernel
    started at a posterior draw: if it keeps the posterior, every kept draw is a posterior draw too,
    and a wrong conditional shows as drift away from the truth. The ranks are exactly uniform only
    if the chain also mixes locally within the thinning (a slow random walk pushes the start's rank
    towards a U, the arcsine law), so a pass says the conditionals are right and the local mixing
    adequate, whatever the chain does between distant modes."""

    def run_one(key, x, w, *ev):
        if from_truth:
            *ev, start = ev
        named = dict(zip(extra, ev))
        kw = model_kwargs(x, w, cand_mask, word_mask, hyper, **named)
        state = kernel.init(key, num_warmup, None, (), kw)
        if from_truth:
            state = state._replace(sites={k: start[k].astype(v.dtype) if k in start else v
                                          for k, v in state.sites.items()})
        state = lax.fori_loop(0, num_warmup, lambda i, s: kernel.sample(s, (), kw), state)

        def draw(state, _):
            state = lax.fori_loop(0, thin, lambda i, s: kernel.sample(s, (), kw), state)
            out = statistics(state.sites, state.log_joint, dict(w=w, **named), hyper)
            out["accept_prob"] = state.accept_prob
            return state, out

        _, out = lax.scan(draw, state, None, length=num_draws)
        return out

    return jax.jit(jax.vmap(run_one))


def finish_sbc(true: dict, out: dict, size: dict, seed: int, skip=()) -> tuple[list[UniformityResult], float]:
    """Rank report of an SBC run (statistics in ``skip`` left out) and its mean kappa acceptance."""
    out = {k: np.asarray(v) for k, v in out.items()}
    true = {k: v for k, v in true.items() if k not in skip}
    return sbc_report(true, out, size["draws"], size["bins"], seed=seed), float(out["accept_prob"].mean())


def assert_calibrated(results, seconds: float, acc: float, label: str, family_level: float = 0.01) -> None:
    """Every statistic's rank histogram uniform at ``family_level`` / #statistics (Bonferroni)."""
    level = family_level / len(results)
    print(f"\nSBC {label}: {seconds:.0f}s, kappa acceptance {acc:.2f}, per-statistic level {level:.4f}\n"
          + format_report(results))
    bad = [r.name for r in results if r.pvalue < level]
    assert not bad, f"ranks not uniform for {bad}"
