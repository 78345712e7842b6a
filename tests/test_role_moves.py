"""The role-exchange moves of ReSCAM+O (inference/role_moves.py).

1. The collapsed word likelihood against the model itself: for any (phi, phi^O, psi),
   log p(w | roles) = log p(w | roles, theta) + log p(theta) - log p(theta | w, roles) (the basic
   marginal-likelihood identity), with the likelihood from ``rescam_o_model``'s word distribution
   and Dirichlet densities from NumPyro. The right side is the same at every theta only if the
   posterior counts are right, so it is checked at several random theta.
2. The moves keep the exact posterior of the word positions given C^R and C^O: 200,000 independent
   copies drawn from the enumerated posterior (72 states) go through one call of
   :func:`exchange_roles`; their states must still follow the posterior (chi-square, level 0.001).
   A move that accepts with the wrong target (beta^O off by 10x) must fail the same test.
3. They move: where every reading of the roles is equally probable, every move is accepted.

The small problem groups the scenes differently by C^R and by C^O, so that no exchange just
relabels the counts (which would make every state of an exchange equally probable, and the check
blind).
"""

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import numpyro.distributions as dist
import pytest
from scipy import stats

import rescam.inference.role_moves as role_moves
from rescam.config import load_config
from rescam.inference.conditionals_o import DataO
from rescam.inference.role_moves import MOVES, exchange_roles, log_collapsed_words, propose_exchange, role_counts
from rescam.models.distributions import dirichlet_multinomial_logp
from rescam.models.distributions import LocationObjectWordSequence
from rescam.models.rescam import Hyper

S, K, V = 3, 2, 4
# three scenes: 3 words (6 (z^R, z^O) pairs), 3 words, 2 words (2 pairs), so 72 states; C, C^O fixed
WORDS = jnp.array([[0, 2, 1], [3, 2, 1], [1, 3, 0]], jnp.int32)
MASK = jnp.array([[True, True, True], [True, True, True], [True, True, False]])
C = jnp.array([0, 1, 1], jnp.int32)
C_O = jnp.array([0, 1, 0], jnp.int32)   # grouped unlike C, so an exchange changes the likelihood
DATA = DataO(None, None, None, WORDS, MASK, None)


def _hyper(**objects):
    return Hyper(load_config(overrides={"model": {"s_max": S},
                                        "priors": {"objects": {"categories": K, **objects}}}), V)


def _pairs(m):
    return [(i, j) for i in range(m) for j in range(m) if i != j] if m > 1 else [(0, 0)]


def _states():
    lengths = np.asarray(MASK.sum(1))
    for combo in itertools.product(*[_pairs(int(m)) for m in lengths]):
        yield np.array([p[0] for p in combo], np.int32), np.array([p[1] for p in combo], np.int32)


