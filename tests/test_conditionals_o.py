"""ReSCAM+O's blocked draw of the per-scene latents (conditionals_o.draw_scene_latents) against
enumeration of the exact conditional p(C, pi, C^O, z^R, z^O | parameters, data).

Two scenes, two candidates, two object categories, three concept slots: scene 0 has three words
(six ordered (z^R, z^O) pairs), scene 1 one word (z^O = z^R, no object word), so the joint has
3^2 x 2^2 x 2^2 x 6 = 864 states. The target is the model itself (numpyro log_density of
rescam_o_model over every state), not a re-derivation of the conditionals. 20,000 independent
chains run 12 steps each from one fixed start; their last states are compared with the target by
total variation. The tolerance is the 99.9th percentile of the TV of 20,000 exact iid draws (200
replicates), times 1.25 for what 12 steps may leave of the start; a conditional that drops a term
(omega, nu^O, or the object word) moves the TV far past it, which the last test checks."""

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from numpyro.infer.util import log_density

from rescam.config import load_config
from rescam.inference.conditionals_o import DataO, draw_scene_latents
from rescam.models.rescam import Hyper
from rescam.models.rescam_o import rescam_o_model

N, J, T, K, S, V = 2, 2, 3, 2, 3, 4
CHAINS, STEPS = 20_000, 12


def _problem(omega):
    cfg = load_config(overrides={"model": {"s_max": S}, "priors": {"objects": {"categories": K, "omega": omega}}})
    hyper = Hyper(cfg, V)
    rng = np.random.default_rng(5)
    data = DataO(distance=jnp.array([[1.0, 2.5], [0.9, 1.3]], jnp.float32),
                 angle=jnp.array([[0.2, 2.0], [3.0, 4.5]], jnp.float32),
                 cand_mask=jnp.ones((N, J), bool),
                 words=jnp.array([[0, 2, 1], [3, 0, 0]], jnp.int32),
                 word_mask=jnp.array([[True, True, True], [True, False, False]]),
                 category=jnp.array([[0, 1], [1, 1]], jnp.int32))
    dirichlet = lambda shape: jnp.asarray(rng.dirichlet(np.ones(shape[-1]), shape[:-1]), jnp.float32)  # noqa: E731
    params = {"mu": jnp.float32(1.1), "lam": jnp.float32(4.0), "nu": jnp.array([0.0, 2.0, -2.3], jnp.float32),
              "kappa": jnp.array([3.0, 5.0, 2.0], jnp.float32), "phi": dirichlet((S, V)), "psi": dirichlet((V,)),
              "phi_O": dirichlet((K, V)), "nu_O": jnp.array([0.3, 0.7], jnp.float32)}
    if omega != "one_hot":
        params["omega"] = jnp.array([[0.8, 0.2], [0.35, 0.65]], jnp.float32)
    return data, params, hyper


def _states():
    pairs0 = [(i, j) for i in range(T) for j in range(T) if i != j]
    for c in itertools.product(range(S), repeat=N):
        for pi in itertools.product(range(J), repeat=N):
            for co in itertools.product(range(K), repeat=N):
                for zz in pairs0:
                    yield c, pi, co, (zz[0], 0), (zz[1], 0)


def _exact(data, params, hyper):
    kw = dict(x=jnp.stack([data.distance, data.angle], -1), w=data.words, cand_mask=data.cand_mask,
              word_mask=data.word_mask, category=data.category, hyper=hyper)
    states = list(_states())
    arr = [jnp.array([s[i] for s in states], jnp.int32) for i in range(5)]

    def lp(c, pi, co, z, zo):
        sites = dict(params, C=c, pi=pi, C_O=co, z=z, z_O=zo)
        return log_density(rescam_o_model, (), kw, sites)[0]

    logp = jax.vmap(lp)(*arr)
    p = np.exp(np.asarray(logp, np.float64) - np.max(np.asarray(logp)))
    return states, p / p.sum()


def _index(states):
    return {s: i for i, s in enumerate(states)}


def _chain_states(data, params, hyper):
    start = dict(params, C=jnp.zeros(N, jnp.int32), pi=jnp.zeros(N, jnp.int32), C_O=jnp.array([0, 1], jnp.int32),
                 z=jnp.zeros(N, jnp.int32), z_O=jnp.array([1, 0], jnp.int32))

    def chain(key):
        def step(sites, k):
            return draw_scene_latents(k, data, sites, hyper), None
        out, _ = jax.lax.scan(step, start, jax.random.split(key, STEPS))
        return out["C"], out["pi"], out["C_O"], out["z"], out["z_O"]

    return [np.asarray(a) for a in jax.jit(jax.vmap(chain))(jax.random.split(jax.random.PRNGKey(0), CHAINS))]


def _tv(counts, p):
    return 0.5 * np.abs(counts / counts.sum() - p).sum()


def _counts(draws, index):
    c, pi, co, z, zo = draws
    counts = np.zeros(len(index))
    for row in zip(map(tuple, c), map(tuple, pi), map(tuple, co), map(tuple, z), map(tuple, zo)):
        counts[index[row]] += 1
    return counts


def _tolerance(p, rng):
    tvs = [_tv(rng.multinomial(CHAINS, p).astype(float), p) for _ in range(200)]
    return 1.25 * float(np.quantile(tvs, 0.999))


