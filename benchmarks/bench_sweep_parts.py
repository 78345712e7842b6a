#!/usr/bin/env python
"""Where a ReSCAM concept-learning sweep spends its time: each part of ``ReSCAMGibbs._sweep``
timed alone, as a share of the whole sweep measured in the same run.

Run from the repository root::

    .venv/bin/python benchmarks/bench_sweep_parts.py        # ~2 min on 2 cores

Algorithm 1's concept learning (step ii) is 150 sweeps (Table 8's 50 + 100) of 10 word lists,
vmapped, per iteration. Here each part runs as one jitted ``fori_loop`` of 150 calls, vmapped over
the 10 lists exactly as the kernel vmaps it, on a state drawn by a real fit (Experiment I scenes
``simulate_experiment1(J, seed=3)``, the noisy lists of ``bench_word_marginal._lists``). Parts:
steps 1-4 (``update_parameters``) and inside them the one ``log_gamma`` call of phi, psi and lam;
steps 5-7 (``update_discrete``) and inside them the collapsed nu move, the [N, J, S] / [N, T, S]
tables and their marginal, and the sequential CRP loop; the log joint density the state records.
Every call sees sites that depend on the loop counter (``_fresh``), so that XLA recomputes what a
part would recompute inside a real sweep. Parts overlap (a step and what is inside it), so the
shares do not add up to 1; what the whole sweep has beyond its two steps is the log joint and the
bookkeeping. Best of ``--repeats``.

Prints a Markdown table and writes it to ``benchmarks/results/sweep_parts.md`` (``--out``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import logsumexp

from rescam.config import load_config
from rescam.inference import conditionals as cond
from rescam.inference.fit import model_kwargs
from rescam.inference.iterative import learn_concepts, padded_arrays
from rescam.inference.kernel import ReSCAMGibbs, _list_axes, data_from_kwargs
from rescam.jaxsetup import configure_jax
from rescam.models.rescam import Hyper
from rescam.scenes import simulate_experiment1

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import emit, markdown_table, run_line  # noqa: E402
from bench_word_marginal import _lists  # noqa: E402

SWEEPS = 150


def _marginal(data, sites, hyper):
    ref = cond.log_reference_table(data, sites["mu"], sites["lam"], sites["nu"], sites["kappa"], hyper.e)
    words = cond.log_word_table(data, sites["phi"], sites["psi"])
    return logsumexp(ref, axis=1) + logsumexp(words, axis=1)


def _depend(sites, value):
    """``sites`` with mu made to depend on ``value`` (so XLA cannot drop the part) without moving
    it: 1e-30 x a log density is below float32 resolution at mu ~ 1."""
    return dict(sites, mu=sites["mu"] + 1e-30 * jnp.sum(value))


def parts(hyper: Hyper):
    """name -> f(key, data, sites) -> sites, one part of the sweep of one list."""
    pr, s, v = hyper.cfg.priors, hyper.s_max, hyper.vocab_size
    kernel = ReSCAMGibbs()
    kernel._num_warmup = 50                      # what MCMC's init sets; the sweeps below are at
    start = jnp.array([1.0, 25.0], jnp.float32)  # i = 100, after warm-up: no adaptation, no held distance

    def gamma_draws(k, d, x):
        shapes = jnp.concatenate([cond.phi_concentration(d, x["C"], x["z"], s, v, pr.words.beta_R).ravel(),
                                  cond.psi_concentration(d, x["z"], pr.words.beta_psi, v), jnp.ones(1)])
        return _depend(x, cond.log_gamma(k, shapes))

    def crp(k, d, x):
        return dict(x, C=cond.crp_gibbs(k, x["C"], _marginal(d, x, hyper), hyper.partition_prior(d.words.shape[0])))

    return {
        "whole sweep": lambda k, d, x: kernel._sweep(k, x, jnp.float32(-1.0), start, jnp.int32(100), d, hyper)[0],
        "steps 1-4: update_parameters": lambda k, d, x: cond.update_parameters(k, d, x, hyper, 0.3)[0],
        "  of which log_gamma (phi, psi, lam)": gamma_draws,
        "steps 5-7: update_discrete": lambda k, d, x: cond.update_discrete(k, d, x, hyper),
        "  of which the collapsed nu move": lambda k, d, x: cond.nu_collapsed_mh(k, d, x, hyper),
        "  of which the tables and their marginal": lambda k, d, x: _depend(x, _marginal(d, x, hyper)),
        "  of which tables + the CRP loop": crp,
        "log joint density": lambda k, d, x: _depend(x, kernel._log_joint(d, hyper, x)),
    }


def _fresh(sites, i):
    """``sites`` made to depend on the loop counter ``i`` without changing their values, so that
    XLA cannot hoist a part's work on sites the part does not move (loop-invariant code motion
    would otherwise time only what changes): floats + 1e-30 i (below float32 resolution at the
    sites' scale), integers through a select that is never taken (i >= 0)."""
    f = i.astype(jnp.float32)
    return {k: (jnp.where(i < 0, 0, a) if jnp.issubdtype(a.dtype, jnp.integer) else a + 1e-30 * f)
            for k, a in sites.items()}


def _loop(f, data):
    """150 calls of ``f`` on the 10 lists, vmapped as the kernel vmaps its sweep, as one program."""
    def run(key, sites):
        def body(i, carry):
            keys = jax.random.split(jax.random.fold_in(key, i), data.words.shape[0])
            return jax.vmap(f, in_axes=(0, _list_axes(), 0))(keys, data, _fresh(carry, i))
        return jax.lax.fori_loop(0, SWEEPS, body, sites)
    return jax.jit(run)


def measure(j: int, cfg, repeats: int) -> list[list[str]]:
    ss = simulate_experiment1(j, seed=3)
    arrays = ss.to_arrays()
    ids, mask, vocabs = padded_arrays(_lists(ss, 0.25, np.random.default_rng(0)), cfg)
    fit = learn_concepts(arrays, cfg, ids, mask, vocabs, seed=1)
    hyper = Hyper(cfg.model_copy(update={"inference": cfg.inference.model_copy(update={"num_chains": 1})}),
                  len(vocabs[0]))
    data, _ = data_from_kwargs(model_kwargs(arrays, hyper, ids, mask))
    sites = {k: jnp.asarray(a[0, -1]) for k, a in fit.samples.items()}   # chain 0, last draw: [L, ...]
    times = {}
    for name, f in parts(hyper).items():
        run = _loop(f, data)
        jax.block_until_ready(run(jax.random.PRNGKey(0), sites))          # trace + compile
        best = np.inf
        for r in range(repeats):
            t0 = time.perf_counter()
            jax.block_until_ready(run(jax.random.PRNGKey(r + 1), sites))
            best = min(best, time.perf_counter() - t0)
        times[name] = best * 1000.0 / SWEEPS
    whole = times["whole sweep"]
    shape = f"J = {j}, N = {ids.shape[1]}, T = {ids.shape[2]}, V = {len(vocabs[0])}"
    return [[shape, name, f"{ms:.3f}", f"{ms / whole:.2f}"] for name, ms in times.items()]


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--candidates", type=int, nargs="+", default=[3, 20])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", type=Path, default=Path("benchmarks/results/sweep_parts.md"))
    args = p.parse_args(argv)
    configure_jax()
    cfg = load_config()
    rows = [r for j in args.candidates for r in measure(j, cfg, args.repeats)]
    head = ["shape (10 lists)", "part", "ms per sweep of the 10 lists", "share of the whole sweep"]
    text = (f"# Parts of a ReSCAM concept-learning sweep\n\n{run_line()}\n\n"
            f"Command: `.venv/bin/python benchmarks/bench_sweep_parts.py`. Best of {args.repeats} runs of "
            f"{SWEEPS} sweeps; other work may share the cores, so only the shares count.\n\n"
            + markdown_table(head, rows) + "\n")
    emit(text, args.out)


if __name__ == "__main__":
    main()
