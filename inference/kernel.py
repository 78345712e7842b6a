"""The ReSCAM Gibbs/MH kernel as a NumPyro ``MCMCKernel``.

One ``sample`` call is one sweep of paper section 3.3.2 over every latent of eq. (15):

1. phi (eq. 11), psi (eq. 12) by conjugate Dirichlet draws;
2. mu, lam (eqs. 3-4) by their Normal-Gamma conditional;
3. nu_s (eq. 5) by its von Mises conditional given kappa_s;
4. kappa_s (eq. 6) by random-walk Metropolis-Hastings on log kappa, step size adapted to
   ``kappa_target_accept`` during warm-up (Robbins-Monro) and frozen afterwards;
5. nu_s again, by an independence MH move with pi summed out (lets a concept change direction);
6. C_n (eq. 8) by sequential CRP Gibbs, with pi_n (eq. 7) and z_n (eq. 13) summed out;
7. pi_n and z_n given C_n.

The parameters come first so that ``init`` only draws the discrete latents (and kappa) from their
priors: it compiles in a fraction of the time a full sweep takes. Chains start with pi drawn from
the distance-only conditional at the distance mode, and (mu, lam) are held at that mode for the
first ``warmup_fixed_distance_sweeps`` warm-up sweeps; both only shape the start, so the sampled
chain after warm-up is the exact sweep above.

The data are read from the model's keyword arguments, so ``numpyro.infer.MCMC`` runs it like any
kernel. When ``w`` is [L, N, T] (L candidate word-sequence lists of Algorithm 1, one shared set of
locations) the kernel vmaps the sweep over the lists; with ``chain_method="vectorized"`` it also
vmaps over chains. All of it is one compiled program.

References: Neal (2000), *Markov chain sampling methods for Dirichlet process mixture models*,
Algorithm 8 (empty slots as auxiliary tables); Sagara et al., sections 3.2-3.3.2.

**Example**

.. doctest::

    >>> import jax, jax.numpy as jnp
    >>> from numpyro.infer import MCMC
    >>> from rescam.config import load_config
    >>> from rescam.models.rescam import Hyper, rescam_model
    >>> from rescam.inference.kernel import ReSCAMGibbs
    >>> x = jnp.stack([jnp.ones((6, 2)), jnp.zeros((6, 2))], -1)    # 6 scenes, 2 candidates
    >>> w = jnp.array([[0, 1]] * 3 + [[0, 2]] * 3)                  # 3 words
    >>> mcmc = MCMC(ReSCAMGibbs(), num_warmup=5, num_samples=5, num_chains=2,
    ...             chain_method="vectorized", progress_bar=False)
    >>> mcmc.run(jax.random.PRNGKey(0), x=x, w=w, cand_mask=jnp.ones((6, 2), bool),
    ...          word_mask=jnp.ones((6, 2), bool), hyper=Hyper(load_config(), 3))
    >>> mcmc.get_samples()["C"].shape
    (10, 6)
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
from numpyro.infer.mcmc import MCMCKernel
from numpyro.infer.util import log_density
from numpyro.util import is_prng_key

from rescam.models.rescam import Hyper, rescam_model

from .conditionals import Data, distance_mode, draw_initial_reference, update_discrete, update_parameters

__all__ = ["ReSCAMGibbs", "ReSCAMGibbsState", "data_from_kwargs", "initial_partition", "no_moves"]


class ReSCAMGibbsState(NamedTuple):
    """State of one chain. With L word lists, every field but ``i`` and ``rng_key`` has a leading [L]."""

    i: jax.Array  # sweeps done (int32)
    sites: dict  # mu, lam, nu, kappa, phi, psi, C, pi, z
    log_step: jax.Array  # log of the random-walk step on log kappa
    accept_prob: jax.Array  # mean MH acceptance probability of kappa in the last sweep
    log_joint: jax.Array  # log density of the model at ``sites`` (eqs. 2-13)
    n_occupied: jax.Array  # concepts with at least one scene (int32)
    move_accepted: jax.Array  # flags of the whole-chain moves of the last sweep: [3] for ReSCAM+O's
    #                           role exchanges (role_moves.MOVES) when inference.role_moves, else [0]
    distance_start: jax.Array  # (mu, lam) at the distance mode, held for the first warm-up sweeps
    rng_key: jax.Array


def data_from_kwargs(model_kwargs: dict) -> tuple[Data, Hyper]:
    """The kernel's view of ``rescam_model``'s keyword arguments."""
    x, w = model_kwargs["x"], model_kwargs["w"]
    word_mask = jnp.asarray(model_kwargs["word_mask"], bool)
    w = jnp.asarray(w, jnp.int32)
    data = Data(
        distance=jnp.asarray(x[..., 0], jnp.float32),
        angle=jnp.asarray(x[..., 1], jnp.float32),
        cand_mask=jnp.asarray(model_kwargs["cand_mask"], bool),
        words=w,
        word_mask=jnp.broadcast_to(word_mask, w.shape),
    )
    return data, model_kwargs["hyper"]


class ReSCAMGibbs(MCMCKernel):
    """Gibbs/MH sampler for ReSCAM (see the module docstring for the sweep and an example)."""

    sample_field = "sites"

    def __init__(self, model=rescam_model):
        self._model = model
        self._num_warmup = 0

    @property
    def model(self):
        return self._model

    @property
    def default_fields(self):
        return ("sites",)

    # ---- init -------------------------------------------------------------------------------
    def init(self, rng_key, num_warmup, init_params, model_args, model_kwargs):
        if init_params is not None:
            raise NotImplementedError("ReSCAMGibbs draws its own initial state; init_params is not used")
        self._num_warmup = int(num_warmup)
        data, hyper = self.data_from_kwargs(model_kwargs)
        # cached jitted functions with the data as arguments: one trace per shape per process
        init_one, init_many = _init_functions(type(self))
        return (init_one if is_prng_key(rng_key) else init_many)(rng_key, data, hyper)

    # The data of the kernel and its vmap axes over word lists (subclasses add observations).
    @staticmethod
    def data_from_kwargs(model_kwargs: dict):
        return data_from_kwargs(model_kwargs)

    @staticmethod
    def list_axes():
        return _list_axes()

    @classmethod
    def _init_chain(cls, key, data: Data, hyper: Hyper):
        k_state, k_lists = jax.random.split(key)
        if data.words.ndim == 2:
            lists = cls._init_list(k_lists, data, hyper)
        else:
            keys = jax.random.split(k_lists, data.words.shape[0])
            lists = jax.vmap(cls._init_list, in_axes=(0, cls.list_axes(), None))(keys, data, hyper)
        return ReSCAMGibbsState(jnp.zeros((), jnp.int32), *lists, k_state)  # lists: 7 per-list fields

    @staticmethod
    def _init_list(key, data: Data, hyper: Hyper):
        """C, z and kappa from their priors, pi from the distance-only conditional at the distance
        mode (:func:`draw_initial_reference`). The other sites are placeholders of the right shape
        and dtype: the first sweep draws them from their conditionals before anything reads them."""
        k = jax.random.split(key, 4)
        n, s, v = data.words.shape[0], hyper.s_max, hyper.vocab_size
        u = jax.random.uniform
        f32 = jnp.float32
        mode_mu, mode_sd = distance_mode(data, hyper.e)
        start = jnp.stack([mode_mu, 1.0 / mode_sd**2]).astype(f32)
        sites = {
            "mu": start[0], "lam": start[1], "nu": jnp.zeros(s, f32),
            "kappa": hyper.kappa_prior().sample(k[3], (s,)).astype(f32),
            "phi": jnp.full((s, v), 1.0 / v, f32), "psi": jnp.full(v, 1.0 / v, f32),
            "C": initial_partition(k[0], n, hyper),
            "pi": draw_initial_reference(k[1], data, hyper.e),
            "z": _uniform_index(u(k[2], (n,)), data.word_mask),
        }
        step0 = jnp.log(f32(hyper.cfg.inference.kappa_init_step))
        no_joint = jnp.array(jnp.nan, f32)  # not a draw of the chain yet
        return sites, step0, jnp.zeros((), f32), no_joint, _occupied(sites, hyper), no_moves(), start

    # ---- sample -----------------------------------------------------------------------------
    def sample(self, state, model_args, model_kwargs):
        data, hyper = self.data_from_kwargs(model_kwargs)
        if is_prng_key(state.rng_key):
            return self._sample_chain(state, data, hyper)
        return jax.vmap(self._sample_chain, in_axes=(0, None, None))(state, data, hyper)

    def _sample_chain(self, state: ReSCAMGibbsState, data: Data, hyper: Hyper):
        key, k_sweep = jax.random.split(state.rng_key)
        args = (state.sites, state.log_step, state.distance_start, state.i, data, hyper)
        if data.words.ndim == 2:
            out = self._sweep(k_sweep, *args)
        else:
            keys = jax.random.split(k_sweep, data.words.shape[0])
            out = jax.vmap(self._sweep, in_axes=(0, 0, 0, 0, None, self.list_axes(), None))(keys, *args)
        return ReSCAMGibbsState(state.i + 1, *out, state.distance_start, key)

    def _sweep(self, key, sites, log_step, start, i, data: Data, hyper: Hyper):
        k1, k2 = jax.random.split(key)
        sites, info = update_parameters(k1, data, sites, hyper, jnp.exp(log_step))
        sites = self._hold_distance(sites, start, i, hyper)
        sites = update_discrete(k2, data, sites, hyper)
        log_step = self._adapt(log_step, info.accept_prob, i, hyper)
        return (sites, log_step, info.accept_prob, self._log_joint(data, hyper, sites), _occupied(sites, hyper),
                no_moves())

    def _hold_distance(self, sites, start, i, hyper: Hyper):
        """During the first ``warmup_fixed_distance_sweeps`` warm-up sweeps, (mu, lam) stay at the
        distance mode instead of their conditional draw, so the references, concepts and angles
        settle where the reference distances are tight. Without it about 1 chain in 10 at J = 20
        fell into a mode where mu, lam describe distractors (mu ~ 1.8, reference accuracy 0.1) and
        never left. Warm-up draws are discarded; afterwards every sweep is the exact Gibbs sweep."""
        n_fixed = min(hyper.cfg.inference.warmup_fixed_distance_sweeps, self._num_warmup)
        hold = i < n_fixed
        return dict(sites, mu=jnp.where(hold, start[0], sites["mu"]), lam=jnp.where(hold, start[1], sites["lam"]))

    def _adapt(self, log_step, accept_prob, i, hyper: Hyper):
        """Robbins-Monro on the log step during warm-up only (afterwards the chain is a fixed kernel)."""
        target = hyper.cfg.inference.kappa_target_accept
        new = log_step + (accept_prob - target) / (i.astype(jnp.float32) + 1.0) ** 0.6
        return jnp.where(i < self._num_warmup, new, log_step).astype(jnp.float32)

    def _log_joint(self, data: Data, hyper: Hyper, sites: dict):
        return log_density(self._model, (), self._model_kwargs(data, hyper), sites)[0].astype(jnp.float32)

    @staticmethod
    def _model_kwargs(data: Data, hyper: Hyper) -> dict:
        return dict(x=jnp.stack([data.distance, data.angle], -1), w=data.words, cand_mask=data.cand_mask,
                    word_mask=data.word_mask, hyper=hyper)

    def get_diagnostics_str(self, state):
        return f"kappa acc. {jnp.mean(state.accept_prob):.2f}"


def initial_partition(key, n: int, hyper: Hyper):
    """C at a chain's start (``inference.init_partition``): a draw of eq. (8)'s CRP, or every scene
    at a uniform label of the s_max ("spread").  Single-site Gibbs empties a surplus concept one
    scene at a time, but must grow a new one from a single scene to split a merged one, which at a
    small alpha^R it rarely does within Table 8's 150 sweeps: a chain started from the prior's one
    or two concepts can stay with two true concepts in one.  Overdispersed starts are also what
    R-hat across chains assumes (Gelman & Rubin 1992).  The stationary distribution is the same."""
    if hyper.cfg.inference.init_partition == "spread":
        return jax.random.randint(key, (n,), 0, hyper.s_max, dtype=jnp.int32)
    return hyper.partition_prior(n).sample(key).astype(jnp.int32)


@functools.lru_cache(maxsize=None)
def _init_functions(kernel_class):
    """Jitted ``_init_chain`` of a kernel class for one key and for a batch of keys (vectorized
    chains); built once per class, so every ``init`` of a shape after the first reuses its trace."""
    init = kernel_class._init_chain
    return jax.jit(init), jax.jit(jax.vmap(init, in_axes=(0, None, None)))


def no_moves():
    """``move_accepted`` of a sweep without whole-chain moves (ReSCAM; ReSCAM+O with role_moves off)."""
    return jnp.zeros((0,), bool)


def _list_axes() -> Data:
    """vmap axes of :class:`Data` over word lists: locations shared, words per list."""
    return Data(distance=None, angle=None, cand_mask=None, words=0, word_mask=0)


def _uniform_index(u, mask):
    return jnp.minimum(jnp.floor(u * jnp.sum(mask, -1)), jnp.sum(mask, -1) - 1).astype(jnp.int32)


def _occupied(sites: dict, hyper: Hyper):
    return jnp.sum(jnp.zeros(hyper.s_max, jnp.int32).at[sites["C"]].add(1) > 0).astype(jnp.int32)
