"""The vectorised Gamma sampler (inference/gamma.py) against scipy's Gamma distribution.

Seeds are fixed, so every assertion is deterministic. Tolerances: a KS test at level 1e-3 on
40,000 draws (a correct sampler fails one shape in a thousand seeds; a wrong boost, a wrong
squeeze or a biased "first accepted round" shifts the CDF by far more than the KS critical value
of about 0.01), and the mean of log G within 5 standard errors of digamma(a).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.special as sp
import scipy.stats as st

from rescam.inference.gamma import dirichlet_from_log_gamma, log_gamma

SHAPES = [0.05, 0.1, 0.7, 1.0, 2.5, 30.0, 1000.0]


@pytest.mark.parametrize("a", SHAPES)
def test_log_gamma_matches_scipy(a):
    lg = np.asarray(log_gamma(jax.random.PRNGKey(11), jnp.full(40000, a)), np.float64)
    assert np.all(np.isfinite(lg))
    # the CDF of log G at x is the Gamma CDF at e^x (tested in log space: small a underflows e^x)
    assert st.kstest(lg, lambda x: st.gamma(a).cdf(np.exp(x))).pvalue > 1e-3
    se = np.sqrt(sp.polygamma(1, a) / lg.size)              # sd of log G is sqrt(trigamma(a))
    assert abs(lg.mean() - sp.digamma(a)) < 5 * se


def test_one_round_is_still_exact():
    """With rounds=1 most elements that reject go through the while loop: same distribution."""
    a = 1.0  # the lowest acceptance rate of Marsaglia-Tsang (about 0.95)
    lg = np.asarray(log_gamma(jax.random.PRNGKey(3), jnp.full(40000, a), rounds=1), np.float64)
    assert st.kstest(np.exp(lg), st.gamma(a).cdf).pvalue > 1e-3


def test_mixed_shapes_and_dirichlet():
    """One call over mixed shapes (as the sweep draws phi, psi, lam) gives each element its own law,
    and the normalised draws have the Dirichlet means alpha_i / sum(alpha)."""
    alpha = jnp.array([0.1, 0.1, 3.0, 12.0])
    lg = log_gamma(jax.random.PRNGKey(5), jnp.broadcast_to(alpha, (20000, 4)))
    p = np.asarray(dirichlet_from_log_gamma(lg), np.float64)
    np.testing.assert_allclose(p.sum(1), 1.0, rtol=1e-5)
    mean = np.asarray(alpha / alpha.sum())
    var = mean * (1 - mean) / (float(alpha.sum()) + 1)      # Dirichlet marginal variance
    assert np.all(np.abs(p.mean(0) - mean) < 5 * np.sqrt(var / p.shape[0]))


def test_same_key_same_draws_and_vmap():
    a = jnp.array([0.3, 4.0, 50.0])
    k = jax.random.PRNGKey(0)
    np.testing.assert_array_equal(log_gamma(k, a), log_gamma(k, a))
    batched = jax.vmap(log_gamma, in_axes=(0, None))(jax.random.split(k, 3), a)
    assert batched.shape == (3, 3) and bool(jnp.all(jnp.isfinite(batched)))


def test_degenerate_shapes_do_not_hang():
    """a = 0 is the point mass at 0 (log -inf); NaN, negative or infinite a give NaN and end."""
    out = np.asarray(log_gamma(jax.random.PRNGKey(0), jnp.array([0.0, -1.0, jnp.nan, jnp.inf, 2.0])))
    assert out[0] == -np.inf and np.all(np.isnan(out[1:4])) and np.isfinite(out[4])
