"""The NumPyro model (eqs. 1-14), its custom distributions, and the kernel's agreement with it."""

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from numpyro.infer import MCMC, Predictive
from numpyro.infer.util import log_density

from rescam.config import load_config
from rescam.inference.kernel import ReSCAMGibbs
from rescam.models.distributions import ChineseRestaurantProcess, DirichletPartition
from rescam.models.rescam import SITES, Hyper, rescam_model

N, J, T, V = 12, 3, 3, 5


def masks():
    cand = jnp.ones((N, J), bool).at[:4, 2].set(False)  # scenes with J_n = 2 and 3
    words = jnp.ones((N, T), bool).at[::3, 2].set(False)
    return cand, words


@pytest.fixture(scope="module")
def prior_draws():
    cand, wm = masks()
    hyper = Hyper(load_config(), V)
    pred = Predictive(rescam_model, num_samples=50)(jax.random.PRNGKey(0), cand_mask=cand,
                                                       word_mask=wm, hyper=hyper)
    return pred, hyper


def test_prior_predictive_has_every_site_with_its_shape(prior_draws):
    pred, hyper = prior_draws
    s = hyper.s_max
    expected = {"mu": (), "lam": (), "nu": (s,), "kappa": (s,), "phi": (s, V), "psi": (V,),
                "C": (N,), "pi": (N,), "z": (N,), "x": (N, J, 2), "w": (N, T)}
    assert {k: v.shape[1:] for k, v in pred.items()} == expected


def test_prior_predictive_respects_masks(prior_draws):
    pred, _ = prior_draws
    cand, wm = masks()
    assert np.all(np.asarray(pred["pi"])[:, :4] < 2)  # J_n = 2 scenes never pick candidate 2
    assert np.all(np.asarray(pred["x"])[:, :4, 2] == 0)
    assert np.all(np.asarray(pred["z"])[:, ::3] < 2)  # z stays on real words
    assert np.all(np.asarray(pred["w"])[:, ::3, 2] == 0)


def test_reference_candidate_follows_the_concept(prior_draws):
    pred, _ = prior_draws
    x, pi, c = (np.asarray(pred[k]) for k in ("x", "pi", "C"))
    nu, mu = np.asarray(pred["nu"]), np.asarray(pred["mu"])
    d = np.take_along_axis(x[..., 0], pi[..., None], 2)[..., 0]
    # the reference distance is N(mu, 1/lam) with lam ~ Gamma(1, 1): centred on mu, not U(0, e)
    assert abs(np.median(d - mu[:, None])) < 0.3
    theta = np.take_along_axis(x[..., 1], pi[..., None], 2)[..., 0]
    dev = np.angle(np.exp(1j * (theta - np.take_along_axis(nu, c, 1))))
    assert np.mean(np.cos(dev)) > 0.9  # kappa ~ logN(3, 0.3) is about 20: tight around nu_C


def _enumerate_labellings(dist_, n, s):
    values = jnp.array(list(itertools.product(range(s), repeat=n)))
    return values, np.exp(np.asarray(jax.vmap(dist_.log_prob)(values)))


def test_crp_log_prob_is_normalised_up_to_truncation():
    # S = 3 slots cannot hold the K = 4 partition, whose CRP(1) probability is 1/4! = 1/24
    _, p = _enumerate_labellings(ChineseRestaurantProcess(1.0, 4, 3), 4, 3)
    assert p.sum() == pytest.approx(1 - 1 / 24, abs=1e-5)
    _, p = _enumerate_labellings(ChineseRestaurantProcess(0.7, 4, 4), 4, 4)
    assert p.sum() == pytest.approx(1.0, abs=1e-5)


def test_dirichlet_partition_is_normalised():
    _, p = _enumerate_labellings(DirichletPartition(0.5, 4, 3), 4, 3)
    assert p.sum() == pytest.approx(1.0, abs=1e-5)