def test_dirichlet_multinomial_matches_scipy():
    """The sequence probability is scipy's count pmf without the multinomial coefficient."""
    counts = np.array([[3.0, 0.0, 1.0, 2.0], [0.0, 0.0, 0.0, 0.0]])
    ours = np.asarray(dirichlet_multinomial_logp(jnp.asarray(counts), 0.3))
    n = counts.sum(1)
    coef = [stats.multinomial.logpmf(c, int(t), np.full(4, 0.25)) - int(t) * np.log(0.25) for c, t in zip(counts, n)]
    ref = [stats.dirichlet_multinomial.logpmf(counts[0], np.full(4, 0.3), int(n[0])) - coef[0], 0.0]
    np.testing.assert_allclose(ours, ref, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("state", [0, 17, 71])
def test_collapsed_likelihood_is_the_models(state):
    hyper = _hyper()
    pr = hyper.cfg.priors
    z, z_o = list(_states())[state]
    collapsed = float(log_collapsed_words(DATA, C, C_O, jnp.asarray(z), jnp.asarray(z_o), hyper))
    loc, obj, rest = role_counts(DATA, C, C_O, jnp.asarray(z), jnp.asarray(z_o), hyper)
    rng = np.random.default_rng(state)
    values = []
    for _ in range(4):
        phi = jnp.asarray(rng.dirichlet(np.ones(V), S), jnp.float32)
        phi_o = jnp.asarray(rng.dirichlet(np.ones(V), K), jnp.float32)
        psi = jnp.asarray(rng.dirichlet(np.ones(V)), jnp.float32)
        lik = LocationObjectWordSequence(phi[C], phi_o[C_O], psi, jnp.asarray(z), jnp.asarray(z_o), MASK)
        log_lik = float(jnp.sum(lik.log_prob(WORDS)))

        def prior_minus_post(theta, beta, counts):
            return float(jnp.sum(dist.Dirichlet(jnp.full(V, beta)).log_prob(theta)
                                 - dist.Dirichlet(beta + counts).log_prob(theta)))

        values.append(log_lik + prior_minus_post(phi, pr.words.beta_R, loc)
                      + prior_minus_post(phi_o, pr.objects.beta_O, obj) + prior_minus_post(psi, pr.words.beta_psi, rest))
    # float32 rounding leaves |values - collapsed| ~ 2e-6 here; counts in the wrong role or concept
    # make the right side vary with theta by 1.4-6.5 nats (measured with the concept rows of the
    # location counts reversed), so 2e-3 separates the two by orders of magnitude either way
    np.testing.assert_allclose(values, collapsed, atol=2e-3)


def test_proposals_are_symmetric_exchanges():
    """Move 0 swaps z^R and z^O (and is its own inverse); moves 1-2 put one role on a position that
    plays neither; one-word and two-word scenes keep what they cannot exchange."""
    z, z_o = jnp.array([0, 2, 1, 0]), jnp.array([1, 0, 0, 0])
    mask = jnp.array([[1, 1, 1], [1, 1, 1], [1, 1, 0], [1, 0, 0]], bool)
    z1, o1 = propose_exchange(jax.random.PRNGKey(0), mask, z, z_o, 0)
    np.testing.assert_array_equal(z1, [1, 0, 0, 0])
    np.testing.assert_array_equal(o1, [0, 2, 1, 0])
    z2, o2 = propose_exchange(jax.random.PRNGKey(0), mask, z1, o1, 0)
    np.testing.assert_array_equal(z2, z)
    np.testing.assert_array_equal(o2, z_o)
    for move, role in ((1, 0), (2, 1)):
        nz, no = propose_exchange(jax.random.PRNGKey(3), mask, z, z_o, move)
        changed, kept = (nz, no) if role == 0 else (no, nz)
        before = (z, z_o)[role]
        # the one free position in scenes 0-1; none in scenes 2-3, which keep theirs
        np.testing.assert_array_equal(changed, [2, 1, before[2], before[3]])
        np.testing.assert_array_equal(kept, (z, z_o)[1 - role])


def _one_call_counts(hyper, reps=200_000, seed=0):
    states = list(_states())
    index = {(tuple(a), tuple(b)): i for i, (a, b) in enumerate(states)}
    log_p = np.array([float(log_collapsed_words(DATA, C, C_O, jnp.asarray(a), jnp.asarray(b), _hyper()))
                      for a, b in states])
    p = np.exp(log_p - log_p.max())
    p /= p.sum()
    rng = np.random.default_rng(seed)
    start = rng.choice(len(states), size=reps, p=p)
    z0 = jnp.asarray(np.stack([states[i][0] for i in start]))
    o0 = jnp.asarray(np.stack([states[i][1] for i in start]))
    def step(key, z, z_o):
        sites = dict(C=C, C_O=C_O, z=z, z_O=z_o)
        new, acc = exchange_roles(key, DATA, sites, hyper)
        return new["z"], new["z_O"], acc

    keys = jax.random.split(jax.random.PRNGKey(seed), reps)
    z1, o1, acc = jax.jit(jax.vmap(step))(keys, z0, o0)
    z1, o1 = np.asarray(z1), np.asarray(o1)
    counts = np.bincount([index[(tuple(a), tuple(b))] for a, b in zip(z1, o1)], minlength=len(states))
    moved = float(np.mean(np.any(z1 != np.asarray(z0), 1) | np.any(o1 != np.asarray(o0), 1)))
    return counts, p, moved, np.asarray(acc).mean(0)


def _chi2_p(counts, p):
    return stats.chisquare(counts, counts.sum() * p).pvalue


def test_moves_keep_the_posterior():
    """Chi-square over the 72 states (the smallest expected count is far above 5) at level 0.001:
    a correct move fails it once in a thousand seeds; the seed is fixed."""
    counts, p, moved, acc = _one_call_counts(_hyper())
    assert len(p) == 72 and counts.sum() * p.min() > 5
    assert moved > 0.2, f"the moves hardly move ({moved:.3f} of copies changed)"
    assert _chi2_p(counts, p) > 1e-3, (counts, p, acc)


def test_a_wrong_acceptance_fails_the_same_check():
    """Power: the moves accepting with beta^O = 1 instead of 0.1 leave a different distribution."""
    counts, p, _, _ = _one_call_counts(_hyper(beta_O=1.0))
    assert _chi2_p(counts, p) < 1e-6


def test_symmetric_readings_are_exchanged_often():
    """Every scene 'a b c' with one concept and one category: the six role readings are equally
    probable, so each exchange is accepted with probability 1 (all three moves, every copy)."""
    words = jnp.tile(jnp.array([[0, 1, 2]], jnp.int32), (6, 1))
    data = DataO(None, None, None, words, jnp.ones((6, 3), bool), None)
    sites = dict(C=jnp.zeros(6, jnp.int32), C_O=jnp.zeros(6, jnp.int32), z=jnp.zeros(6, jnp.int32),
                 z_O=jnp.ones(6, jnp.int32))
    hyper = _hyper()   # beta^R = beta^O = beta^psi = 0.1, the paper's
    assert {hyper.cfg.priors.words.beta_R, hyper.cfg.priors.objects.beta_O, hyper.cfg.priors.words.beta_psi} == {0.1}
    keys = jax.random.split(jax.random.PRNGKey(1), 200)
    _, acc = jax.vmap(lambda k: exchange_roles(k, data, sites, hyper))(keys)
    np.testing.assert_array_equal(np.asarray(acc), True)


def test_moves_score_each_state_once(monkeypatch):
    """exchange_roles evaluates the collapsed likelihood once for the start and once per proposal,
    carrying the accepted value forward instead of scoring the current state again."""
    calls = []
    real = role_moves.log_collapsed_words
    monkeypatch.setattr(role_moves, "log_collapsed_words", lambda *a: calls.append(1) or real(*a))
    role_moves.exchange_roles(jax.random.PRNGKey(0), DATA, dict(C=C, C_O=C_O, z=jnp.array([0, 1, 0]),
                                                              z_O=jnp.array([1, 0, 1])), _hyper())
    assert len(calls) == 1 + len(MOVES)


def test_module_docstring_example_runs():
    import doctest

    result = doctest.testmod(role_moves)
    assert result.attempted >= 6 and result.failed == 0


def _symmetric_fit(role_moves: bool, model: str = "rescam+o"):
    """A short vectorised fit on 6 scenes all reading 'a b c' (every role reading equally probable,
    as in the test above), through the jitted driver ``fit.run_chains`` (the same draws and stats as
    ``numpyro.infer.MCMC``, tests/test_driver.py; the MCMC path is tests/test_diagnose.py's)."""
    from rescam.inference.fit import MODELS, Fit, run_chains

    cfg = load_config(overrides={"model": {"s_max": S}, "inference": {"role_moves": role_moves},
                                 "priors": {"objects": {"categories": K}}})
    hyper = Hyper(cfg, 3)
    x = jnp.stack([jnp.ones((6, 2)), jnp.zeros((6, 2))], -1)
    kw = dict(x=x, w=jnp.tile(jnp.array([[0, 1, 2]], jnp.int32), (6, 1)), cand_mask=jnp.ones((6, 2), bool),
              word_mask=jnp.ones((6, 3), bool), hyper=hyper)
    if model == "rescam+o":
        kw["category"] = jnp.array([[0, 1]] * 3 + [[1, 0]] * 3, jnp.int32)
    samples, stats = jax.tree.map(np.asarray, run_chains(jax.random.PRNGKey(0), kw, 3, 8, 2, MODELS[model][1]))
    return Fit(samples, stats, hyper, None, 0.0)


def test_each_sweeps_move_flags_reach_the_diagnostics():
    """The kernel keeps every sweep's acceptance flags (state ``move_accepted``), ArviZ gets them as
    ``sample_stats.role_move_accepted`` [chain, draw, move] and ``convergence`` their rates. Where
    every reading is equally probable each move is accepted in every sweep (rate exactly 1); with
    the moves off, or in ReSCAM, there are no flags, and no rates."""
    from rescam.inference.fit import convergence, to_inference_data

    on = _symmetric_fit(True)
    assert on.stats["move_accepted"].shape == (2, 8, len(MOVES))
    np.testing.assert_array_equal(on.stats["move_accepted"], True)
    idata = to_inference_data(on)
    assert list(idata.sample_stats["role_move_accepted"]["move"].values) == list(MOVES)
    assert convergence(idata)["role_move_accept_rate"] == {m: 1.0 for m in MOVES}
    for off in (_symmetric_fit(False), _symmetric_fit(True, model="rescam")):
        assert off.stats["move_accepted"].shape == (2, 8, 0)
        idata = to_inference_data(off)
        assert "role_move_accepted" not in idata.sample_stats
        assert "role_move_accept_rate" not in convergence(idata)
