"""Full conditionals of ReSCAM+O (eqs. 17-23) on top of ReSCAM's (:mod:`.conditionals`).

The sweep of :class:`rescam.inference.kernel_o.ReSCAMOGibbs` (after the role-exchange moves of
:mod:`.role_moves`, when ``inference.role_moves`` is on; they sum out phi, psi and phi^O, which step 1
redraws at once):

1. every ReSCAM parameter by :func:`~.conditionals.update_parameters`, on the words with the
   object-word positions masked out (so psi, eq. 12, counts neither the location nor the object
   word); then phi^O (eq. 22), nu^O (eq. 19) and, when learned, omega (eq. 17) by their conjugate
   Dirichlet draws (:func:`draw_object_parameters`);
2. nu by the collapsed MH move, pi summed out given C^O (the candidate terms gain
   log omega_{C^O_n}(O_nj));
3. C^R_n (eq. 8) by sequential CRP Gibbs with **everything else of the scene summed out**: the
   reference pi_n, the object category C^O_n and both word positions (z^R_n, z^O_n);
4. (pi_n, C^O_n) jointly given C^R_n, with the word positions summed out: with the one-hot omega of
   section 6.1, C^O_n is fixed by the reference's recognised category, so drawing them apart would
   lock pi_n to candidates of its current category;
5. (z^R_n, z^O_n) jointly given C^R_n, C^O_n (eq. 23: z^O != z^R; a one-word utterance has
   z^O = z^R and no object word, :func:`rescam.models.distributions.object_position_probs`).

Steps 3-5 are one blocked draw of every per-scene latent given the parameters (C^R by Gibbs over
the scenes, the rest from its exact conditional), so the chain is a valid (partially collapsed)
Gibbs sampler; ``tests/test_conditionals_o.py`` checks steps 3-5 against enumeration.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax.scipy.special import logsumexp

from rescam.models.distributions import inverse_cdf_categorical
from rescam.models.rescam import Hyper

from .conditionals import TINY, Data, _dirichlet, crp_gibbs, log_reference_table, nu_collapsed_mh

__all__ = ["DataO", "log_object_table", "log_word_pair_table", "log_word_marginal", "object_word_mask",
           "object_word_counts", "draw_object_parameters", "draw_scene_latents", "update_discrete_o", "object_words"]


class DataO(NamedTuple):
    """One word list's observations for ReSCAM+O: ReSCAM's plus each candidate's recognised
    category (``category`` [N, J], -1 for padding)."""

    distance: jax.Array
    angle: jax.Array
    cand_mask: jax.Array
    words: jax.Array
    word_mask: jax.Array
    category: jax.Array


def as_data(data: DataO) -> Data:
    return Data(data.distance, data.angle, data.cand_mask, data.words, data.word_mask)


def omega_matrix(sites: dict, hyper: Hyper):
    """omega [K, K] (row k: p(O | C^O = k)); the one-hot identity of section 6.1 unless learned."""
    return sites["omega"] if "omega" in sites else jnp.eye(hyper.cfg.priors.objects.categories)


def log_object_table(data: DataO, omega):
    """log p(O_nj | C^O_n = k, omega) of eq. (17) for every candidate j as the reference -> [N, J, K]
    (-inf for padded candidates and for categories outside omega's support)."""
    cat = jnp.clip(data.category, 0, omega.shape[1] - 1)
    table = jnp.log(jnp.maximum(omega.T[cat], 0.0))                  # [N, J, K]
    return jnp.where((data.cand_mask & (data.category >= 0))[..., None], table, -jnp.inf)


def _pair_mask(word_mask):
    """[N, T, T]: the (z^R, z^O) pairs of eq. (23): distinct real positions, or (0, 0) for a
    one-word utterance (no object word)."""
    t = word_mask.shape[1]
    eye = jnp.eye(t, dtype=bool)
    real = word_mask[:, :, None] & word_mask[:, None, :]
    alone = (jnp.sum(word_mask, 1) == 1)[:, None, None]
    return jnp.where(alone, real & eye, real & ~eye)


def _word_factors(data: DataO, phi, phi_o, psi):
    """The two factors of the word term of eqs. (13), (20)-(21), each over psi (the constant
    prod_i psi(w_ni) cancels in every conditional): a = log phi_s(w_ni) - log psi(w_ni) [N, T, S]
    and b = log phi^O_k(w_ni) - log psi(w_ni) [N, T, K]; -inf at padded positions. Also
    log p(z^R, z^O) of eq. (23), uniform over the admissible pairs -> [N]."""
    w, real = data.words, data.word_mask
    log_psi = jnp.log(jnp.maximum(psi, TINY))[w]                      # [N, T]
    a = jnp.log(jnp.maximum(phi, TINY)).T[w] - log_psi[..., None]       # [N, T, S]
    b = jnp.log(jnp.maximum(phi_o, TINY)).T[w] - log_psi[..., None]     # [N, T, K]
    a = jnp.where(real[..., None], a, -jnp.inf)
    b = jnp.where(real[..., None], b, -jnp.inf)
    m = jnp.sum(real, axis=1).astype(jnp.float32)
    log_prior = -jnp.log(jnp.where(m == 1, 1.0, m * (m - 1)))
    return a, b, log_prior


def log_word_pair_table(data: DataO, phi, phi_o, psi):
    """log p(w_n, z^R_n = i, z^O_n = i' | C^R_n = s, C^O_n = k) of eqs. (13), (20)-(23), up to the
    constant prod_i psi(w_ni) -> [N, T, T, S, K]. The sampler never builds this table (it is T
    times larger than what it needs, :func:`log_word_marginal`); it is the reference the tests
    compare against."""
    a, b, log_prior = _word_factors(data, phi, phi_o, psi)
    distinct = ~jnp.eye(data.words.shape[1], dtype=bool)
    table = (a[:, :, None, :, None] + jnp.where(distinct[None, :, :, None, None], b[:, None, :, None, :], 0.0)
             + log_prior[:, None, None, None, None])
    return jnp.where(_pair_mask(data.word_mask)[..., None, None], table, -jnp.inf)


def _leave_one_out_lse(b):
    """logsumexp over every position but i, for each i, along axis 1: [N, T, K] -> [N, T, K], in
    O(T) per (n, k), with no cancellation where one term dominates.

    Shifted by the maximum m1 (at i1), the sum S = sum_j e^{b_j - m1} holds the term 1 of i1, so
    for i != i1 the subtraction S - e^{b_i - m1} >= 1 loses nothing but rounding (relative error
    <= T * float32 eps). For i = i1 the sum of the others is taken afresh, shifted by the second
    largest m2; it is -inf when i1 is the only real position. (It replaced a dense [N, T, T, K]
    sum, :func:`_leave_one_out_lse_dense`: the word term 2.4x faster at T = 24,
    benchmarks/results/word_marginal.md.)"""
    t = b.shape[1]
    is_top = jnp.arange(t)[None, :, None] == jnp.argmax(b, axis=1)[:, None, :]   # [N, T, K]
    m1 = jnp.max(b, axis=1)
    rest = jnp.where(is_top, -jnp.inf, b)
    m2 = jnp.max(rest, axis=1)
    ok1, ok2 = jnp.isfinite(m1), jnp.isfinite(m2)
    e1 = jnp.exp(b - jnp.where(ok1, m1, 0.0)[:, None])
    not_top = m1[:, None] + jnp.log(jnp.sum(e1, axis=1)[:, None] - e1)
    e2 = jnp.exp(rest - jnp.where(ok2, m2, 0.0)[:, None])
    top = jnp.where(ok2, m2 + jnp.log(jnp.sum(e2, axis=1)), -jnp.inf)
    return jnp.where(is_top, top[:, None], jnp.where(ok1[:, None], not_top, -jnp.inf))


def _leave_one_out_lse_dense(b):
    """:func:`_leave_one_out_lse` as a dense logsumexp over the T x T off-diagonal: the reference
    the tests and benchmarks/bench_word_marginal.py compare against."""
    off = ~jnp.eye(b.shape[1], dtype=bool)
    return jax.nn.logsumexp(jnp.where(off[None, :, :, None], b[:, None, :, :], -jnp.inf), axis=2)


def log_word_marginal(a, b, log_prior, word_mask):
    """log sum over (z^R, z^O) of the pair table -> [N, S, K], in O(T) per scene instead of O(T^2):
    sum_{i != i'} e^{a_i + b_i'} = sum_i e^{a_i} sum_{i' != i} e^{b_i'}; a one-word utterance
    (z^O = z^R, no object word) contributes e^{a_i} alone."""
    pair = jax.nn.logsumexp(a[:, :, :, None] + _leave_one_out_lse(b)[:, :, None, :], axis=1,
                            where=word_mask[:, :, None, None])
    alone = jax.nn.logsumexp(a, axis=1, where=word_mask[:, :, None])[:, :, None]
    one = (jnp.sum(word_mask, axis=1) == 1)[:, None, None]
    return jnp.where(one, alone, pair) + log_prior[:, None, None]


def object_word_mask(data: DataO, z, z_o) -> DataO:
    """The data with each scene's object-word position masked out (where it is not the location
    word): what psi (eq. 12) and the ReSCAM parameter draws see."""
    pos = jnp.arange(data.words.shape[1])
    obj = (pos == z_o[:, None]) & (z_o != z)[:, None]
    return data._replace(word_mask=data.word_mask & ~obj)


def object_words(data: DataO, z, z_o):
    """(w_{n z^O_n}, has_object) per scene: the object word, and False where z^O = z^R (none)."""
    w = jnp.take_along_axis(data.words, z_o[:, None], axis=1)[:, 0]
    return w, z_o != z


def object_word_counts(data: DataO, c_o, z, z_o, num_categories: int, vocab_size: int):
    """Counts of each category's object words [K, V] (eq. 22's conjugate update; a one-word
    utterance, z^O = z^R, has none)."""
    w_o, has = object_words(data, z, z_o)
    return jnp.zeros((num_categories, vocab_size), jnp.float32).at[c_o, w_o].add(has.astype(jnp.float32))


def draw_object_parameters(key, data: DataO, sites: dict, hyper: Hyper) -> dict:
    """phi^O (eq. 22), nu^O (eq. 19) and, when learned, omega (eq. 17): conjugate Dirichlet draws."""
    po = hyper.cfg.priors.objects
    k = po.categories
    c_o, pi = sites["C_O"], sites["pi"]
    k1, k2, k3 = jax.random.split(key, 3)
    counts = object_word_counts(data, c_o, sites["z"], sites["z_O"], k, hyper.vocab_size)
    out = dict(sites, phi_O=_dirichlet(k1, po.beta_O + counts).astype(jnp.float32),
               nu_O=_dirichlet(k2, po.alpha_O + jnp.zeros(k, jnp.float32).at[c_o].add(1.0)).astype(jnp.float32))
    if "omega" in sites:
        ref_cat = jnp.take_along_axis(data.category, pi[:, None], axis=1)[:, 0]
        conc = float(po.omega) + jnp.zeros((k, k), jnp.float32).at[c_o, ref_cat].add(1.0)
        out["omega"] = _dirichlet(k3, conc).astype(jnp.float32)
    return out


class _Tables(NamedTuple):
    ref: jax.Array      # [N, J, S]   log p(x_n, pi_n = j | C^R_n = s)
    obj: jax.Array      # [N, J, K]   log nu^O_k + log omega_k(O_nj)
    a: jax.Array        # [N, T, S]   location-word factor (_word_factors)
    b: jax.Array        # [N, T, K]   object-word factor
    words_sum: jax.Array  # [N, S, K]  the word positions summed out


def _tables(data: DataO, sites: dict, hyper: Hyper, object_table=None) -> _Tables:
    ref = log_reference_table(as_data(data), sites["mu"], sites["lam"], sites["nu"], sites["kappa"], hyper.e)
    if object_table is None:
        object_table = log_object_table(data, omega_matrix(sites, hyper))
    obj = object_table + jnp.log(jnp.maximum(sites["nu_O"], TINY))
    a, b, log_prior = _word_factors(data, sites["phi"], sites["phi_O"], sites["psi"])
    return _Tables(ref, obj, a, b, log_word_marginal(a, b, log_prior, data.word_mask))


def _concept_marginal(t: _Tables):
    """log p(x_n, O_n, w_n | C^R_n = s) with pi, C^O, z^R, z^O summed out -> [N, S]."""
    ref_obj = logsumexp(t.ref[..., None] + t.obj[:, :, None, :], axis=1)    # [N, S, K]
    return logsumexp(ref_obj + t.words_sum, axis=-1)


def draw_reference_and_category(key, t: _Tables, c):
    """(pi_n, C^O_n) | C^R_n jointly, the word positions summed out."""
    n = c.shape[0]
    ref = jnp.take_along_axis(t.ref, c[:, None, None], axis=2)[..., 0]          # [N, J]
    words_c = jnp.take_along_axis(t.words_sum, c[:, None, None], axis=1)[:, 0]  # [N, K]
    logits = (ref[:, :, None] + t.obj + words_c[:, None, :]).reshape(n, -1)     # [N, J * K]
    flat = inverse_cdf_categorical(jax.random.uniform(key, (n,)), logits)
    k = t.obj.shape[2]
    return (flat // k).astype(jnp.int32), (flat % k).astype(jnp.int32)


def draw_word_positions(key, t: _Tables, c, c_o, word_mask):
    """(z^R_n, z^O_n) | C^R_n, C^O_n jointly (eq. 23): the pair table of the drawn concept and
    category only, [N, T, T]."""
    n, tt = t.a.shape[:2]
    a = jnp.take_along_axis(t.a, c[:, None, None], axis=2)[..., 0]            # [N, T]
    b = jnp.take_along_axis(t.b, c_o[:, None, None], axis=2)[..., 0]          # [N, T]
    distinct = ~jnp.eye(tt, dtype=bool)
    table = a[:, :, None] + jnp.where(distinct, b[:, None, :], 0.0)
    table = jnp.where(_pair_mask(word_mask), table, -jnp.inf).reshape(n, -1)  # [N, T * T]
    flat = inverse_cdf_categorical(jax.random.uniform(key, (n,)), table)
    return (flat // tt).astype(jnp.int32), (flat % tt).astype(jnp.int32)


def draw_scene_latents(key, data: DataO, sites: dict, hyper: Hyper, object_table=None) -> dict:
    """Steps 3-5 of the sweep: C^R by CRP Gibbs with every other per-scene latent summed out, then
    (pi, C^O) | C^R and (z^R, z^O) | C^R, C^O (module docstring)."""
    k1, k2, k3 = jax.random.split(key, 3)
    t = _tables(data, sites, hyper, object_table)
    c = crp_gibbs(k1, sites["C"], _concept_marginal(t), hyper.partition_prior(data.words.shape[0]))
    pi, c_o = draw_reference_and_category(k2, t, c)
    z, z_o = draw_word_positions(k3, t, c, c_o, data.word_mask)
    return dict(sites, C=c, pi=pi, C_O=c_o, z=z, z_O=z_o)


def update_discrete_o(key, data: DataO, sites: dict, hyper: Hyper) -> dict:
    """Steps 2-5 of the sweep (module docstring): nu by the collapsed MH move given C^O, then
    :func:`draw_scene_latents`."""
    k0, k1 = jax.random.split(key)
    table = log_object_table(data, omega_matrix(sites, hyper))        # omega is not moved by the nu step
    extra = jnp.take_along_axis(table, sites["C_O"][:, None, None], axis=2)[..., 0]
    sites = nu_collapsed_mh(k0, as_data(data), sites, hyper, extra=extra)
    return draw_scene_latents(k1, data, sites, hyper, table)