def test_crp_sampler_matches_its_log_prob():
    """Sequential seating vs the labelled EPPF over all 27 labellings (S = N = 3, no truncation).
    Chi-square at level 1e-3 with 20000 draws (fixed seed): a wrong weight shifts cells by >> MC error."""
    from scipy.stats import chisquare

    crp = ChineseRestaurantProcess(1.3, 3, 3)
    values, p = _enumerate_labellings(crp, 3, 3)
    draws = np.asarray(crp.sample(jax.random.PRNGKey(3), (20000,)))
    idx = draws @ np.array([9, 3, 1])
    observed = np.bincount(idx, minlength=27)
    expected = p.astype(np.float64) / p.astype(np.float64).sum() * observed.sum()
    assert chisquare(observed, expected).pvalue > 1e-3


@pytest.fixture(scope="module")
def short_run(prior_draws):
    pred, hyper = prior_draws
    cand, wm = masks()
    w_lists = jnp.stack([pred["w"][0], pred["w"][1]])  # two word lists, shared locations
    mcmc = MCMC(ReSCAMGibbs(), num_warmup=5, num_samples=6, num_chains=2, chain_method="vectorized",
                progress_bar=False)
    kwargs = dict(x=pred["x"][0], w=w_lists, cand_mask=cand, word_mask=jnp.stack([wm, wm]), hyper=hyper)
    mcmc.run(jax.random.PRNGKey(1), extra_fields=("log_joint", "n_occupied", "accept_prob"), **kwargs)
    return mcmc, kwargs


def test_kernel_vectorises_over_chains_and_lists_and_keeps_dtypes(short_run):
    mcmc, _ = short_run
    s = mcmc.get_samples(group_by_chain=True)
    assert s["C"].shape == (2, 6, 2, N) and s["phi"].shape[:3] == (2, 6, 2)
    assert all(s[k].dtype == jnp.int32 for k in ("C", "pi", "z"))
    assert all(s[k].dtype == jnp.float32 for k in ("mu", "lam", "nu", "kappa", "phi", "psi"))


def test_kernel_log_joint_is_the_model_density(short_run):
    mcmc, kwargs = short_run
    s = mcmc.get_samples(group_by_chain=True)
    lj = mcmc.get_extra_fields(group_by_chain=True)["log_joint"]
    for chain, draw, lst in [(0, 0, 0), (1, 5, 1)]:
        params = {k: s[k][chain, draw, lst] for k in SITES}
        kw = dict(kwargs, w=kwargs["w"][lst], word_mask=kwargs["word_mask"][lst])
        expected = log_density(rescam_model, (), kw, params)[0]
        assert float(lj[chain, draw, lst]) == pytest.approx(float(expected), rel=1e-5, abs=1e-3)
        assert np.isfinite(float(expected))


def test_kernel_never_assigns_a_masked_candidate_or_word(short_run):
    mcmc, _ = short_run
    s = mcmc.get_samples(group_by_chain=True)
    assert np.all(np.asarray(s["pi"])[..., :4] < 2)
    assert np.all(np.asarray(s["z"])[..., ::3] < 2)


def test_parameter_draws_never_underflow_to_zero_probability():
    """Float32 Gamma(0.1) draws underflow to 0 with probability ~1.6e-4 each (P(G < 1e-38)); over
    2000 x (10 x 5 + 5) entries about 18 zeros are expected without the floor, and each one made the
    model's Dir(0.1) log density +inf (seen in benchmarks at J = 20)."""
    from numpyro.distributions import Dirichlet

    from rescam.inference.conditionals import update_parameters
    from rescam.inference.kernel import data_from_kwargs

    cand, wm = masks()
    hyper = Hyper(load_config(), V)
    rng = np.random.default_rng(0)
    x = jnp.stack([jnp.asarray(rng.uniform(0.1, 3, (N, J)), jnp.float32),
                   jnp.asarray(rng.uniform(0, 6.28, (N, J)), jnp.float32)], -1)
    kw = dict(x=x, w=jnp.zeros((N, T), jnp.int32), cand_mask=cand, word_mask=wm, hyper=hyper)
    data, _ = data_from_kwargs(kw)
    sites = {"C": jnp.zeros(N, jnp.int32), "pi": jnp.zeros(N, jnp.int32), "z": jnp.zeros(N, jnp.int32),
             "kappa": jnp.full(hyper.s_max, 20.0)}
    draw = jax.jit(jax.vmap(lambda k: update_parameters(k, data, sites, hyper, 0.3)[0]))
    out = draw(jax.random.split(jax.random.PRNGKey(0), 2000))
    assert float(out["phi"].min()) > 0 and float(out["psi"].min()) > 0
    lp = Dirichlet(jnp.full(V, 0.1)).log_prob(out["phi"])
    assert bool(jnp.all(jnp.isfinite(lp)))


