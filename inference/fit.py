"""Concept learning (paper section 3.3.2): run :class:`ReSCAMGibbs` under ``numpyro.infer.MCMC``.

:func:`fit` takes :class:`~rescam.scenes.arrays.SceneArrays` (and optionally L word lists [L, N, T]),
runs vectorised chains, and returns NumPy samples; :func:`to_inference_data` turns them into ArviZ
data; :func:`convergence` gives R-hat / ESS of the permutation-invariant quantities.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass

import arviz as az
import jax
import jax.numpy as jnp
import numpy as np
from numpyro.infer import MCMC

from rescam.config import ConfigError, RescamConfig
from rescam.jaxsetup import configure_jax
from rescam.models.rescam import SITES, Hyper, rescam_model
from rescam.models.rescam_o import OBJECT_SITES, rescam_o_model
from rescam.scenes.arrays import SceneArrays

from .kernel import ReSCAMGibbs
from .kernel_o import ReSCAMOGibbs
from .role_moves import MOVES

# ArviZ takes a Numba code path when Numba is installed (the segmenter needs it), and that
# path's MCSE of the sd converts a 1-element array with float(), an error on numpy >= 2.4.
az.Numba.disable_numba()

__all__ = ["Fit", "fit", "check_data", "model_kwargs", "to_inference_data", "convergence", "role_move_rates",
           "draws", "MODELS"]

#: The models ``fit`` learns, with their kernels: ReSCAM (section 3) and ReSCAM+O (section 4).
MODELS = {"rescam": (rescam_model, ReSCAMGibbs), "rescam+o": (rescam_o_model, ReSCAMOGibbs)}

STATS = ("log_joint", "n_occupied", "accept_prob", "move_accepted")
DIMS = {
    "nu": ["concept"], "kappa": ["concept"], "phi": ["concept", "word"], "psi": ["word"],
    "C": ["scene"], "pi": ["scene"], "z": ["scene"],
    "nu_O": ["category"], "omega": ["category", "recognised"], "phi_O": ["category", "word"],
    "C_O": ["scene"], "z_O": ["scene"], "role_move_accepted": ["move"],
}
INVARIANT = ("mu", "lam", "log_joint", "n_occupied")  # diagnosable under label switching


@dataclass(frozen=True)
class Fit:
    """Posterior draws: ``samples[site]`` is [chains, draws, (lists,) ...]; ``stats`` likewise."""

    samples: dict
    stats: dict
    hyper: Hyper
    n_lists: int | None  # None: one list without a list axis
    seconds: float


def check_data(arrays: SceneArrays, cfg: RescamConfig, model: str = "rescam") -> None:
    """Model-level checks the scene format cannot make: eq. (2) needs every non-reference distance
    in [0, e], so a scene with two candidates beyond e has zero likelihood; ReSCAM+O needs every
    candidate's recognised category in 0 .. K-1 (eq. 17)."""
    arrays.validate()
    if model == "rescam+o":
        k = cfg.priors.objects.categories
        bad = np.argwhere(arrays.cand_mask & ((arrays.category < 0) | (arrays.category >= k)))
        if bad.size:
            n, j = (int(i) for i in bad[0])
            raise ConfigError(
                f"category: {arrays.scene_ids[n]} candidate {j} has category {int(arrays.category[n, j])}, but "
                f"ReSCAM+O needs every candidate's recognised category in 0..{k - 1} "
                f"(priors.objects.categories = {k})")
    e = cfg.model.distractor_max_distance
    beyond = np.sum((arrays.distance > e) & arrays.cand_mask, axis=1)
    bad = np.flatnonzero(beyond >= 2)
    if bad.size:
        n = int(bad[0])
        raise ConfigError(
            f"model.distractor_max_distance: {arrays.scene_ids[n]} has {int(beyond[n])} candidates "
            f"farther than e={e} m, but eq. (2) allows at most one (the reference); raise e"
        )


def model_kwargs(arrays: SceneArrays, hyper: Hyper, words=None, word_mask=None, model: str = "rescam") -> dict:
    """Keyword arguments of :func:`rescam_model` / :func:`rescam_o_model` (and so of the kernel)."""
    kw = dict(
        x=jnp.asarray(arrays.x, jnp.float32),
        w=jnp.asarray(arrays.words if words is None else words, jnp.int32),
        cand_mask=jnp.asarray(arrays.cand_mask),
        word_mask=jnp.asarray(arrays.word_mask if word_mask is None else word_mask),
        hyper=hyper,
    )
    if model == "rescam+o":
        kw["category"] = jnp.asarray(arrays.category, jnp.int32)
    return kw


DRIVERS = ("mcmc", "scan")


