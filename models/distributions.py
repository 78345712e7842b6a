"""Distributions of the ReSCAM generative model that NumPyro does not ship.

* :class:`ChineseRestaurantProcess` - eq. (8), a labelled CRP over ``num_slots`` tables.
* :class:`DirichletPartition` - the finite, Dirichlet-integrated alternative to eq. (8), scored by
  :func:`dirichlet_multinomial_logp` (also ReSCAM+O's collapsed word likelihood, inference/role_moves.py).
* :class:`RelativeLocations` - eq. (2): the reference candidate's (distance, angle) from the
  distance and directional distributions, every other candidate uniform.
* :class:`LocationWordSequence` - eq. (10): the word at position z from phi_C, the others from psi.

All of them sample (so ``numpyro.infer.Predictive`` draws prior-predictive scenes) and score.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
from jax import lax
from jax.scipy.special import gammaln, i0e
from numpyro.distributions import Distribution, constraints

LOG_2PI = math.log(2.0 * math.pi)


def log_i0(kappa):
    """log I_0(kappa), finite for kappa up to 1e4 and beyond (uses the scaled Bessel i0e)."""
    return jnp.log(i0e(kappa)) + kappa


def von_mises_logpdf(theta, loc, kappa):
    """log vM(theta | loc, kappa), eqs. (2) and (5); stable for large kappa."""
    return kappa * (jnp.cos(theta - loc) - 1.0) - LOG_2PI - jnp.log(i0e(kappa))


def normal_logpdf(x, loc, precision):
    """log N(x | loc, precision^-1), eq. (2)."""
    return 0.5 * (jnp.log(precision) - LOG_2PI) - 0.5 * precision * (x - loc) ** 2


def inverse_cdf_categorical(u, logits):
    """Categorical draw over the last axis from uniform(s) ``u`` by inverting the CDF: one uniform per
    draw instead of one Gumbel per category (measured faster for J=20, see shared notes). Categories of
    probability zero (logit -inf) are never chosen. Returns int32."""
    cdf = jnp.cumsum(jax.nn.softmax(logits, axis=-1), axis=-1)
    k = jnp.sum(cdf <= jnp.expand_dims(u, -1) * cdf[..., -1:], axis=-1)
    return jnp.minimum(k, logits.shape[-1] - 1).astype(jnp.int32)


class _PartitionPrior(Distribution):
    """A prior over labelled partitions C in {0..num_slots-1}^N, sampled sequentially."""

    is_discrete = True

    def __init__(self, num_items: int, num_slots: int, *, validate_args=None):
        self.num_items, self.num_slots = int(num_items), int(num_slots)
        super().__init__(batch_shape=(), event_shape=(self.num_items,), validate_args=validate_args)

    @constraints.dependent_property(is_discrete=True, event_dim=1)
    def support(self):
        return constraints.integer_interval(0, self.num_slots - 1)

    def seat_log_weights(self, counts):
        """log prior weight of seating one more item at each slot given the others' ``counts``."""
        raise NotImplementedError

    def truncation_log_accept(self, counts):
        """log probability that the untruncated prior would not have asked for a slot that the full
        ``counts`` cannot give (0 unless truncation applies)."""
        return jnp.zeros(())

    def sample(self, key, sample_shape=()):
        """Exact draws of ``log_prob``: sequential seating, rejected (and redrawn) when the untruncated
        prior would have opened more tables than there are slots."""

        def attempt(key):
            def body(carry, u):
                counts, log_acc = carry
                c = inverse_cdf_categorical(u, self.seat_log_weights(counts))
                return (counts.at[c].add(1), log_acc + self.truncation_log_accept(counts)), c

            init = (jnp.zeros(self.num_slots, jnp.int32), jnp.zeros(()))
            (_, log_acc), labels = lax.scan(body, init, jax.random.uniform(key, (self.num_items,)))
            return labels, log_acc

        def one(key):
            def cond(state):
                return ~state[2]

            def step(state):
                key, _, _ = state
                key, k_try, k_acc = jax.random.split(key, 3)
                labels, log_acc = attempt(k_try)
                return key, labels, jnp.log(jax.random.uniform(k_acc)) < log_acc

            init = (key, jnp.zeros(self.num_items, jnp.int32), jnp.array(False))
            return lax.while_loop(cond, step, init)[1]

        n = math.prod(sample_shape)
        keys = jax.random.split(key, max(n, 1))
        return jax.vmap(one)(keys).reshape(tuple(sample_shape) + (self.num_items,))

    def counts(self, value):
        return jnp.sum(jax.nn.one_hot(value, self.num_slots, dtype=jnp.int32), axis=-2)


