#!/usr/bin/env python
"""ReSCAM+O's sum over the word positions (z^R, z^O): the factored forms against the pair table.

Run from the repository root::

    .venv/bin/python benchmarks/bench_word_marginal.py            # ~3 min on 2 shared cores
    .venv/bin/python benchmarks/bench_word_marginal.py --quick    # T = 8 only, 1 repeat

Every sweep of :class:`rescam.inference.kernel_o.ReSCAMOGibbs` needs
log p(w_n | C^R_n = s, C^O_n = k) with both word positions summed out (eqs. 20-23). The
*baseline* builds the [N, T, T, S, K] table of every (z^R, z^O) pair
(``conditionals_o.log_word_pair_table``) and takes its logsumexp, as the kernel did before
2026-12-15; the *factored* form (``conditionals_o.log_word_marginal``) sums
sum_{i != i'} e^{a_i + b_i'} as sum_i e^{a_i} sum_{i' != i} e^{b_i'}, a factor T less work. Its
inner leave-one-out sum is measured twice: *dense* over the T x T off-diagonal
(``_leave_one_out_lse_dense``, the kernel of 2026-12-15 to 12-18) and in O(T)
(``_leave_one_out_lse``, the kernel now). All three are measured in the same run:

(a) the term alone, jitted and vmapped over L = 10 lists (N = 76, S = 10, K = 5, V = 128),
    150 calls (one fit's sweeps), T in {4, 8, 16, 24} (the padded word buckets);
(b) a whole ReSCAM+O fit of Algorithm 1 (10 word lists, 1 chain, Table 8's 50 + 100 sweeps,
    Experiment II scenes at J = 10, ``simulate_experiment2(10, seed=3)``) with each form patched
    into ``conditionals_o``; seconds per fit after a warm-up fit of the same shape, and whether
    the forms give the same discrete draws as the baseline (same key; float32 rounding differs
    between the forms, so a draw can part where two choices are within rounding).

Prints a Markdown table and writes it to ``benchmarks/results/word_marginal.md`` (``--out``).
"""

from __future__ import annotations

import argparse
import contextlib
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import logsumexp

from rescam.config import load_config
from rescam.inference import conditionals_o as co
from rescam.inference.iterative import learn_concepts, padded_arrays
from rescam.jaxsetup import configure_jax
from rescam.machine import machine_info, machine_label
from rescam.scenes import simulate_experiment2

from _report import emit, markdown_table  # noqa: E402

L, N, S, K, V = 10, 76, 10, 5, 128
AXES = (co.DataO(None, None, None, 0, 0, None), 0, 0, 0)     # vmap over the word lists


def pair_table_marginal(data, phi, phi_o, psi):
    return logsumexp(co.log_word_pair_table(data, phi, phi_o, psi), axis=(1, 2))


def factored_marginal(data, phi, phi_o, psi):
    return co.log_word_marginal(*co._word_factors(data, phi, phi_o, psi), data.word_mask)


def dense_marginal(data, phi, phi_o, psi):
    with _dense_loo():
        return factored_marginal(data, phi, phi_o, psi)


class _dense_loo:
    """Within the block, log_word_marginal takes the dense leave-one-out sum (the kernel of
    2026-12-15 to 12-18); traced functions keep what they saw when traced."""

    def __enter__(self):
        self.saved = co._leave_one_out_lse
        co._leave_one_out_lse = co._leave_one_out_lse_dense

    def __exit__(self, *exc):
        co._leave_one_out_lse = self.saved


def term_inputs(t: int, rng):
    lens = rng.integers(1, t + 1, (L, N))
    mask = jnp.asarray(np.arange(t)[None, None] < lens[..., None])
    data = co.DataO(None, None, None, jnp.asarray(rng.integers(0, V, (L, N, t)), jnp.int32), mask, None)
    dirichlet = lambda *shape: jnp.asarray(rng.dirichlet(np.full(V, 0.1), shape), jnp.float32)  # noqa: E731
    return data, dirichlet(L, S), dirichlet(L, K), dirichlet(L)


def time_term(fn, args, calls: int, repeats: int) -> float:
    f = jax.jit(jax.vmap(fn, in_axes=AXES))
    f(*args).block_until_ready()
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            out = f(*args)
        out.block_until_ready()
        best = min(best, time.perf_counter() - start)
    return best