@pytest.fixture(scope="module", params=["one_hot", 1.0])
def fitted(request):
    data, params, hyper = _problem(request.param)
    states, p = _exact(data, params, hyper)
    counts = _counts(_chain_states(data, params, hyper), _index(states))
    return data, params, hyper, states, p, counts


def test_blocked_draw_matches_enumeration(fitted):
    _, _, _, _, p, counts = fitted
    tol = _tolerance(p, np.random.default_rng(1))
    assert _tv(counts, p) < tol, (_tv(counts, p), tol)
    assert np.all(counts[p == 0] == 0)       # never a state of zero density (one-hot omega)


def test_enumeration_test_has_power(fitted):
    """The same draws against targets with one term changed: nu^O flipped, or the object word's
    distribution swapped between the categories. Each must fail the tolerance above."""
    data, params, hyper, states, p, counts = fitted
    tol = _tolerance(p, np.random.default_rng(1))
    for change in ({"nu_O": params["nu_O"][::-1]}, {"phi_O": params["phi_O"][::-1]}):
        _, q = _exact(data, dict(params, **change), hyper)
        assert _tv(counts, q) > tol, change


def test_leave_one_out_lse_matches_dense():
    """The O(T) leave-one-out logsumexp against the dense T x T one, on rows built to break a
    naive form: one term 80 nats above the rest (exp-space subtraction S - e_i at the maximum
    would give log of rounding noise), ties at the maximum, a single real position (its own
    entry must be -inf), only padding, and random spreads of 30 nats. Tolerance: float32
    rounding of a logsumexp over <= 12 terms of size <= 100 (1e-4 absolute)."""
    from rescam.inference.conditionals_o import _leave_one_out_lse, _leave_one_out_lse_dense

    rng = np.random.default_rng(11)
    t, k = 12, 3
    b = rng.normal(0.0, 30.0, (8, t, k)).astype(np.float32)
    b[0, :, 0] = -5.0
    b[0, 4, 0] = 75.0                      # one dominant term
    b[1, [2, 7], :] = 40.0                 # ties at the maximum
    b[2, 1:, :] = -np.inf                  # one real position
    b[3] = -np.inf                         # padding only
    b[4, 6:, :] = -np.inf                  # padded tail
    got = np.asarray(_leave_one_out_lse(jnp.asarray(b)))
    want = np.asarray(_leave_one_out_lse_dense(jnp.asarray(b)))
    assert not np.any(np.isnan(got))
    np.testing.assert_array_equal(np.isfinite(got), np.isfinite(want))
    fin = np.isfinite(want)
    np.testing.assert_allclose(got[fin], want[fin], atol=1e-4, rtol=0)
    assert np.isneginf(got[2, 0]).all() and np.isfinite(got[2, 1:]).all()
    # at the dominant term: the log-sum of the eleven others at -5, not of rounding noise
    np.testing.assert_allclose(got[0, 4, 0], -5.0 + np.log(11.0), atol=1e-5)


def test_word_marginal_matches_pair_table():
    """The sampler's O(T) sum over (z^R, z^O) (log_word_marginal) against logsumexp of the full
    pair table of eqs. (20)-(23), on utterances of 1, 2, 3 and 6 words in a padded [N, 6] array,
    one of them with a single pair ~70 nats above every other (a sum in float32 exp space,
    shifted by each factor's own maximum, can underflow there). Tolerance: float32 rounding of a
    logsumexp over at most 30 terms of size ~100 (1e-4 absolute)."""
    from jax.scipy.special import logsumexp

    from rescam.inference.conditionals_o import _word_factors, log_word_marginal, log_word_pair_table

    rng = np.random.default_rng(3)
    lens, t, v = np.array([1, 2, 3, 6, 6]), 6, 7
    mask = np.arange(t)[None] < lens[:, None]
    w = rng.integers(0, v, (len(lens), t)) * mask
    data = DataO(None, None, None, jnp.asarray(w, jnp.int32), jnp.asarray(mask), None)
    phi = np.asarray(rng.dirichlet(np.ones(v), 3), np.float32)
    phi_o = np.asarray(rng.dirichlet(np.ones(v), 2), np.float32)
    psi = np.full(v, 1.0 / v, np.float32)
    w[4] = [0, 1, 2, 2, 2, 2]                 # scene 4: word 0 only under phi, word 1 only under phi_O
    phi[:, 0], phi_o[:, 1] = 1.0, 1.0
    phi[:, 1:], phi_o[:, [0, 2]] = 1e-30, 1e-30
    data = data._replace(words=jnp.asarray(w, jnp.int32))
    args = (jnp.asarray(phi), jnp.asarray(phi_o), jnp.asarray(psi))
    want = np.asarray(logsumexp(log_word_pair_table(data, *args), axis=(1, 2)))
    got = np.asarray(log_word_marginal(*_word_factors(data, *args), data.word_mask))
    assert np.all(np.isfinite(got)) and got.shape == (5, 3, 2)
    np.testing.assert_allclose(got, want, atol=1e-4, rtol=0)
    # scene 4: the pair (0, 1) alone, log(7 * 7 / 30) with 30 ordered pairs; the others are ~1e-30
    np.testing.assert_allclose(got[4], np.log(49 / 30), atol=1e-4)