class ChineseRestaurantProcess(_PartitionPrior):
    """Eq. (8): C ~ CRP(alpha) with tables carried by ``num_slots`` labels.

    p(C) = EPPF(partition of C) / (num_slots)_K, where (S)_K = S! / (S-K)! spreads each partition with
    K blocks uniformly over its labellings. A new table therefore has total weight alpha, shared
    equally by the empty slots - exactly the Gibbs weights the kernel uses (Neal 2000, Algorithm 8,
    with the empty slots as auxiliary tables). Partitions with K > num_slots have no labelling: that is
    the truncation.
    """

    arg_constraints = {"alpha": constraints.positive}

    def __init__(self, alpha, num_items: int, num_slots: int, *, validate_args=None):
        self.alpha = alpha
        super().__init__(num_items, num_slots, validate_args=validate_args)

    def seat_log_weights(self, counts):
        occupied = counts > 0
        n_empty = jnp.maximum(self.num_slots - jnp.sum(occupied), 1)
        return jnp.where(occupied, jnp.log(jnp.maximum(counts, 1)), jnp.log(self.alpha) - jnp.log(n_empty))

    def truncation_log_accept(self, counts):
        # all slots full: the untruncated CRP would open a new table with probability alpha / (i + alpha)
        i = jnp.sum(counts)
        full = jnp.all(counts > 0)
        return jnp.where(full, jnp.log(i) - jnp.log(i + self.alpha), 0.0)

    def log_prob(self, value):
        counts = self.counts(value)
        k = jnp.sum(counts > 0, axis=-1)
        eppf = (
            k * jnp.log(self.alpha)
            + jnp.sum(jnp.where(counts > 0, gammaln(jnp.maximum(counts, 1)), 0.0), axis=-1)
            + gammaln(self.alpha)
            - gammaln(self.alpha + self.num_items)
        )
        labelling = gammaln(self.num_slots + 1.0) - gammaln(self.num_slots - k + 1.0)
        return eppf - labelling


class DirichletPartition(_PartitionPrior):
    """C_n ~ Mult(w), w ~ Dir(a, ..., a) over ``num_slots`` concepts, with w integrated out."""

    arg_constraints = {"concentration": constraints.positive}

    def __init__(self, concentration, num_items: int, num_slots: int, *, validate_args=None):
        self.concentration = concentration
        super().__init__(num_items, num_slots, validate_args=validate_args)

    def seat_log_weights(self, counts):
        return jnp.log(counts + self.concentration)

    def log_prob(self, value):
        return dirichlet_multinomial_logp(self.counts(value), self.concentration)


def dirichlet_multinomial_logp(counts, concentration):
    """log p(one sequence with these category counts) under Mult(theta), theta ~ Dir(a, ..., a)
    summed out, per row of ``counts`` [..., S] -> [...] (the sequence, not the count vector: no
    multinomial coefficient). Empty categories add exactly 0, so padding costs no precision."""
    a, s = concentration, counts.shape[-1]
    n = jnp.sum(counts, axis=-1)
    return gammaln(s * a) - gammaln(s * a + n) + jnp.sum(gammaln(counts + a) - gammaln(a), axis=-1)


