"""The ReSCAM+O Gibbs/MH kernel (paper section 4.2) as a NumPyro ``MCMCKernel``.

:class:`ReSCAMOGibbs` is :class:`~rescam.inference.kernel.ReSCAMGibbs` with the object part of
the model: its state holds every ReSCAM site plus ``nu_O``, ``phi_O``, ``C_O``, ``z_O`` (and
``omega`` when omega is learned, ``priors.objects.omega`` a number), and one ``sample`` call is
the sweep of :mod:`rescam.inference.conditionals_o`. Warm-up adaptation, the held distance start,
vectorised chains and word lists are the ReSCAM kernel's. With ``inference.role_moves`` (the
default) each sweep starts with the role-exchange moves of :mod:`.role_moves`, which exchange the
location, object and concept-independent word roles of all scenes at once; the sweep's conjugate
draws of phi, psi and phi^O, which those moves sum out, follow them at once; the state's
``move_accepted`` [3] says which of the three moves the last sweep accepted (``rescam diagnose``
reports their rates).

References: Sagara et al., sections 4.2-4.3; van Dyk & Park (2008), *Partially collapsed Gibbs
samplers* (steps that sum latents out are followed by exact draws of those latents).

**Example**

.. doctest::

    >>> import jax, jax.numpy as jnp
    >>> from numpyro.infer import MCMC
    >>> from rescam.config import load_config
    >>> from rescam.models.rescam import Hyper
    >>> from rescam.inference.kernel_o import ReSCAMOGibbs
    >>> x = jnp.stack([jnp.ones((6, 2)), jnp.zeros((6, 2))], -1)    # 6 scenes, 2 candidates
    >>> w = jnp.array([[0, 1, 3]] * 3 + [[0, 2, 4]] * 3)            # 5 words
    >>> category = jnp.array([[0, 1]] * 3 + [[1, 0]] * 3)
    >>> mcmc = MCMC(ReSCAMOGibbs(), num_warmup=5, num_samples=5, num_chains=2,
    ...             chain_method="vectorized", progress_bar=False)
    >>> mcmc.run(jax.random.PRNGKey(0), x=x, w=w, cand_mask=jnp.ones((6, 2), bool),
    ...          word_mask=jnp.ones((6, 3), bool), category=category, hyper=Hyper(load_config(), 5))
    >>> mcmc.get_samples()["C_O"].shape
    (10, 6)
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from rescam.models.distributions import inverse_cdf_categorical, object_position_probs
from rescam.models.rescam import Hyper
from rescam.models.rescam_o import omega_learned, rescam_o_model

from .conditionals import update_parameters
from .conditionals_o import DataO, as_data, draw_object_parameters, object_word_mask, update_discrete_o
from .kernel import ReSCAMGibbs, _occupied, data_from_kwargs, no_moves
from .role_moves import MOVES, exchange_roles

__all__ = ["ReSCAMOGibbs", "data_o_from_kwargs"]


def data_o_from_kwargs(model_kwargs: dict) -> tuple[DataO, Hyper]:
    """The kernel's view of ``rescam_o_model``'s keyword arguments."""
    data, hyper = data_from_kwargs(model_kwargs)
    category = jnp.asarray(model_kwargs["category"], jnp.int32)
    return DataO(*data, category=category), hyper


class ReSCAMOGibbs(ReSCAMGibbs):
    """Gibbs/MH sampler for ReSCAM+O (see the module docstring and :mod:`.conditionals_o`)."""

    def __init__(self, model=rescam_o_model):
        super().__init__(model)

    @staticmethod
    def data_from_kwargs(model_kwargs: dict):
        return data_o_from_kwargs(model_kwargs)

    @staticmethod
    def list_axes():
        return DataO(distance=None, angle=None, cand_mask=None, words=0, word_mask=0, category=None)

    @staticmethod
    def _init_list(key, data: DataO, hyper: Hyper):
        """ReSCAM's start, plus C^O and z^O from their priors given pi and z: C^O is the reference's
        recognised category under the one-hot omega (the only value of non-zero density), else
        uniform; the object parameters are placeholders drawn by the first sweep."""
        k_base, k_c, k_z = jax.random.split(key, 3)
        sites, *rest, _, start = ReSCAMGibbs._init_list(k_base, as_data(data), hyper)
        k, v, n = hyper.cfg.priors.objects.categories, hyper.vocab_size, data.words.shape[0]
        ref_cat = jnp.take_along_axis(data.category, sites["pi"][:, None], axis=1)[:, 0]
        uniform_c = jnp.floor(jax.random.uniform(k_c, (n,)) * k).astype(jnp.int32)
        sites = dict(sites, nu_O=jnp.full(k, 1.0 / k, jnp.float32), phi_O=jnp.full((k, v), 1.0 / v, jnp.float32),
                     C_O=uniform_c if omega_learned(hyper) else jnp.clip(ref_cat, 0, k - 1).astype(jnp.int32),
                     z_O=inverse_cdf_categorical(jax.random.uniform(k_z, (n,)),
                                                 jnp.log(object_position_probs(sites["z"], data.word_mask))))
        if omega_learned(hyper):
            sites["omega"] = jnp.full((k, k), 1.0 / k, jnp.float32)
        moves = jnp.zeros(len(MOVES), bool) if hyper.cfg.inference.role_moves else no_moves()
        return (sites, *rest, moves, start)

    def _sweep(self, key, sites, log_step, start, i, data: DataO, hyper: Hyper):
        moves = no_moves()
        if hyper.cfg.inference.role_moves:
            # phi, psi and phi^O are summed out by the moves and redrawn right below (role_moves.py);
            # the key is split off first so that without the moves the draws are those of before
            key, k_roles = jax.random.split(key)
            sites, moves = exchange_roles(k_roles, data, sites, hyper)
        k1, k2, k3 = jax.random.split(key, 3)
        # psi (eq. 12) counts neither the location word nor the object word
        masked = as_data(object_word_mask(data, sites["z"], sites["z_O"]))
        sites, info = update_parameters(k1, masked, sites, hyper, jnp.exp(log_step))
        sites = draw_object_parameters(k2, data, sites, hyper)
        sites = self._hold_distance(sites, start, i, hyper)
        sites = update_discrete_o(k3, data, sites, hyper)
        log_step = self._adapt(log_step, info.accept_prob, i, hyper)
        return (sites, log_step, info.accept_prob, self._log_joint(data, hyper, sites), _occupied(sites, hyper),
                moves)

    @staticmethod
    def _model_kwargs(data: DataO, hyper: Hyper) -> dict:
        return dict(ReSCAMGibbs._model_kwargs(data, hyper), category=data.category)