def part_a(ts, repeats: int) -> list[list[str]]:
    rows, rng = [], np.random.default_rng(0)
    for t in ts:
        args = term_inputs(t, rng)
        base = time_term(pair_table_marginal, args, 150, repeats)
        dense = time_term(dense_marginal, args, 150, repeats)
        new = time_term(factored_marginal, args, 150, repeats)
        want = jax.vmap(pair_table_marginal, in_axes=AXES)(*args)
        err = max(float(jnp.max(jnp.abs(want - jax.vmap(f, in_axes=AXES)(*args))))
                  for f in (dense_marginal, factored_marginal))
        rows.append([f"(a) term, T = {t}", f"{base:.3f}", f"{dense:.3f}", f"{new:.3f}", f"{base / new:.1f}",
                     f"{dense / new:.1f}", f"max abs diff {err:.1e}"])
    return rows


def _lists(scene_set, split: float, rng):
    """10 noisy word lists of the true transcripts: glued neighbours and 2-letter fragments, like
    the segmenter's output under recognition errors (longer utterances, a larger vocabulary)."""
    out = []
    for _ in range(L):
        lst = []
        for sc in scene_set.scenes:
            u = sc.utterance.transcript.split()
            if rng.random() < 0.3 and len(u) > 1:
                i = int(rng.integers(len(u) - 1))
                u[i:i + 2] = [u[i] + u[i + 1]]
            u = [f for x in u for f in ([x[j:j + 2] for j in range(0, len(x), 2)] if rng.random() < split else [x])]
            lst.append(u)
        out.append(lst)
    return out


def best_fit(arrays, cfg, ids, mask, vocabs, repeats: int, model: str):
    """(best seconds, last Fit) of ``repeats`` fits of one shape, after a warm-up fit that traces
    and compiles it; JAX's caches are cleared first, so a patched term is traced afresh."""
    jax.clear_caches()
    learn_concepts(arrays, cfg, ids, mask, vocabs, seed=0, model=model)      # trace + compile
    best, fit = np.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        fit = learn_concepts(arrays, cfg, ids, mask, vocabs, seed=1, model=model)
        best = min(best, time.perf_counter() - start)
    return best, fit


def part_b(repeats: int, split: float) -> list[list[str]]:
    cfg = load_config()
    ss = simulate_experiment2(10, seed=3)
    arrays = ss.to_arrays()
    ids, mask, vocabs = padded_arrays(_lists(ss, split, np.random.default_rng(0)), cfg)
    original = co._tables

    def baseline_tables(data, sites, hyper, object_table=None):
        t = original(data, sites, hyper, object_table)
        return t._replace(words_sum=pair_table_marginal(data, sites["phi"], sites["phi_O"], sites["psi"]))

    results = {}
    for name, tables in (("baseline", baseline_tables), ("dense", original), ("factored", original)):
        co._tables = tables
        try:
            with _dense_loo() if name == "dense" else contextlib.nullcontext():
                results[name] = best_fit(arrays, cfg, ids, mask, vocabs, repeats, "rescam+o")
        finally:
            co._tables = original
    (b, fb), (d, fd), (n, fn) = results["baseline"], results["dense"], results["factored"]

    def same(f):
        return all(np.array_equal(fb.samples[k], f.samples[k]) for k in ("C", "pi", "z", "z_O", "C_O"))
    check = "; ".join(f"{label}: {'same discrete draws' if same(f) else 'draws part (float rounding)'}"
                      for label, f in (("dense", fd), ("O(T)", fn)))
    shape = f"T = {ids.shape[2]}, V = {len(vocabs[0])}"
    return [[f"(b) ReSCAM+O fit, 10 lists, {shape}", f"{b:.2f}", f"{d:.2f}", f"{n:.2f}", f"{b / n:.1f}",
             f"{d / n:.1f}", check]]


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="T = 8 only, one repeat")
    p.add_argument("--out", type=Path, default=Path("benchmarks/results/word_marginal.md"))
    args = p.parse_args(argv)
    configure_jax()
    repeats = 1 if args.quick else 3
    rows = part_a((8,) if args.quick else (4, 8, 16, 24), repeats) + part_b(repeats, 0.25)
    head = ["what", "pair table [s]", "factored, dense leave-one-out [s]", "factored, O(T) leave-one-out [s]",
            "pair table / O(T)", "dense / O(T)", "check"]
    text = (f"# ReSCAM+O word-position sum: pair table vs factored ({time.strftime('%Y-%m-%d %H:%M')})\n\n"
            f"Machine: {machine_label(machine_info())}.\n\n"
            f"Command: `.venv/bin/python benchmarks/bench_word_marginal.py{' --quick' if args.quick else ''}`. "
            f"Best of {repeats}; seconds of wall time on this machine (other work may share its cores).\n\n"
            + markdown_table(head, rows) + "\n")
    emit(text, args.out)


if __name__ == "__main__":
    main()