def uniform_location_logpdf(distance, e):
    """log U(l | 0, e) U(theta | 0, 2pi) of eq. (2) for a non-reference candidate (-inf outside)."""
    inside = (distance >= 0) & (distance <= e)
    return jnp.where(inside, -jnp.log(e) - LOG_2PI, -jnp.inf)


class RelativeLocations(Distribution):
    """Eq. (2): relative locations x'_nj = (l_nj, theta_nj) of all candidates of each scene.

    Event shape (J, 2); batch shape (N,). Candidate ``pi`` draws (l, theta) from
    N(mu, lam^-1) x vM(nu, kappa); the other real candidates (``cand_mask``) from U(0, e) x U(0, 2pi);
    padded candidates are zero and score 0.
    """

    support = constraints.real
    arg_constraints = {}

    def __init__(self, pi, mu, lam, nu, kappa, cand_mask, e, *, validate_args=None):
        self.pi, self.mu, self.lam, self.nu, self.kappa = pi, mu, lam, nu, kappa
        self.cand_mask, self.e = cand_mask, e
        n, j = cand_mask.shape
        super().__init__(batch_shape=(n,), event_shape=(j, 2), validate_args=validate_args)

    def sample(self, key, sample_shape=()):
        shape = tuple(sample_shape) + self.cand_mask.shape
        k1, k2, k3, k4 = jax.random.split(key, 4)
        l_u = jax.random.uniform(k1, shape, maxval=self.e)
        t_u = jax.random.uniform(k2, shape, maxval=2 * math.pi)
        l_r = self.mu + jax.random.normal(k3, shape[:-1]) / jnp.sqrt(self.lam)
        t_r = jnp.mod(self.nu + _von_mises_sample(k4, self.kappa, shape[:-1]), 2 * math.pi)
        is_ref = jnp.arange(shape[-1]) == jnp.expand_dims(self.pi, -1)
        dist_ = jnp.where(is_ref, l_r[..., None], l_u) * self.cand_mask
        ang = jnp.where(is_ref, t_r[..., None], t_u) * self.cand_mask
        return jnp.stack([dist_, ang], axis=-1)

    def log_prob(self, value):
        l, t = value[..., 0], value[..., 1]
        ref = normal_logpdf(l, self.mu, self.lam) + von_mises_logpdf(
            t, jnp.expand_dims(self.nu, -1), jnp.expand_dims(self.kappa, -1)
        )
        unif = uniform_location_logpdf(l, self.e)
        is_ref = jnp.arange(l.shape[-1]) == jnp.expand_dims(self.pi, -1)
        per_cand = jnp.where(is_ref, ref, unif)
        return jnp.sum(jnp.where(self.cand_mask, per_cand, 0.0), axis=-1)


def _von_mises_sample(key, kappa, shape):
    from numpyro.distributions import VonMises

    return VonMises(0.0, jnp.broadcast_to(kappa, shape)).sample(key)


class LocationWordSequence(Distribution):
    """Eq. (10): w_ni ~ Mult(phi_{C_n}) at i = z_n, Mult(psi) elsewhere; positions off ``word_mask`` are 0.

    ``phi_c`` [N, V] is phi of each scene's concept, ``psi`` [V]. Event shape (T,), batch (N,).
    """

    is_discrete = True
    arg_constraints = {}

    def __init__(self, phi_c, psi, z, word_mask, *, validate_args=None):
        self.phi_c, self.psi, self.z, self.word_mask = phi_c, psi, z, word_mask
        n, t = word_mask.shape
        super().__init__(batch_shape=(n,), event_shape=(t,), validate_args=validate_args)

    @constraints.dependent_property(is_discrete=True, event_dim=1)
    def support(self):
        return constraints.integer_interval(0, self.psi.shape[-1] - 1)

    def _is_location_slot(self):
        return jnp.arange(self.word_mask.shape[-1]) == jnp.expand_dims(self.z, -1)

    def sample(self, key, sample_shape=()):
        k1, k2 = jax.random.split(key)
        shape = tuple(sample_shape) + self.word_mask.shape
        other = jax.random.categorical(k1, jnp.log(self.psi), shape=shape)
        loc = jax.random.categorical(k2, jnp.log(self.phi_c), shape=shape[:-1])
        w = jnp.where(self._is_location_slot(), loc[..., None], other)
        return jnp.where(self.word_mask, w, 0).astype(jnp.int32)

    def log_prob(self, value):
        log_phi = jnp.log(jnp.take_along_axis(self.phi_c, value, axis=-1))
        log_psi = jnp.log(self.psi[value])
        per_pos = jnp.where(self._is_location_slot(), log_phi, log_psi)
        return jnp.sum(jnp.where(self.word_mask, per_pos, 0.0), axis=-1)


