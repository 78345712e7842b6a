"""ReSCAM+O (paper section 4.2, eqs. 17-23) as a NumPyro model: ReSCAM plus object categories and
object words. Every ReSCAM site is shared (:func:`rescam.models.rescam.concept_sites`); the new
ones, one per paper symbol (Table 3):

==========  =========  ======  ==========================================================
site        shape      eq.     meaning
==========  =========  ======  ==========================================================
``nu_O``    [K]        (19)    prior of the object categories, Dir(alpha^O)
``omega``   [K, K]     (17)    recognition-result distribution of each category: one-hot
                               (section 6.1, a constant) or Dir(omega) per row (learned)
``phi_O``   [K, V]     (22)    object-word distribution of each category, Dir(beta^O)
``C_O``     [N]        (18)    object category of each scene's reference object, Mult(nu_O)
``z_O``     [N]        (23)    position of the object word, uniform over positions != z
``o``       [N]        (17)    observed: recognition result O_{n pi_n} of the reference,
                               ``category[n, pi_n]``, ~ Mult(omega_{C_O})
``w``       [N, T]     (20-21) location word at z, object word at z_O, psi elsewhere
==========  =========  ======  ==========================================================

The recognition results of the other candidates (``category[n, j]``, j != pi_n) are data of the
scene but not modelled (eq. 17 names only the reference's). As in :mod:`rescam.models.rescam`, the
unigram rescaling of eq. (20) is a constant of the latents given the word sequences
(``utterance_log_weight``).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpyro
import numpyro.distributions as dist

from .distributions import LocationObjectWordSequence, RelativeLocations, object_position_probs
from .rescam import Hyper, _uniform_over, concept_sites

__all__ = ["rescam_o_model", "SITES_O", "OBJECT_SITES", "omega_learned"]

OBJECT_SITES = ("nu_O", "omega", "phi_O", "C_O", "z_O")
SITES_O = ("mu", "lam", "nu", "kappa", "phi", "psi", "C", "pi", "z") + OBJECT_SITES


def omega_learned(hyper: Hyper) -> bool:
    return hyper.cfg.priors.objects.omega != "one_hot"


def omega_prior(hyper: Hyper):
    """The Dirichlet of each omega_k (learned omega), or None for the one-hot omega of section 6.1."""
    conc = hyper.cfg.priors.objects.omega
    k = hyper.cfg.priors.objects.categories
    return None if conc == "one_hot" else dist.Dirichlet(jnp.full(k, float(conc)))


def rescam_o_model(x=None, w=None, *, cand_mask, word_mask, category=None, hyper: Hyper,
                   utterance_log_weight=None):
    """The ReSCAM+O generative model (eqs. 1-23). ``category`` [N, J] is each candidate's recognised
    object category (-1 for padding); ``x`` [N, J, 2] and ``w`` [N, T] are observed when given. With
    ``category`` None (prior predictive) the reference's recognition result ``o`` is drawn."""
    po = hyper.cfg.priors.objects
    n, _ = cand_mask.shape
    k, v = po.categories, hyper.vocab_size
    mu, lam, nu, kappa, phi, psi, c = concept_sites(hyper, n)
    nu_o = numpyro.sample("nu_O", dist.Dirichlet(jnp.full(k, po.alpha_O)))  # eq. (19)
    with numpyro.plate("object_categories", k):
        phi_o = numpyro.sample("phi_O", dist.Dirichlet(jnp.full(v, po.beta_O)))  # eq. (22)
        if omega_learned(hyper):
            omega = numpyro.sample("omega", omega_prior(hyper))  # eq. (17)'s parameter
    if not omega_learned(hyper):
        omega = numpyro.deterministic("omega", jnp.eye(k))  # section 6.1: one-hot
    with numpyro.plate("scenes", n):
        pi = numpyro.sample("pi", dist.Categorical(probs=_uniform_over(cand_mask)))  # eq. (7)
        z = numpyro.sample("z", dist.Categorical(probs=_uniform_over(word_mask)))  # eq. (13)
        c_o = numpyro.sample("C_O", dist.Categorical(probs=nu_o))  # eq. (18)
        z_o = numpyro.sample("z_O", dist.Categorical(probs=object_position_probs(z, word_mask)))  # eq. (23)
        numpyro.sample(  # eqs. (1)-(2)
            "x", RelativeLocations(pi, mu, lam, nu[c], kappa[c], cand_mask, hyper.e), obs=x
        )
        ref_category = None if category is None else jnp.take_along_axis(category, pi[:, None], axis=1)[:, 0]
        numpyro.sample("o", dist.Categorical(probs=omega[c_o]), obs=ref_category)  # eq. (17)
        numpyro.sample("w", LocationObjectWordSequence(phi[c], phi_o[c_o], psi, z, z_o, word_mask), obs=w)  # (20-21)
    if utterance_log_weight is not None:  # eq. (20): a constant given the word sequences
        numpyro.factor("utterance", jnp.sum(utterance_log_weight))