def test_chains_start_from_the_distance_mode():
    """The start of a chain (not its target): at J = 20 the distance-only profile likelihood of eq. (2)
    finds the reference distances' N(1.0, 0.2) among 19 uniform distractors, so initial references
    are mostly right instead of 1 in 20."""
    from rescam.inference.conditionals import Data, distance_mode, draw_initial_reference
    from rescam.scenes import simulate_experiment1

    a = simulate_experiment1(20, seed=8).to_arrays()
    data = Data(jnp.asarray(a.distance), jnp.asarray(a.angle), jnp.asarray(a.cand_mask),
                jnp.asarray(a.words), jnp.asarray(a.word_mask))
    mu, sd = distance_mode(data, 5.0)
    # 19 x 76 distractors pull the profile's peak around a little (1.16 here for a true 1.03)
    assert abs(float(mu) - 1.0) < 0.25 and 0.1 < float(sd) < 0.35
    pi = np.asarray(draw_initial_reference(jax.random.PRNGKey(0), data, 5.0))
    assert (pi == a.true_reference).mean() > 0.3  # chance is 0.05


def test_kernel_docstring_example_runs():
    import doctest

    import rescam.inference.kernel as kernel_module

    result = doctest.testmod(kernel_module, optionflags=doctest.ELLIPSIS)
    assert result.attempted >= 6 and result.failed == 0


def test_initial_partition_prior_or_spread():
    """inference.init_partition: "prior" is eq. (8)'s CRP draw (the draws every stored run used);
    "spread" puts every scene at a uniform one of the s_max labels (overdispersed starts)."""
    from rescam.config import ConfigError
    from rescam.inference.kernel import initial_partition

    key = jax.random.PRNGKey(3)
    prior = Hyper(load_config(None, {"priors.partition.family": "crp", "priors.partition.alpha": 0.1}), V)
    spread = Hyper(load_config(None, {"priors.partition.family": "crp", "priors.partition.alpha": 0.1,
                                      "inference.init_partition": "spread"}), V)
    c_prior = np.asarray(initial_partition(key, 76, prior))
    assert np.array_equal(c_prior, np.asarray(prior.partition_prior(76).sample(key)))
    assert len(np.unique(c_prior)) <= 3            # CRP(0.1) over 76 scenes: one or two tables mostly
    c_spread = np.asarray(initial_partition(key, 76, spread))
    assert c_spread.dtype == np.int32 and set(np.unique(c_spread)) == set(range(spread.s_max))
    with pytest.raises(ConfigError, match="inference.init_partition"):
        load_config(None, {"inference.init_partition": "kmeans"})


@pytest.mark.slow
def test_spread_starts_keep_chains_out_of_a_merged_mode():
    """The reason for "spread" (inference/kernel.py::initial_partition), on one fixed case: clean words
    (the transcripts of Experiment I, J = 3, data seed 102), alpha^R = 0.1, Table 8's 50 + 100
    sweeps, 16 chains, kernel seed 3.  From CRP-prior starts 2 of the 16 chains end with two true
    concepts in one (a negative control: the failure is real here); from spread starts none does.
    Seeds are fixed and the run is deterministic on CPU; about 2-3 min (two compiles)."""
    from rescam.inference.fit import draws, fit
    from rescam.scenes import simulate_experiment1

    a = simulate_experiment1(3, seed=102).to_arrays()
    ends = {}
    for init in ("prior", "spread"):
        cfg = load_config(None, {"priors.partition.family": "crp", "priors.partition.alpha": 0.1,
                                 "inference.num_chains": 16, "inference.init_partition": init})
        s, _ = draws(fit(a, cfg, seed=3, driver="scan"))
        C = s["C"].reshape(16, -1, s["C"].shape[-1])
        ends[init] = [len(np.unique(C[c, -1])) for c in range(16)]
    assert sum(k < 4 for k in ends["prior"]) >= 1, ends
    assert all(k == 4 for k in ends["spread"]), ends