def object_position_probs(z, word_mask):
    """Eq. (23) given z^R: z^O uniform over the other real positions (z^O != z^R, section 4.2). A
    one-word utterance has no other position; there z^O = z^R and the scene has no object word (its
    word factor in :class:`LocationObjectWordSequence` is 1), so every segmentation stays possible."""
    t = word_mask.shape[-1]
    other = word_mask & (jnp.arange(t) != jnp.expand_dims(z, -1))
    alone = jnp.sum(other, -1, keepdims=True) == 0
    m = jnp.where(alone, jnp.arange(t) == jnp.expand_dims(z, -1), other).astype(jnp.float32)
    return m / jnp.sum(m, -1, keepdims=True)


class LocationObjectWordSequence(Distribution):
    """Eqs. (20)-(21): w_ni ~ Mult(phi^R_{C^R_n}) at i = z^R_n, Mult(phi^O_{C^O_n}) at i = z^O_n
    (when z^O_n != z^R_n), Mult(psi) elsewhere; positions off ``word_mask`` are 0.

    ``phi_r`` and ``phi_o`` [N, V] are the rows of each scene's concept and object category."""

    is_discrete = True
    arg_constraints = {}

    def __init__(self, phi_r, phi_o, psi, z, z_o, word_mask, *, validate_args=None):
        self.phi_r, self.phi_o, self.psi, self.z, self.z_o, self.word_mask = phi_r, phi_o, psi, z, z_o, word_mask
        n, t = word_mask.shape
        super().__init__(batch_shape=(n,), event_shape=(t,), validate_args=validate_args)

    @constraints.dependent_property(is_discrete=True, event_dim=1)
    def support(self):
        return constraints.integer_interval(0, self.psi.shape[-1] - 1)

    def _slots(self):
        pos = jnp.arange(self.word_mask.shape[-1])
        loc = pos == jnp.expand_dims(self.z, -1)
        obj = (pos == jnp.expand_dims(self.z_o, -1)) & ~loc
        return loc, obj

    def sample(self, key, sample_shape=()):
        k1, k2, k3 = jax.random.split(key, 3)
        shape = tuple(sample_shape) + self.word_mask.shape
        other = jax.random.categorical(k1, jnp.log(self.psi), shape=shape)
        loc_w = jax.random.categorical(k2, jnp.log(self.phi_r), shape=shape[:-1])
        obj_w = jax.random.categorical(k3, jnp.log(self.phi_o), shape=shape[:-1])
        loc, obj = self._slots()
        w = jnp.where(loc, loc_w[..., None], jnp.where(obj, obj_w[..., None], other))
        return jnp.where(self.word_mask, w, 0).astype(jnp.int32)

    def log_prob(self, value):
        loc, obj = self._slots()
        per_pos = jnp.where(loc, jnp.log(jnp.take_along_axis(self.phi_r, value, axis=-1)),
                            jnp.where(obj, jnp.log(jnp.take_along_axis(self.phi_o, value, axis=-1)),
                                      jnp.log(self.psi[value])))
        return jnp.sum(jnp.where(self.word_mask, per_pos, 0.0), axis=-1)