def fit(arrays: SceneArrays, cfg: RescamConfig, *, words=None, word_mask=None, vocab_size=None,
        seed: int | None = None, driver: str = "mcmc", model: str = "rescam") -> Fit:
    """Learn concepts from ``arrays`` (TRUEWORDS) or from L word lists ``words`` [L, N, T], with
    ``model`` ReSCAM or ReSCAM+O (``"rescam+o"``, which also reads ``arrays.category``).

    ``driver="mcmc"`` runs :class:`ReSCAMGibbs` under ``numpyro.infer.MCMC``; ``"scan"`` runs the
    same kernel, the same keys and the same sweeps in :func:`run_chains`, one jitted program that
    is traced once per shape per process (``MCMC.run`` lowers its loop anew on every call, about
    1 s each; Algorithm 1 makes 21 fits per trial). Both give the same draws
    (``tests/test_driver.py``)."""
    configure_jax()
    if driver not in DRIVERS:
        raise ValueError(f"driver: unknown driver {driver!r} (choose from {', '.join(DRIVERS)})")
    if model not in MODELS:
        raise ValueError(f"model: unknown model {model!r} (choose from {', '.join(MODELS)})")
    check_data(arrays, cfg, model)
    inf = cfg.inference
    hyper = Hyper(cfg, int(vocab_size or arrays.vocab_size))
    kwargs = model_kwargs(arrays, hyper, words, word_mask, model)
    key = jax.random.PRNGKey(inf.seed if seed is None else seed)
    start = time.perf_counter()
    if driver == "mcmc":
        mcmc = _mcmc(inf.num_warmup, inf.num_samples, inf.num_chains, model)
        mcmc.run(key, extra_fields=STATS, **kwargs)
        _bound_memory_maps()
        samples = jax.tree.map(np.asarray, mcmc.get_samples(group_by_chain=True))
        stats = {k: np.asarray(v) for k, v in mcmc.get_extra_fields(group_by_chain=True).items()}
    else:
        samples, stats = jax.tree.map(np.asarray, run_chains(key, kwargs, inf.num_warmup, inf.num_samples,
                                                             inf.num_chains, MODELS[model][1]))
    n_lists = kwargs["w"].shape[0] if kwargs["w"].ndim == 3 else None
    return Fit(samples, stats, hyper, n_lists, time.perf_counter() - start)


@functools.partial(jax.jit, static_argnums=(2, 3, 4, 5))
def run_chains(key, kwargs: dict, num_warmup: int, num_samples: int, num_chains: int, kernel_class=ReSCAMGibbs):
    """What ``MCMC(ReSCAMGibbs(), ..., chain_method="vectorized").run(key, **kwargs)`` computes,
    as one jitted function of the data: the same key split into chains, the same ``init``, the
    same ``sample`` calls; ``lax.scan`` over the sweeps keeps the draws after warm-up.
    Returns (samples, stats) shaped [chains, draws, ...] like ``get_samples(group_by_chain=True)``."""
    kernel = kernel_class()
    keys = key if num_chains == 1 else jax.random.split(key, num_chains)
    state = kernel.init(keys, num_warmup, None, (), kwargs)

    def sweep(state, _):
        state = kernel.sample(state, (), kwargs)
        return state, (state.sites, {k: getattr(state, k) for k in STATS})

    state, _ = jax.lax.scan(lambda s, _: (kernel.sample(s, (), kwargs), None), state, None, length=num_warmup)
    _, (samples, stats) = jax.lax.scan(sweep, state, None, length=num_samples)
    lead = (lambda a: a[None]) if num_chains == 1 else (lambda a: jnp.swapaxes(a, 0, 1))  # noqa: E731
    return jax.tree.map(lead, samples), jax.tree.map(lead, stats)


def _bound_memory_maps(share: float = 0.5) -> None:
    """Clear JAX's caches when this process holds more than ``share`` of ``vm.max_map_count``.

    Each ``MCMC.run`` lowers its sampling loop anew and loads the compiled program (from the
    persistent cache), and JAX keeps the old ones alive; each holds about a thousand memory
    mappings. At Linux's default limit (65530) LLVM then fails with "Cannot allocate memory" and
    the process dies: an Algorithm 1 trial makes 21 runs, so a grid worker died in its third trial.
    Clearing costs one more cache read on the next run; the sampled numbers do not change."""
    try:
        with open("/proc/sys/vm/max_map_count") as f:
            limit = int(f.read())
        with open("/proc/self/maps") as f:
            used = sum(1 for _ in f)
    except (OSError, ValueError):       # not Linux
        return
    if used > share * limit:
        jax.clear_caches()


