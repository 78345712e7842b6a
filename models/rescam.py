"""ReSCAM (paper section 3.2, eqs. 1-14) as a NumPyro model over arrays.

Sites, one per paper symbol (see docs/model.md):

=========  =========  ======  ====================================================
site       shape      eq.     meaning
=========  =========  ======  ====================================================
``lam``    []         (4)     precision of the distance distribution, Gamma(a0, b0)
``mu``     []         (3)     mean distance, Normal(mu0, 1/(lambda0 lam))
``nu``     [S]        (5)     mean angle of each concept, vM(nu0, kappa0)
``kappa``  [S]        (6)     concentration of each concept (log-normal by default)
``phi``    [S, V]     (11)    location-word distribution of each concept, Dir(beta^R)
``psi``    [V]        (12)    concept-independent word distribution, Dir(beta^psi)
``C``      [N]        (8)     concept of each scene, CRP(alpha) over S = s_max labels
``pi``     [N]        (7)     reference candidate of each scene, uniform over its J_n
``z``      [N]        (13)    position of the location word, uniform over the T_n words
``x``      [N, J, 2]  (1-2)   observed (distance, angle) relative to each candidate
``w``      [N, T]     (9-10)  observed word ids
=========  =========  ======  ====================================================

Eq. (9)'s unigram rescaling multiplies the word term by p(w_n | L) / prod_i p(w_ni), and eq. (14)
adds p(y_n | w_n, A); for given word sequences both are constants of the latents, so they enter
only as the optional ``utterance_log_weight`` [N] factor (the lexicon supplies it).
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpyro
import numpyro.distributions as dist

from rescam.config import RescamConfig

from .distributions import (
    ChineseRestaurantProcess,
    DirichletPartition,
    LocationWordSequence,
    RelativeLocations,
)

__all__ = ["Hyper", "rescam_model", "concept_sites", "SITES"]

SITES = ("mu", "lam", "nu", "kappa", "phi", "psi", "C", "pi", "z")


@dataclass(frozen=True)
class Hyper:
    """Static hyperparameters of eqs. (2)-(13) (hashable, so it can be a static jit argument)."""

    cfg: RescamConfig
    vocab_size: int

    @property
    def s_max(self) -> int:
        return self.cfg.model.s_max

    @property
    def e(self) -> float:
        return self.cfg.model.distractor_max_distance

    def kappa_prior(self) -> dist.Distribution:
        return self.cfg.priors.kappa.build()

    def partition_prior(self, num_items: int):
        p = self.cfg.priors.partition
        if p.family == "crp":
            return ChineseRestaurantProcess(p.alpha, num_items, self.s_max)
        return DirichletPartition(p.concentration, num_items, self.s_max)


# A pytree without leaves: Hyper can ride along the model's keyword arguments through jit and the
# sampling loop (``MCMC(..., jit_model_args=True)``) as static structure, so the data stay traced
# arguments and one compiled sweep serves every data set of the same shape.
jax.tree_util.register_pytree_node(Hyper, lambda h: ((), (h.cfg, h.vocab_size)), lambda aux, _: Hyper(*aux))


def rescam_model(x=None, w=None, *, cand_mask, word_mask, hyper: Hyper, utterance_log_weight=None):
    """The ReSCAM generative model (eqs. 1-14). ``x`` [N, J, 2] and ``w`` [N, T] are observed when given;
    with both None, ``numpyro.infer.Predictive`` draws prior-predictive scenes of the masks' shape."""
    n, _ = cand_mask.shape
    mu, lam, nu, kappa, phi, psi, c = concept_sites(hyper, n)
    with numpyro.plate("scenes", n):
        pi = numpyro.sample("pi", dist.Categorical(probs=_uniform_over(cand_mask)))  # eq. (7)
        z = numpyro.sample("z", dist.Categorical(probs=_uniform_over(word_mask)))  # eq. (13)
        numpyro.sample(  # eqs. (1)-(2)
            "x", RelativeLocations(pi, mu, lam, nu[c], kappa[c], cand_mask, hyper.e), obs=x
        )
        numpyro.sample("w", LocationWordSequence(phi[c], psi, z, word_mask), obs=w)  # eqs. (9)-(10)
    if utterance_log_weight is not None:  # eqs. (9) and (14): constants given the word sequences
        numpyro.factor("utterance", jnp.sum(utterance_log_weight))


def concept_sites(hyper: Hyper, n: int):
    """The sites ReSCAM and ReSCAM+O share, in this order: lam, mu (eqs. 3-4), nu, kappa, phi (eqs.
    5, 6, 11, one per concept), psi (eq. 12) and the partition C (eq. 8)."""
    pr = hyper.cfg.priors
    s, v = hyper.s_max, hyper.vocab_size
    lam = numpyro.sample("lam", dist.Gamma(pr.distance.a0, pr.distance.b0))  # eq. (4)
    mu = numpyro.sample(  # eq. (3)
        "mu", dist.Normal(pr.distance.mu0, 1.0 / jnp.sqrt(pr.distance.lambda0 * lam))
    )
    with numpyro.plate("concepts", s):
        nu = numpyro.sample("nu", dist.VonMises(pr.nu.loc, pr.nu.concentration))  # eq. (5)
        kappa = numpyro.sample("kappa", hyper.kappa_prior())  # eq. (6)
        phi = numpyro.sample("phi", dist.Dirichlet(jnp.full(v, pr.words.beta_R)))  # eq. (11)
    psi = numpyro.sample("psi", dist.Dirichlet(jnp.full(v, pr.words.beta_psi)))  # eq. (12)
    c = numpyro.sample("C", hyper.partition_prior(n))  # eq. (8)
    return mu, lam, nu, kappa, phi, psi, c


def _uniform_over(mask):
    m = mask.astype(jnp.float32)
    return m / jnp.sum(m, axis=-1, keepdims=True)