@functools.lru_cache(maxsize=16)
def _mcmc(num_warmup: int, num_samples: int, num_chains: int, model: str = "rescam") -> MCMC:
    """One ``MCMC`` per run length, reused: with ``jit_model_args`` the data (and the static
    ``Hyper``) are arguments of the sampling loop, so a second fit of the same shape in this
    process reuses the traced and compiled loop (Algorithm 1 fits K lists 21 times per trial), and
    a new process reads it from the persistent cache. Each ``run`` starts fresh chains."""
    model_fn, kernel_class = MODELS[model]
    return MCMC(kernel_class(model_fn), num_warmup=num_warmup, num_samples=num_samples,
                num_chains=num_chains, chain_method="vectorized", progress_bar=False, jit_model_args=True)


def draws(fit: Fit, list_index: int | None = None, chains: bool = False) -> tuple[dict, dict]:
    """Samples and stats of one list; chains flattened into one draws axis unless ``chains``."""
    pick = (lambda a: a[:, :, list_index]) if fit.n_lists is not None else (lambda a: a)  # noqa: E731
    if fit.n_lists is not None and list_index is None:
        raise ValueError("list_index: required when the fit has several word lists")
    # explicit length, not -1: move_accepted of a kernel without moves has zero size
    flat = (lambda a: a) if chains else (lambda a: a.reshape((a.shape[0] * a.shape[1],) + a.shape[2:]))  # noqa: E731
    return ({k: flat(pick(v)) for k, v in fit.samples.items()},
            {k: flat(pick(v)) for k, v in fit.stats.items()})


def to_inference_data(fit: Fit, list_index: int | None = None, vocab=None) -> az.InferenceData:
    """ArviZ InferenceData of one list: every site in ``posterior``, kernel stats in ``sample_stats``."""
    samples, stats = draws(fit, list_index, chains=True)
    coords = {"concept": np.arange(fit.hyper.s_max)}
    if vocab is not None:
        coords["word"] = list(vocab)
    if "C_O" in samples:
        k = fit.hyper.cfg.priors.objects.categories
        coords.update(category=np.arange(k), recognised=np.arange(k))
    sample_stats = {"log_joint": stats["log_joint"], "n_occupied": stats["n_occupied"],
                    "kappa_accept_prob": stats["accept_prob"]}
    if stats.get("move_accepted", np.empty(0)).shape[-1]:
        # ReSCAM+O with inference.role_moves: was each role exchange accepted in the draw's sweep
        sample_stats["role_move_accepted"] = stats["move_accepted"]
        coords["move"] = list(MOVES)
    return az.from_dict(posterior={k: samples[k] for k in SITES + OBJECT_SITES if k in samples},
                        sample_stats=sample_stats, coords=coords, dims=DIMS)


def convergence(idata: az.InferenceData, threshold: float = 1.01) -> dict:
    """Rank-normalised split R-hat and bulk / tail ESS of the permutation-invariant quantities
    (mu, lam, log joint density, number of occupied concepts); labels (nu, kappa, C) switch, so
    their raw R-hat is meaningless."""
    ds = idata.posterior[["mu", "lam"]].assign(
        log_joint=idata.sample_stats["log_joint"], n_occupied=idata.sample_stats["n_occupied"]
    )
    rhat, bulk, tail = az.rhat(ds), az.ess(ds, method="bulk"), az.ess(ds, method="tail")
    out = {}
    for name in INVARIANT:
        r = float(rhat[name])
        out[name] = {"rhat": r, "ess_bulk": float(bulk[name]), "ess_tail": float(tail[name]),
                     "converged": bool(np.isfinite(r) and r < threshold)}
    out["rhat_threshold"] = threshold
    out["kappa_accept_prob"] = float(idata.sample_stats["kappa_accept_prob"].mean())
    if "role_move_accepted" in idata.sample_stats:
        out["role_move_accept_rate"] = role_move_rates(idata.sample_stats)[0]
    return out


def role_move_rates(sample_stats) -> tuple[dict[str, float], dict[str, tuple[float, ...]]]:
    """Share of draws whose sweep accepted each role exchange (``sample_stats.role_move_accepted``,
    ReSCAM+O with ``inference.role_moves``): ({move: over all chains}, {move: per chain})."""
    flags = sample_stats["role_move_accepted"].astype(np.float64)
    moves = [str(m) for m in flags["move"].values]
    total, by_chain = flags.mean(("chain", "draw")), flags.mean("draw")
    return ({m: float(total.isel(move=i)) for i, m in enumerate(moves)},
            {m: tuple(float(x) for x in by_chain.isel(move=i).values) for i, m in enumerate(moves)})
